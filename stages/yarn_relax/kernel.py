"""yarn-relax's kernel (paper 6.3): steps of the yarn model of numerics.yarn_energy, arrays
in, arrays out. Lengths in yarn radii.

Each step starts from rest (velocities are not carried) and takes a direction on the motions
that keep the hard constraints of Eq. 5 (every border yarn loop keeps the sum of its points:
the projector subtracts each such loop's mean motion):

- L-BFGS (solver = "lbfgs", the default): the limited-memory BFGS direction of
  numerics.lbfgs, its initial inverse Hessian the "yarn" preconditioner of the implicit step's
  matrix below (no conjugate gradients; lbfgs_direction);
- the paper's implicit, heavily damped step (solver = "implicit"): a backward Euler step of a
  system with large mass-proportional damping alpha, which is what relaxation needs,

    (M (1/h^2 + alpha/h) + K) dx = f,   M = diag(point masses), K = the PSD Hessian, f = -grad E

  solved by a preconditioned conjugate gradient (solve_step).

The direction is then limited so that no point moves more than tau, cut where a yarn would
pull through another (guard.PullThroughGuard, section 6.3), and shortened by the line search
(sufficient decrease for L-BFGS; halved while the energy would grow). Contact is integrated
along the curves (numerics.yarn_contact). relax() stops when the RMS motion of the control
points in a step as the solver proposes it (stop_on = "rms", the default; "max": the largest
motion) stays below the tolerance for ``patience`` steps in a row, or at max_steps.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, cg

from stitchmesh.errors import RelaxError
from stitchmesh.numerics import banded
from stitchmesh.numerics.lbfgs import LbfgsMemory
from stitchmesh.numerics import yarn_contact as yc
from stitchmesh.numerics import yarn_energy as ye
from stitchmesh.numerics import yarn_patches as yp
from stitchmesh.numerics.yarn_loops import loop_faces  # noqa: F401 (the name cli.py uses)
from stitchmesh.numerics.splines import BASIS_ABS_SUM
from stitchmesh.stages.yarn_relax.guard import GuardReport, PullThroughGuard
from stitchmesh.stages.yarn_relax.spec import STAGE

Params = STAGE.params_type     # the [yarn-relax] parameters (STAGE.params builds one)


@dataclass
class Constraint:
    """Eq. 5: groups (list of (n_k,) int64 point ids, disjoint), each keeping the sum of its
    points."""

    groups: list

    def __post_init__(self):
        self._points = (np.concatenate(self.groups).astype(np.int64) if self.groups
                        else np.zeros(0, np.int64))
        self._group = np.repeat(np.arange(len(self.groups)), [len(g) for g in self.groups])
        self._count = np.array([len(g) for g in self.groups], dtype=np.float64)

    def project(self, v: np.ndarray) -> np.ndarray:
        """(P, 3) motion with every group's mean motion removed."""
        out = v.copy()
        if not self.groups:
            return out
        G = len(self.groups)
        for k in range(3):
            mean = np.bincount(self._group, weights=v[self._points, k], minlength=G) / self._count
            out[self._points, k] -= mean[self._group]
        return out

    def sums(self, X: np.ndarray) -> np.ndarray:
        """(G, 3) the sum of each group's points."""
        if not self.groups:
            return np.zeros((0, 3))
        return np.stack([np.bincount(self._group, weights=X[self._points, k],
                                     minlength=len(self.groups)) for k in range(3)], axis=1)


@dataclass
class Shape:
    """The soft patch forces of Eq. 6 and 7: patches (numerics.yarn_patches) and the points at
    the start of the relaxation X0 (P, 3) radii (a resumed run keeps the first run's)."""

    patches: yp.Patches
    X0: np.ndarray

    def energy(self, X: np.ndarray, params: Params) -> float:
        return yp.patch_energy_value(X, self.X0, self.patches, params.k_patch_normal,
                                     params.k_patch_normal_stiff, params.patch_threshold,
                                     params.k_patch_tangent)

    def terms(self, X: np.ndarray, params: Params):
        return yp.patch_energy(X, self.X0, self.patches, params.k_patch_normal,
                               params.k_patch_normal_stiff, params.patch_threshold,
                               params.k_patch_tangent)


@dataclass
class RelaxResult:
    X: np.ndarray
    steps: int
    converged: bool
    stop_reason: str
    history: dict = field(default_factory=dict)


