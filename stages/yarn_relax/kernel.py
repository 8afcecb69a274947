"""yarn-relax's kernel (paper 6.3): implicit, heavily damped steps of the yarn model of
numerics.yarn_energy, arrays in, arrays out. Lengths in yarn radii.

Each step, from rest (velocities are not carried: a backward Euler step of a system with
large mass-proportional damping alpha, which is what relaxation needs):

    (M (1/h^2 + alpha/h) + K) dx = f,   M = diag(point masses), K = the PSD Hessian, f = -grad E

solved by a Jacobi-preconditioned conjugate gradient restricted to the motions that keep the
hard constraints of Eq. 5 (every border yarn loop keeps the sum of its points: the projector
subtracts each such loop's mean motion), then limited so that no point moves more than tau,
then halved while the energy would grow (line search). The step is where issue 13's
pull-through detector plugs in (``limit_step``), and the contact pairs of each step are those
it tests.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, cg

from stitchmesh.errors import RelaxError
from stitchmesh.numerics import yarn_energy as ye
from stitchmesh.numerics import yarn_patches as yp


@dataclass
class Constraint:
    """Eq. 5: groups (list of (n_k,) int64 point ids), each keeping the sum of its points."""

    groups: list

    def project(self, v: np.ndarray) -> np.ndarray:
        """(P, 3) motion with every group's mean motion removed."""
        out = v.copy()
        for g in self.groups:
            out[g] -= out[g].mean(axis=0)
        return out

    def sums(self, X: np.ndarray) -> np.ndarray:
        """(G, 3) the sum of each group's points."""
        return np.array([X[g].sum(axis=0) for g in self.groups]) if self.groups else np.zeros((0, 3))


@dataclass
class Shape:
    """The soft patch forces of Eq. 6 and 7: patches (numerics.yarn_patches) and the points at
    the start of the relaxation X0 (P, 3) radii (a resumed run keeps the first run's)."""

    patches: yp.Patches
    X0: np.ndarray

    def terms(self, X: np.ndarray, params: dict):
        return yp.patch_energy(X, self.X0, self.patches, params["k_patch_normal"],
                               params["k_patch_normal_stiff"], params["patch_threshold"],
                               params["k_patch_tangent"])


@dataclass
class RelaxResult:
    X: np.ndarray
    steps: int
    converged: bool
    stop_reason: str
    history: dict = field(default_factory=dict)


HISTORY_KEYS = ("wall_time", "step", "residual", "energy", "energy_stretch", "energy_bend",
                "energy_contact", "energy_patch", "max_motion", "rms_motion", "cg_iterations", "contacts", "length_drift",
                "deepest_penetration", "step_fraction")


def energies(X: np.ndarray, topo: ye.YarnTopology, params: dict, pairs=None,
             hessian: bool = True):
    """{term: (energy, gradient, Hessian or None)} with the contact pairs at X (or those
    given)."""
    if pairs is None:
        pairs = ye.contact_pairs(X, topo, params["contact_exclusion"])
    return {"stretch": ye.stretch(X, topo, params["k_stretch"], hessian=hessian),
            "bend": ye.bend(X, topo, params["k_bend"], hessian=hessian),
            "contact": ye.contact(X, topo, params["k_contact"], pairs, hessian=hessian)}, pairs


def total_energy(X, topo, params, shape: Shape | None = None) -> float:
    """The energy alone (line search trials: no Hessian is built)."""
    terms, _ = energies(X, topo, params, hessian=False)
    patch = shape.terms(X, params)[0] if shape is not None else 0.0
    return float(sum(t[0] for t in terms.values())) + patch