STUCK_FRACTION = 1e-6    # steps cut by the pull-through detector to under this of themselves ...
STUCK_STEPS = 25         # ... this many in a row: the relaxation is stalled, and says so
HISTORY_KEYS = ("wall_time", "step", "residual", "energy", "energy_stretch", "energy_bend",
                "energy_contact", "energy_patch", "max_motion", "rms_motion",
                "max_proposed_motion", "rms_proposed_motion", "quiet_steps", "rate_limited",
                "cg_iterations", "contacts", "length_drift", "deepest_penetration", "step_fraction",
                "pullthrough_candidates", "pullthrough_tested", "pullthrough_skipped",
                "pullthrough_sphere_tests", "pullthrough_hits", "pullthrough_fraction",
                "seconds_contacts", "seconds_assembly", "seconds_solve", "seconds_detection",
                "seconds_line_search", "damping_scale")


def contact_samples(topo: ye.YarnTopology, params) -> yc.CurveSamples:
    """The curve samples that carry contact (params.contact_spacing radii apart at most);
    ``params``: the [yarn-relax] parameters (a Params or a mapping of them all)."""
    params = STAGE.params(params)
    return yc.curve_samples(topo, float(params.contact_spacing))


NEIGHBOUR_SKIN = 2.0    # radii beyond a diameter that the contact pair list covers (measured on
                        # the glove: 1, 2, 3 radii gave 0.28, 0.12, 0.07 s of contact search per
                        # step; 2 keeps the list, and the memory, smaller)


@dataclass
class Model:
    """What a relaxation keeps from step to step: the topology and settings, the Eq. 5
    constraint, the contact samples, the along-yarn matrix pattern, the pull-through guard
    (None: off) and the patch forces (None: off)."""

    topo: ye.YarnTopology
    params: Params
    constraint: Constraint
    samples: yc.CurveSamples
    along: ye.AlongYarnHessian
    guard: PullThroughGuard | None
    shape: Shape | None
    neighbours: yc.NeighbourList
    memory: LbfgsMemory | None = None
    damping_scale: float = 1.0      # solver = "newton": the Levenberg-Marquardt factor on the
                                    # mass term, adapted from step to step (newton_direction)

    @classmethod
    def build(cls, topo, params, constraint, shape=None, memory: LbfgsMemory | None = None):
        """``memory``: the L-BFGS pairs to continue from (solver = "lbfgs"; a resumed run
        passes the checkpoint's), else a fresh memory of ``lbfgs_memory`` pairs. ``params``:
        the [yarn-relax] parameters (a Params or a mapping of them all)."""
        params = STAGE.params(params)
        samples = contact_samples(topo, params)
        guard = (PullThroughGuard.for_yarns(topo, samples, params)
                 if params.pullthrough else None)
        neighbours = yc.NeighbourList(topo, samples, params.contact_exclusion,
                                      NEIGHBOUR_SKIN)
        if params.solver == "lbfgs" and memory is None:
            memory = LbfgsMemory(int(params.lbfgs_memory))
        return cls(topo, params, constraint, samples,
                   ye.AlongYarnHessian(topo, params.k_bend), guard, shape, neighbours,
                   memory)


def energy_terms(X: np.ndarray, model: Model,
                 pairs: np.ndarray) -> tuple[dict, np.ndarray, "Operator", object]:
    """({term: energy}, the gradient (P, 3) of their sum, the contact Hessian as an Operator
    (L-BFGS: its diagonal only, matvec None), patch blocks D or None) at X, each term
    evaluated once; contact over the sample ``pairs`` (those farther than a diameter count
    nothing)."""
    p = model.params
    if model.memory is not None:
        e_c, grad, diagonal = yc.contact_gradient(X, model.samples, p.k_contact, pairs)
        H_contact = Operator(None, diagonal)
    else:
        e_c, grad, H = yc.contact(X, model.samples, p.k_contact, pairs)
        H_contact = Operator(H.matvec, H.diagonal(), H)
    e_s, e_b, g_along = ye.along_energy(X, model.topo, p.k_stretch, p.k_bend)
    grad += g_along
    energies = {"stretch": e_s, "bend": e_b, "contact": e_c, "patch": 0.0}
    D = None
    if model.shape is not None:
        energies["patch"], g_p, D = model.shape.terms(X, p)
        grad += g_p
    return energies, grad, H_contact, D


def total_energy(X: np.ndarray, model: Model, pairs: np.ndarray) -> float:
    """The energy alone (line search trials: no gradient, no Hessian)."""
    p, topo = model.params, model.topo
    e_s, e_b, _ = ye.along_energy(X, topo, p.k_stretch, p.k_bend, gradient=False)
    energy = e_s + e_b + yc.contact_energy(X, model.samples, p.k_contact, pairs)
    if model.shape is not None:
        energy += model.shape.energy(X, p)
    return energy


def energy_line(X: np.ndarray, dX: np.ndarray, model: Model, pairs: np.ndarray):
    """f -> total_energy(X + f dX) over ``pairs``, with each term's gathers and sparse
    products made once (line search trials cost only arithmetic)."""
    p, topo = model.params, model.topo
    terms = [ye.stretch_line(X, dX, topo, p.k_stretch), ye.bend_line(X, dX, topo, p.k_bend),
             yc.contact_line(X, dX, model.samples, p.k_contact, pairs)]
    if model.shape is not None:
        terms.append(yp.patch_line(X, model.shape.X0, dX, model.shape.patches,
                                   p.k_patch_normal, p.k_patch_normal_stiff,
                                   p.patch_threshold, p.k_patch_tangent))
    return lambda f: sum(term(f) for term in terms)


@dataclass(frozen=True)
class Operator:
    """A symmetric PSD operator on (P, 3) motions: matvec(V) -> (P, 3), diagonal (3P,)."""

    matvec: object
    diagonal: np.ndarray
    assembled: object = None     # an object with to_sparse() -> (3P, 3P) CSR, where one exists


YARN_BAND = 8          # dofs: bending couples points two apart along a yarn (3 * 2 + 2)


def yarn_band_solver(band: np.ndarray, starts: np.ndarray):
    """The "yarn" preconditioner: the lower band (3P, YARN_BAND + 1) of the along-yarn
    matrix (springs, bending and mass along every yarn, whose points are consecutive; only a
    closed yarn's wrap-around couplings fall outside it) with contact and patches by their
    diagonals on its column 0, factored in place by a banded Cholesky (numerics.banded), one
    block per yarn (``starts``): O(P) work and memory. Returns v -> the solve, or None if the
    band is not positive definite."""
    if not banded.factor(band, starts):
        return None
    return lambda v: banded.solve(band, v, starts)


def preconditioner_apply(band_of, diag: np.ndarray, kind: str, proj, starts: np.ndarray):
    """v (3P,) -> proj(M^-1 v) for the preconditioner ``kind`` ("yarn": yarn_band_solver of
    band_of() (the lower band, with ``diag`` (3P,) on its column 0), falling back to Jacobi
    where the band is not positive definite; "jacobi"; "none": None)."""
    if kind == "none":
        return None
    if kind == "yarn":
        band = band_of()
        band[:, 0] = diag
        solve = yarn_band_solver(band, starts)
        if solve is not None:
            return lambda v: proj(solve(v))
    return lambda v: proj(v / diag)