def solve_step(A: sp.csr_matrix, rhs: np.ndarray, constraint: Constraint, tol: float,
               maxiter: int, extra=None, extra_diag=None,
               preconditioner: str = "jacobi") -> tuple[np.ndarray, int]:
    """(dx (P, 3), CG iterations): (A + extra) dx = rhs on the constrained motions; extra
    (optional) applies a further symmetric PSD operator to (P, 3) motions, extra_diag (3P,)
    its diagonal."""
    P = rhs.shape[0]
    diag = A.diagonal() + (extra_diag if extra_diag is not None else 0.0)
    proj = (lambda v: constraint.project(v.reshape(P, 3)).ravel()) if constraint.groups \
        else (lambda v: v)

    def product(v):
        out = A @ v
        if extra is not None:
            out = out + extra(v.reshape(P, 3)).ravel()
        return out

    op = LinearOperator(A.shape, matvec=lambda v: proj(product(proj(v))), dtype=np.float64)
    pre = (LinearOperator(A.shape, matvec=lambda v: proj(v / diag), dtype=np.float64)
           if preconditioner == "jacobi" else None)
    count = [0]

    def tick(_):
        count[0] += 1

    b = proj(rhs.ravel())
    x, _ = cg(op, b, rtol=tol, maxiter=maxiter, M=pre, callback=tick)
    return proj(x).reshape(P, 3), count[0]


def step_once(X: np.ndarray, topo: ye.YarnTopology, params: dict, constraint: Constraint,
              limit_step=None, shape: Shape | None = None) -> tuple[np.ndarray, dict]:
    """One step from X: (new X, the history record's quantities)."""
    terms, pairs = energies(X, topo, params)
    energy = float(sum(t[0] for t in terms.values()))
    grad = sum(t[1] for t in terms.values())
    K = sum(t[2] for t in terms.values())
    extra = extra_diag = None
    e_patch = 0.0
    if shape is not None:
        e_patch, g_patch, D = shape.terms(X, params)
        energy += e_patch
        grad = grad + g_patch
        extra = lambda V: yp.apply_hessian(shape.patches, D, V)          # noqa: E731
        extra_diag = yp.hessian_diagonal(shape.patches, D)
    h, alpha = params["step"], params["damping"]
    m = np.repeat(topo.mass * (1.0 / h ** 2 + alpha / h), 3)
    A = (K + sp.diags(m)).tocsr()
    dx, iters = solve_step(A, -grad, constraint, params["cg_tolerance"],
                           params["cg_max_iterations"], extra, extra_diag,
                           params.get("preconditioner", "jacobi"))
    if not np.isfinite(dx).all():
        raise RelaxError("the step's linear solve gave NaN or inf",
                         fix="lower k_stretch or k_contact, or the step")
    motion = np.linalg.norm(dx, axis=1)
    if motion.max() > params["tau"]:             # the rate limit of section 6.3
        dx *= params["tau"] / motion.max()
    if limit_step is not None:                   # issue 13: pull-through detection
        dx = limit_step(X, dx, pairs)
    fraction = 1.0
    if params["line_search"]:
        for _ in range(12):
            if total_energy(X + fraction * dx, topo, params, shape) <= energy + 1e-12 * abs(energy):
                break
            fraction *= 0.5
    X_new = X + fraction * dx
    residual = constraint.project(grad) if constraint.groups else grad
    d = (np.linalg.norm(X[pairs[:, 0]] - X[pairs[:, 1]], axis=1) / ye.DIAMETER
         if len(pairs) else np.ones(1))
    seg = np.linalg.norm(X_new[topo.segments[:, 1]] - X_new[topo.segments[:, 0]], axis=1)
    record = {"residual": float(np.sqrt(np.mean(np.sum(residual ** 2, axis=1)))),
              "energy": energy, "energy_stretch": terms["stretch"][0],
              "energy_bend": terms["bend"][0], "energy_contact": terms["contact"][0],
              "energy_patch": e_patch,
              "max_motion": float(fraction * np.linalg.norm(dx, axis=1).max()),
              "rms_motion": float(fraction * np.sqrt(np.mean(np.sum(dx ** 2, axis=1)))),
              "cg_iterations": iters, "contacts": int(len(pairs)),
              "length_drift": float(np.abs(seg / topo.rest - 1).max()),
              "deepest_penetration": float(max(0.0, 1.0 - d.min())),
              "step_fraction": fraction}
    return X_new, record