def solve_step(A: sp.csr_matrix, rhs: np.ndarray, constraint: Constraint, tol: float,
               maxiter: int, operators: tuple = (),
               preconditioner: str = "jacobi",
               starts: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """(dx (P, 3), CG iterations): (A + sum of operators) dx = rhs on the constrained
    motions; ``starts``: the first rows of A's independent band blocks (one block if None)."""
    starts = banded.whole(A.shape[0]) if starts is None else starts
    P = rhs.shape[0]
    diag = A.diagonal() + sum((o.diagonal for o in operators), np.zeros(3 * P))
    proj = (lambda v: constraint.project(v.reshape(P, 3)).ravel()) if constraint.groups \
        else (lambda v: v)

    def product(v):
        out = A @ v
        for o in operators:
            out = out + o.matvec(v.reshape(P, 3)).ravel()
        return out

    op = LinearOperator(A.shape, matvec=lambda v: proj(product(proj(v))), dtype=np.float64)
    apply = preconditioner_apply(
        lambda: banded.band_from_csr(A.indptr, A.indices, A.data, diag, YARN_BAND),
        diag, preconditioner, proj, starts)
    pre = (LinearOperator(A.shape, matvec=apply, dtype=np.float64) if apply is not None
           else None)
    count = [0]

    def tick(_):
        count[0] += 1

    b = proj(rhs.ravel())
    x, _ = cg(op, b, rtol=tol, maxiter=maxiter, M=pre, callback=tick)
    return proj(x).reshape(P, 3), count[0]


def lbfgs_direction(grad: np.ndarray, constraint: Constraint, operators: tuple,
                    model: Model, X: np.ndarray, mass_diagonal: np.ndarray) -> tuple[np.ndarray, int]:
    """(dx (P, 3), stored L-BFGS pairs): the L-BFGS step on the constrained motions, its initial
    inverse Hessian the preconditioner of the implicit step's matrix (the along-yarn matrix
    with ``mass_diagonal`` (3P,), plus the operators' diagonals), assembled as a band only;
    the memory first records (X, projected gradient). A direction that does not descend (it
    cannot in exact arithmetic) clears the memory."""
    P = grad.shape[0]
    along, k_stretch = model.along, model.params.k_stretch
    band = along.lower_band(X, k_stretch, mass_diagonal, YARN_BAND)
    diag = band[:, 0] + sum((o.diagonal for o in operators), np.zeros(3 * P))
    proj = (lambda v: constraint.project(v.reshape(P, 3)).ravel()) if constraint.groups \
        else (lambda v: v)
    H0 = preconditioner_apply(lambda: band, diag, model.params.preconditioner,
                              proj, along.dof_starts)
    if H0 is None:
        H0 = proj
    g = proj(grad.ravel())
    memory = model.memory
    memory.observe(X.ravel(), g)
    d = memory.direction(g, H0)
    if not float(d @ g) < 0.0:
        memory.clear()
        memory.observe(X.ravel(), g)
        d = -H0(g)
    return proj(d).reshape(P, 3), len(memory)


NEWTON_ONSET_MARGIN = 0.25          # radii beyond a diameter: pairs given their touching stiffness
NEWTON_DAMPING_RANGE = (1e-8, 1e8)   # the Levenberg-Marquardt factor stays within these
NEWTON_RELAX, NEWTON_STIFFEN = 1.0 / 3.0, 4.0   # its change after a full / a shortened step


def remove_rigid_motion(dx: np.ndarray, X: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """(P, 3) the motion dx (P, 3) less its rigid part (the mass-weighted mean translation and
    the rotation about the centre of mass that best fits it, at X (P, 3); mass (P,)). A free
    fabric's energy does not change under rigid motions, so a Newton step's lightly damped
    matrix gives them steps of any size (the gradient's round-off over the damping): they
    move the yarns without relaxing them, and a stopping rule on motion never sees rest."""
    w = mass / mass.sum()
    centre = w @ X
    R = X - centre
    out = dx - w @ dx
    inertia = (np.sum(w * np.sum(R * R, axis=1)) * np.eye(3)
               - (R * w[:, None]).T @ R)
    torque = np.sum(w[:, None] * np.cross(R, out), axis=0)
    omega = np.linalg.lstsq(inertia, torque, rcond=None)[0]
    return out - np.cross(omega, R)


def newton_direction(grad: np.ndarray, A: sp.csr_matrix, operators: tuple,
                     constraint: Constraint) -> tuple[np.ndarray, int]:
    """(dx (P, 3), 1 LU solve): the damped Newton step (A + contact + patches) dx = -grad, solved by a
    sparse LU factorisation of the whole matrix (SuperLU, symmetric mode). Every coupling of
    the operators that can be assembled (``Operator.assembled``: contact, the touching
    stiffness) is kept; the others (the patches) enter by their diagonal only, so with patches
    on this is Newton on the yarn and contact terms. A, the along-yarn matrix with the damped mass
    term on its diagonal, is positive definite, so the step descends; with Eq. 5 groups the
    projected gradient is solved and the step projected (-P A^-1 P g descends as well).
    Raises RelaxError if the factorisation fails."""
    from scipy.sparse.linalg import splu
    P = grad.shape[0]
    H = A
    for o in operators:
        if o.assembled is not None:
            H = H + o.assembled.to_sparse()
        else:
            H = H + sp.diags(o.diagonal)
    g = constraint.project(grad) if constraint.groups else grad
    try:
        lu = splu(H.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                  options={"SymmetricMode": True})
        dx = -lu.solve(g.ravel()).reshape(P, 3)
    except RuntimeError as exc:
        raise RelaxError(f"the Newton step's factorisation failed ({exc})",
                         fix="raise step's damping (lower step) or use solver = \"lbfgs\"") from None
    return (constraint.project(dx) if constraint.groups else dx), 1


def _step_operators(X: np.ndarray, model: Model, near: np.ndarray, dist: np.ndarray,
                    H_contact, D) -> list:
    """The Hessian operators beyond the along-yarn matrix: contact, the touching stiffness of
    pairs about to touch (Newton), the patches."""
    params = model.params
    operators = [H_contact]
    if params.solver == "newton":
        coming = near[(dist >= ye.DIAMETER) & (dist < ye.DIAMETER + NEWTON_ONSET_MARGIN)]
        if len(coming):
            onset = yc.onset_hessian(X, model.samples, params.k_contact, coming)
            operators.append(Operator(onset.matvec, onset.diagonal(), onset))
    if model.shape is not None:
        patches = model.shape.patches
        operators.append(Operator(lambda V: yp.apply_hessian(patches, D, V),
                                  yp.hessian_diagonal(patches, D)))
    return operators


def _direction(X: np.ndarray, model: Model, grad: np.ndarray, operators: list,
               scale: float) -> tuple[np.ndarray, int, float]:
    """(dx (P, 3), solver iterations, seconds of assembly): the step's direction by L-BFGS,
    Newton (free swatches with no rigid drift) or the damped implicit step, the mass term
    scaled by the Levenberg-Marquardt factor ``scale``. Raises RelaxError on NaN or inf."""
    params, topo, constraint = model.params, model.topo, model.constraint
    t = time.perf_counter()
    h, alpha = params.step, params.damping
    mass_diagonal = np.repeat(topo.mass * scale * (1.0 / h ** 2 + alpha / h), 3)
    if model.memory is None:
        A = model.along.matrix(X, params.k_stretch, mass_diagonal)
    assembly = time.perf_counter() - t
    if model.memory is not None:
        dx, iters = lbfgs_direction(grad, constraint, tuple(operators), model, X,
                                    mass_diagonal)
    elif params.solver == "newton":
        dx, iters = newton_direction(grad, A, tuple(operators), constraint)
        if not constraint.groups and model.shape is None:      # free: no rigid drift
            dx = remove_rigid_motion(dx, X, topo.mass)
    else:
        dx, iters = solve_step(A, -grad, constraint, params.cg_tolerance,
                               params.cg_max_iterations, tuple(operators),
                               params.preconditioner, model.along.dof_starts)
    if not np.isfinite(dx).all():
        raise RelaxError("the step's linear solve gave NaN or inf",
                         fix="lower k_stretch or k_contact, or the step")
    return dx, iters, assembly


def _rate_limited(dx: np.ndarray, tau: float) -> tuple[np.ndarray, bool, tuple[float, float]]:
    """(dx scaled so that no point moves more than tau (section 6.3), whether it was, the
    (max, RMS) motion proposed after the limit)."""
    motion = np.linalg.norm(dx, axis=1)
    limited = bool(motion.max() > tau)
    if limited:
        dx *= tau / motion.max()
        motion *= tau / motion.max()
    return dx, limited, (float(motion.max()), float(np.sqrt(np.mean(motion ** 2))))


def _line_search(X: np.ndarray, dx: np.ndarray, model: Model, near: np.ndarray,
                 grad: np.ndarray, energy: float) -> float:
    """The fraction of dx taken: halved (at most 12 times) until the energy falls, with
    sufficient decrease (Armijo, c1 = 1e-4) for L-BFGS and Newton; 1 without a line search."""
    fraction = 1.0
    if not model.params.line_search:
        return fraction
    # L-BFGS asks for sufficient decrease (Armijo, c1 = 1e-4); the implicit step for any
    descent = (1e-4 * float(np.sum(grad * dx))
               if model.memory is not None or model.params.solver == "newton" else 0.0)
    along = None      # made only if the full step fails: it costs about one trial
    for _ in range(12):
        if fraction == 1.0:
            trial = total_energy(X + dx, model, near)
        else:
            along = along or energy_line(X, dx, model, near)
            trial = along(fraction)
        if trial <= energy + fraction * min(descent, 0.0) + 1e-12 * abs(energy):
            break
        fraction *= 0.5
    return fraction


def _step_record(X_new: np.ndarray, model: Model, grad: np.ndarray, terms: dict,
                 energy: float, dx: np.ndarray, fraction: float, proposed: tuple,
                 iters: int, pairs: np.ndarray, dist: np.ndarray, report: GuardReport,
                 seconds: dict, rate_limited: bool, scale: float) -> dict:
    """The history record's quantities of one step (see step_once)."""
    topo, constraint = model.topo, model.constraint
    residual = constraint.project(grad) if constraint.groups else grad
    d = dist[dist < ye.DIAMETER] / ye.DIAMETER if len(pairs) else np.ones(1)
    seg = np.linalg.norm(X_new[topo.segments[:, 1]] - X_new[topo.segments[:, 0]], axis=1)
    return {"residual": float(np.sqrt(np.mean(np.sum(residual ** 2, axis=1)))),
            "energy": energy, "energy_stretch": terms["stretch"],
            "energy_bend": terms["bend"], "energy_contact": terms["contact"],
            "energy_patch": terms["patch"],
            "max_motion": float(fraction * np.linalg.norm(dx, axis=1).max()),
            "rms_motion": float(fraction * np.sqrt(np.mean(np.sum(dx ** 2, axis=1)))),
            "max_proposed_motion": proposed[0], "rms_proposed_motion": proposed[1],
            "cg_iterations": iters, "contacts": int(len(pairs)),
            "length_drift": float(np.abs(seg / topo.rest - 1).max()),
            "deepest_penetration": float(max(0.0, 1.0 - d.min())),
            "step_fraction": fraction * report.fraction,
            "pullthrough_candidates": report.candidates, "pullthrough_tested": report.tested,
            "pullthrough_skipped": report.skipped,
            "pullthrough_sphere_tests": report.sphere_tests,
            "pullthrough_hits": report.hits, "pullthrough_fraction": report.fraction,
            **seconds, "rate_limited": int(rate_limited), "damping_scale": scale}


def step_once(X: np.ndarray, model: Model) -> tuple[np.ndarray, dict]:
    """One step from X: (new X, the history record's quantities, with the seconds of each
    part: contact search, assembly, solve, pull-through detection, line search)."""
    params = model.params
    clock = time.perf_counter
    t0 = clock()
    # every pair that can touch within the step (motion <= tau), for the line search too
    near, dist = model.neighbours.near(X, 2 * BASIS_ABS_SUM * params.tau)
    pairs = near[dist < ye.DIAMETER]
    t_contacts = clock()
    terms, grad, H_contact, D = energy_terms(X, model, pairs)
    energy = float(sum(terms.values()))
    operators = _step_operators(X, model, near, dist, H_contact, D)
    newton = params.solver == "newton"
    scale = model.damping_scale if newton else 1.0
    t_operators = clock()
    dx, iters, assembly = _direction(X, model, grad, operators, scale)
    t_assembly = t_operators + assembly
    t_solve = clock()
    dx, rate_limited, proposed = _rate_limited(dx, params.tau)
    report = GuardReport()
    if model.guard is not None:                  # pull-through detection (section 6.3)
        dx, report = model.guard.limit(X, dx)
    t_detect = clock()
    fraction = _line_search(X, dx, model, near, grad, energy)
    X_new = X + fraction * dx
    if model.guard is not None:
        model.guard.commit(fraction * report.fraction)
    if newton:          # Levenberg-Marquardt: trust the model more after a whole step, less
        # after one the line search or tau shortened (a step tau caps is one the model
        # overreached: without this the factor falls to its floor and near-free modes, such
        # as a yarn's free end, get steps that tau cuts every other point's motion down to)
        lo, hi = NEWTON_DAMPING_RANGE
        model.damping_scale = float(np.clip(
            scale * (NEWTON_RELAX if fraction == 1.0 and not rate_limited else NEWTON_STIFFEN),
            lo, hi))
    t_search = clock()
    seconds = {"seconds_contacts": t_contacts - t0, "seconds_assembly": t_assembly - t_contacts,
               "seconds_solve": t_solve - t_assembly, "seconds_detection": t_detect - t_solve,
               "seconds_line_search": t_search - t_detect}
    record = _step_record(X_new, model, grad, terms, energy, dx, fraction, proposed, iters,
                          pairs, dist, report, seconds, rate_limited, scale)
    return X_new, record


def relax(X0: np.ndarray, topo: ye.YarnTopology, params, constraint: Constraint,
          start_step: int = 0, on_step=None, shape: Shape | None = None,
          memory: LbfgsMemory | None = None, start_quiet: int = 0,
          model: Model | None = None) -> RelaxResult:
    """Steps from X0 (radii) until the proposed motion of ``patience`` steps in a row (none
    scaled down by tau nor cut by the pull-through detector: the RMS of the points' motions, or with stop_on =
    "max" the largest) is under ``tolerance`` radii (converged), or ``max_steps`` steps have
    been made in all (start_step counts those of an earlier run, start_quiet its last steps
    that counted). on_step(step, record, X) is called after every step (history,
    checkpoints, signals; record["quiet_steps"] is the count so far). Raises RelaxError on
    NaN or divergence. ``model``: one built (Model.build) and restored from a checkpoint by
    the caller, which can then save its state between steps; else one is built here.
    ``params``: the [yarn-relax] parameters (a Params or a mapping of them all)."""
    params = STAGE.params(params)
    X = np.array(X0, dtype=np.float64)
    if model is None:
        model = Model.build(topo, params, constraint, shape, memory)
    t0 = time.perf_counter()
    history = {k: [] for k in HISTORY_KEYS}
    step = start_step
    lowest = np.inf
    quiet = int(start_quiet)
    stuck = 0
    converged, reason = False, ""
    while step < params.max_steps:
        X, record = step_once(X, model)
        step += 1
        record["step"] = step
        record["wall_time"] = time.perf_counter() - t0
        if not np.isfinite(X).all() or not np.isfinite(record["energy"]):
            raise RelaxError(f"step {step}: the yarn positions became NaN or inf",
                             fix="lower the step, k_stretch or k_contact")
        lowest = min(lowest, record["energy"])
        if record["energy"] > 10 * lowest + 1e3:
            raise RelaxError(f"step {step}: the energy grew from {lowest:.4g} to "
                             f"{record['energy']:.4g}: the relaxation diverges",
                             fix="lower the step or tau, or turn line_search on")
        measure = ("max_proposed_motion" if params.stop_on == "max"
                   else "rms_proposed_motion")
        # rest is a small step as the solver proposes it (after tau): a step the line search
        # or the detector shortened moves little without being small, so it is the proposal
        # that is measured, the detector must not have cut it, and ``patience`` such steps
        # must come in a row (one small inexact solve is not rest either); nor may tau have
        # scaled it down: one point far from rest makes every other point's motion small
        # and, where force_tolerance is set, the force itself is small: a Newton step on a
        # free swatch can be short while the fabric still rolls (measured: 25 % more steps
        # after a motion-only stop moved it 2 to 6 radii)
        forced = params.force_tolerance <= 0 or record["residual"] < params.force_tolerance
        quiet = quiet + 1 if (record[measure] < params.tolerance and forced
                              and record["pullthrough_fraction"] == 1.0
                              and not record["rate_limited"]) else 0
        record["quiet_steps"] = quiet          # for a checkpoint: a resumed run counts on
        for k in HISTORY_KEYS:
            history[k].append(record[k])
        if on_step is not None:
            on_step(step, record, X)
        stuck = stuck + 1 if (record["pullthrough_hits"] > 0
                              and record["step_fraction"] < STUCK_FRACTION) else 0
        if stuck >= STUCK_STEPS:
            reason = (f"not converged: stalled at step {step}: for {STUCK_STEPS} steps in a row "
                      "the pull-through detector cut every step to under "
                      f"{STUCK_FRACTION:g} of itself (hits each step: "
                      f"{record['pullthrough_hits']}); the yarns are locked where any step "
                      "would pass one through another (look where they cross in the yarn-gen "
                      "view: a crown, or another place where stitches crowd)")
            break
        if quiet >= params.patience:
            converged = True
            reason = (f"converged at step {step}: the steps proposed moved "
                      + ("no point" if measure == "max_proposed_motion"
                         else "the points by an RMS of")
                      + f" less than {params.tolerance:g} yarn radii"
                      + (f" with an RMS force under {params.force_tolerance:g}"
                         if params.force_tolerance > 0 else "")
                      + f", {params.patience} steps in a row")
            break
    if not converged and not reason:
        reason = (f"stopped at max_steps = {params.max_steps} without converging (largest "
                  f"motion of the last step {history['max_motion'][-1] if history['max_motion'] else float('nan'):.3g} radii)")
    return RelaxResult(X, step, converged, reason, {k: np.array(v) for k, v in history.items()})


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