def relax(X0: np.ndarray, topo: ye.YarnTopology, params: dict, constraint: Constraint,
          start_step: int = 0, on_step=None, limit_step=None,
          shape: Shape | None = None) -> RelaxResult:
    """Steps from X0 (radii) until the motion of a step (its RMS over the points, or with
    stop_on = "max" its largest) is under ``tolerance`` radii (converged) or ``max_steps`` steps have been made in all (start_step counts those of an
    earlier run). on_step(step, record, X) is called after every step (history, checkpoints,
    signals). Raises RelaxError on NaN or divergence."""
    X = np.array(X0, dtype=np.float64)
    t0 = time.perf_counter()
    history = {k: [] for k in HISTORY_KEYS}
    step = start_step
    lowest = np.inf
    converged, reason = False, ""
    while step < params["max_steps"]:
        X, record = step_once(X, topo, params, constraint, limit_step, shape)
        step += 1
        record["step"] = step
        record["wall_time"] = time.perf_counter() - t0
        for k in HISTORY_KEYS:
            history[k].append(record[k])
        if not np.isfinite(X).all() or not np.isfinite(record["energy"]):
            raise RelaxError(f"step {step}: the yarn positions became NaN or inf",
                             fix="lower the step, k_stretch or k_contact")
        lowest = min(lowest, record["energy"])
        if record["energy"] > 10 * lowest + 1e3:
            raise RelaxError(f"step {step}: the energy grew from {lowest:.4g} to "
                             f"{record['energy']:.4g}: the relaxation diverges",
                             fix="lower the step or tau, or turn line_search on")
        if on_step is not None:
            on_step(step, record, X)
        measure = "max_motion" if params["stop_on"] == "max" else "rms_motion"
        if record[measure] < params["tolerance"]:
            converged = True
            reason = (f"converged at step {step}: "
                      + ("no point moved" if measure == "max_motion"
                         else "the points moved by an RMS of")
                      + f" less than {params['tolerance']:g} yarn radii")
            break
    if not converged:
        reason = (f"stopped at max_steps = {params['max_steps']} without converging (largest "
                  f"motion of the last step {history['max_motion'][-1] if history['max_motion'] else float('nan'):.3g} radii)")
    return RelaxResult(X, step, converged, reason, {k: np.array(v) for k, v in history.items()})


def loop_faces(point_loop: np.ndarray, point_face: np.ndarray) -> np.ndarray:
    """(L,) the face holding most points of each yarn loop (-1 for a loop without faces)."""
    ok = point_face >= 0
    n_loops = int(point_loop.max()) + 1 if len(point_loop) else 0
    out = np.full(n_loops, -1, np.int64)
    pairs, counts = np.unique(np.stack([point_loop[ok], point_face[ok]], axis=1), axis=0,
                              return_counts=True)
    order = np.lexsort((-counts, pairs[:, 0]))         # per loop, the most points first
    pairs = pairs[order]
    first = np.r_[True, pairs[1:, 0] != pairs[:-1, 0]]
    out[pairs[first, 0]] = pairs[first, 1]
    return out


def border_groups(point_loop: np.ndarray, point_face: np.ndarray, border_faces: np.ndarray) -> list:
    """Eq. 5's groups: the points of every yarn loop with a point in a face on the border."""
    on = np.zeros(int(point_loop.max()) + 1 if len(point_loop) else 0, bool)
    touch = (point_face >= 0) & np.isin(point_face, border_faces)
    on[point_loop[touch]] = True
    order = np.argsort(point_loop, kind="stable")
    loops = point_loop[order]
    bounds = np.flatnonzero(np.diff(loops)) + 1
    groups = np.split(order, bounds)
    return [g for g in groups if len(g) and on[point_loop[g[0]]]]
