"""The mesh-relax kernel (paper 6.1): arrays in, relaxed positions and a history out.

1. Catmull-Clark subdivide the input mesh (``levels``) and triangulate it; map every stitch
   vertex onto that surface through its input face and mean value coordinates.
2. Rest lengths from N r_wale r_course = alpha A and r_wale = a r_course (A: area of the
   subdivided surface, N: stitch faces), unless given.
3. Backward Euler steps of dx/dt = f(x): (I - h df/dx) dx = h f, solved by the modified
   conjugate gradient method of Baraff and Witkin with a per-vertex filter that removes the
   normal component (border vertices keep only the border's tangent); the vertices then move on
   the triangle surface (border vertices along its border) in the direction of dx.
4. Each step is backtracked: halved until the energy (with the step's frozen strut rest
   lengths and normals) does not grow, at most MAX_HALVINGS times (else the run has stalled).
   With the inversion barrier on every face corner (forces.py) no face can fold through zero
   area on the way.
5. Stop when the largest change of an edge length in a step (``stop_on = "shape"``; the largest
   vertex motion with ``"motion"``: on a surface with a symmetry the whole mesh may keep turning
   about the axis at no cost) falls below ``tolerance`` stitch sizes per unit of the stiffest
   spring's relaxation time (the tolerance is scaled by min(1, step x max kappa), so soft
   springs or a tiny step do not look converged because nothing moved) in a full step
   (converged), or after ``max_steps`` (not converged, with what the parameters and history
   suggest). A run whose energy rises above DIVERGED_ENERGY times its lowest, or turns
   non-finite, raises RelaxError ("diverged", naming the spring that is far too stiff).
6. Count the faces whose orientation on the surface reversed (inverted) and those under a tenth
   of the median face area (degenerate), every step and at the end.

Lengths inside are measured in course rest lengths ("stitch sizes"), the time step ``step`` too.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from stitchmesh.errors import RelaxError
from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.numerics.mcg import CGResult, filtered
from stitchmesh.numerics.subdivision import (SubdivisionSurface, face_places, folded_faces, locate,
                                             subdivide, surface_area, vertex_normals)
from stitchmesh.numerics.surface_walk import TriangleSurface, border_edges
from stitchmesh.numerics.face_quality import (degenerate_faces, face_normal_areas, inverted_faces,
                                              vector_areas)
from stitchmesh.stages.mesh_relax.elements import Elements, build_elements, face_corners
from stitchmesh.stages.mesh_relax.forces import ForceModel, corner_areas
from stitchmesh.stages.mesh_relax.solver import solve
from stitchmesh.stages.mesh_relax.spec import HISTORY, STAGE

HISTORY_FIELDS = tuple(HISTORY)
Params = STAGE.params_type    # the [mesh-relax] parameters (STAGE.params builds one)
MAX_HALVINGS = 12            # a step is halved at most this often before the run is called stalled
ENERGY_SLACK = 1e-10         # relative energy growth a step may show (rounding, surface projection)
DIVERGED_ENERGY = 10.0       # energy above this multiple of the lowest so far: diverged
STRAIGHT_CORNER = 0.02       # corners with less area than this share of their face's: unguarded
STIFFNESS_RATIO = 1e3        # a spring this much stiffer than stretch is named when a run diverges


@dataclass
class RelaxResult:
    """positions: (V, 3) relaxed, scene units; rest: (course, wale) rest lengths, scene units;
    history: per step arrays (HISTORY_FIELDS); converged / stop_reason: why it stopped;
    parent_face, parent_offsets, parent_weights: the vertices' new places on the input mesh;
    face_metrics: name -> (F,) stretch and compression ratios to rest; inverted, degenerate:
    ids of the faces whose normal turned against their normal before relaxing, and of those
    under a tenth of the median face area."""

    positions: np.ndarray
    rest: tuple[float, float]
    history: dict
    converged: bool
    stop_reason: str
    parent_face: np.ndarray
    parent_offsets: np.ndarray
    parent_weights: np.ndarray
    face_metrics: dict = field(default_factory=dict)
    setup_seconds: float = 0.0
    inverted: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    degenerate: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    def relaxed_mesh(self, sm: KnitMesh) -> KnitMesh:
        """The stitch mesh ``sm`` with the relaxed positions, places and stretch ratios."""
        import dataclasses

        return dataclasses.replace(sm, vertices=self.positions,
                                   vertex_parent_face=self.parent_face,
                                   vertex_parent_offsets=self.parent_offsets,
                                   vertex_parent_weights=self.parent_weights,
                                   face_stretch_area=self.face_metrics["stretch_area"],
                                   face_stretch_course=self.face_metrics["stretch_course"],
                                   face_stretch_wale=self.face_metrics["stretch_wale"])


def rest_lengths(area: float, n_faces: int, alpha: float, aspect: float) -> tuple[float, float]:
    """(r_course, r_wale) with n r_wale r_course = alpha A and r_wale = aspect r_course."""
    rc = math.sqrt(alpha * area / (n_faces * aspect))
    return rc, aspect * rc


def face_metrics(m: KnitMesh, X: np.ndarray, rc: float, rw: float, n_subquads: np.ndarray) -> dict:
    """Per face: area / rest area and mean course and wale edge lengths / rest lengths."""
    faces = m.slot_faces()
    nxt = np.arange(len(m.face_vertices)) + 1
    nxt[m.face_offsets[1:] - 1] = m.face_offsets[:-1]
    centre = np.stack([np.bincount(faces, weights=X[m.face_vertices, k], minlength=m.n_faces)
                       for k in range(3)], axis=1) / m.face_sizes()[:, None]
    a = X[m.face_vertices] - centre[faces]
    b = X[m.face_vertices[nxt]] - centre[faces]
    tri_area = 0.5 * np.linalg.norm(np.cross(a, b), axis=1)
    area = np.bincount(faces, weights=tri_area, minlength=m.n_faces)
    rest_area = np.where(n_subquads > 0, n_subquads * rc * rw, 0.5 * rc * rw)
    length = np.linalg.norm(X[m.edges[:, 1]] - X[m.edges[:, 0]], axis=1)
    slot_len = length[m.face_edges]
    wale = m.edge_label[m.face_edges] == 1
    out = {"stretch_area": area / rest_area}
    for name, sel, r in (("stretch_course", ~wale, rc), ("stretch_wale", wale, rw)):
        total = np.bincount(faces[sel], weights=slot_len[sel], minlength=m.n_faces)
        count = np.bincount(faces[sel], minlength=m.n_faces)
        out[name] = np.divide(total, count * r, out=np.ones(m.n_faces), where=count > 0)
    return out


@dataclass
class _Setup:
    """What a run holds fixed (lengths in stitch sizes unless named scene units).

    S: the subdivision surface (scene units); area: its area (scene units squared); rc, rw:
    course and wale rest lengths (scene units); surf: the surface's triangles in stitch sizes;
    constrained: whether the vertices stay on it; el: the springs, struts and shear elements;
    model: the force model; border_v: (B,) int64 vertices held on the surface's border (empty
    when free); inner_v: (V-B,) int64 the others; border_edge: (B,) int64 the border edge each
    border vertex is on (updated in place by every walk); mode: (V,) int8 filter of each vertex
    (0 free, 1 on the surface, 2 on its border); tangent: (V, 3) float64 border tangents,
    rewritten every step; areas_before: (F, 3) vector areas, or (F,) signed areas along the
    surface when constrained, before relaxing; h: the time step; time_scale: h times the
    stiffest spring; threshold: the convergence tolerance per step; stop_on: "shape" or
    "motion".
    """

    S: SubdivisionSurface
    area: float
    rc: float
    rw: float
    surf: TriangleSurface
    constrained: bool
    el: Elements
    model: ForceModel
    border_v: np.ndarray
    inner_v: np.ndarray
    border_edge: np.ndarray
    mode: np.ndarray
    tangent: np.ndarray
    areas_before: np.ndarray
    h: float
    time_scale: float
    threshold: float
    stop_on: str


@dataclass
class _State:
    """The moving state: X (V, 3) float64 positions in stitch sizes; tri (V,) int64 surface
    triangle of each vertex; bary (V, 3) float64 its barycentric coordinates there; normal
    (V, 3) float64 the frozen surface normals (zeros when free); old_lengths (E,) float64 edge
    lengths after the last step."""

    X: np.ndarray
    tri: np.ndarray
    bary: np.ndarray
    normal: np.ndarray
    old_lengths: np.ndarray


@dataclass
class _Watch:
    """What the divergence checks compare with: the first energy and residual, and the lowest
    energy so far."""

    energy0: float | None = None
    residual0: float | None = None
    lowest: float = np.inf


@dataclass
class _Outcome:
    """How the step loop ended: converged, the reason (empty when it reached the step cap)
    and whether a step stalled."""

    converged: bool = False
    reason: str = ""
    stalled: bool = False


def _orientation(sm: KnitMesh, constrained: bool, va: np.ndarray,
                 normal: np.ndarray) -> np.ndarray:
    """Per face: signed area along the surface (constrained, (F,)) or the vector area (free,
    (F, 3)); va: (F, 3) vector areas, normal: (V, 3)."""
    if not constrained:
        return va
    return face_normal_areas(va, normal, sm.face_offsets, sm.face_vertices)


def _surface_and_rest(sm: KnitMesh, im: KnitMesh,
                      params: Params) -> tuple[SubdivisionSurface, float, float, float,
                                          TriangleSurface]:
    """(subdivision surface, its area, r_course, r_wale, the surface in stitch sizes)."""
    S = subdivide(im.vertices, im.face_offsets, im.face_vertices, int(params.levels))
    area = surface_area(S.vertices, S.triangles)
    if params.rest_lengths:
        rc, rw = (float(x) for x in params.rest_lengths)
    else:
        rc, rw = rest_lengths(area, sm.n_faces, float(params.alpha), float(params.aspect))
    scale = rc
    surf = TriangleSurface(S.vertices / scale, S.triangles,
                           vertex_normals(S.vertices, S.triangles), border_edges(S.triangles))
    return S, area, rc, rw, surf


FOLD_FIX = ("make the input mesh's faces there rounder: remesh with a smaller face_stitches "
            "(e.g. [2, 2]) or a smaller stitch_size, or mend those faces in the labelled mesh")


def fold_hint(S: SubdivisionSurface) -> str:
    """Where the subdivided surface folds over (numerics.subdivision.folded_faces), as a hint
    for a run that stalled, or "" where it does not. Not a refusal: a remeshed hole's notch
    faces fold their surface by 120 to 150 degrees and still relax with no face inverted; a
    pleat of 150 to 170 degrees at a coarse T-shirt's underarms stalls the first step."""
    faces, turn = folded_faces(S)
    if not len(faces):
        return ""
    shown = ", ".join(f"{f} ({t:.0f} degrees)" for f, t in zip(faces[:12], turn[:12]))
    return (f"the input mesh's Catmull-Clark surface folds over at {len(faces)} input face(s): "
            f"{shown}{' ...' if len(faces) > 12 else ''} (neighbouring surface triangles turn "
            "by more than 120 degrees: faces with reflex corners, or long and thin beside short "
            "neighbours); stitches there fold as soon as they move")


@dataclass
class _Placed:
    """The stitch vertices placed on the surface: X (V, 3) float64 stitch sizes, tri (V,) int64,
    bary (V, 3) float64; border_v (B,) int64 vertices held on the border (empty when free),
    inner_v (V-B,) int64 the others, border_edge (B,) int64 the border edge of each."""

    X: np.ndarray
    tri: np.ndarray
    bary: np.ndarray
    border_v: np.ndarray
    inner_v: np.ndarray
    border_edge: np.ndarray


def _start_positions(sm: KnitMesh, im: KnitMesh, S: SubdivisionSurface, surf: TriangleSurface,
                     constrained: bool) -> _Placed:
    """The stitch vertices placed on the surface through their input faces, border vertices
    moved onto its border when constrained."""
    tri, bary = locate(S, im.face_offsets, im.face_vertices, im.vertices, sm.vertex_parent_face,
                       sm.vertex_parent_offsets, sm.vertex_parent_weights)
    X = np.einsum("pk,pkd->pd", bary, surf.vertices[surf.triangles[tri]])
    on_border = np.zeros(len(X), dtype=bool)
    on_border[sm.edges[sm.edge_faces[:, 1] < 0].ravel()] = True
    border_v = np.flatnonzero(on_border) if constrained and len(surf.border) else np.zeros(0, np.int64)
    inner_v = np.flatnonzero(~np.isin(np.arange(len(X)), border_v))
    border_edge = surf.nearest_border_edge(X[border_v]) if border_v.size else np.zeros(0, np.int64)
    if border_v.size:
        X[border_v], _ = surf.project_border(X[border_v], border_edge)
        _, bary[border_v] = surf.project(X[border_v], tri_b := tri[border_v].copy())
        tri[border_v] = tri_b
    return _Placed(X, tri, bary, border_v, inner_v, border_edge)


def _set_up(sm: KnitMesh, im: KnitMesh, params: Params) -> tuple[_Setup, _State]:
    """Surface, rest lengths, starting positions, force model and stopping rule of a run."""
    S, area, rc, rw, surf = _surface_and_rest(sm, im, params)
    constrained = bool(params.constrained)
    el = build_elements(sm)
    rest = np.where(el.kind == 0, 1.0, np.where(el.kind == 1, rw / rc, math.hypot(1.0, rw / rc)))
    at = _start_positions(sm, im, S, surf, constrained)
    X = at.X
    corners = face_corners(sm)
    normal = surf.face_normals(at.tri) if constrained else np.zeros_like(X)
    model = ForceModel(len(X), el.springs, rest, params.kappa_stretch, el.struts, rw / rc,
                       params.kappa_wale, el.shear, params.kappa_shear, corners,
                       guarded_corner_areas(sm, X, normal, corners) if constrained else None,
                       params.kappa_area if constrained else 0.0, params.area_threshold)
    areas_before = _orientation(sm, constrained,
                                vector_areas(X, sm.face_offsets, sm.face_vertices), normal)
    h = float(params.step)
    # the step in units of the stiffest spring's relaxation time: convergence is judged per unit
    # of it, so soft springs or a tiny step do not look converged because nothing moved
    time_scale = h * max(float(params.kappa_stretch), float(params.kappa_wale))
    threshold = float(params.tolerance) * min(1.0, time_scale)
    stop_on = params.stop_on
    old_lengths = np.linalg.norm(X[sm.edges[:, 1]] - X[sm.edges[:, 0]], axis=1)
    mode = np.full(len(X), 1 if constrained else 0, dtype=np.int8)
    mode[at.border_v] = 2
    tangent = np.zeros_like(X)
    setup = _Setup(S, area, rc, rw, surf, constrained, el, model, at.border_v, at.inner_v,
                   at.border_edge, mode, tangent, areas_before, h, time_scale, threshold, stop_on)
    return setup, _State(X, at.tri, at.bary, normal, old_lengths)


def _move(run: _Setup, state: _State,
          dx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions (V, 3), triangles (V,), barycentric coordinates (V, 3)) after moving by dx
    (V, 3) on the surface."""
    X, tri, bary, surf = state.X, state.tri, state.bary, run.surf
    inner_v, border_v = run.inner_v, run.border_v
    target = X + dx
    if not run.constrained:
        return target, tri, bary
    new, t_new, b_new = np.empty_like(X), tri.copy(), bary.copy()
    new[inner_v], b_new[inner_v] = surf.project(target[inner_v], t_i := tri[inner_v].copy())
    t_new[inner_v] = t_i
    if border_v.size:
        new[border_v], _ = surf.project_border(target[border_v], run.border_edge)
        _, b_new[border_v] = surf.project(new[border_v], t_b := tri[border_v].copy())
        t_new[border_v] = t_b
    return new, t_new, b_new


def _checked_forces(run: _Setup, state: _State, watch: _Watch, params: Params,
                    step: int) -> tuple[np.ndarray, float, float]:
    """(forces (V, 3), energy, rms filtered residual) at the state; raises RelaxError when the
    energy or residual is not finite or the energy rose DIVERGED_ENERGY times its lowest."""
    X, normal, model = state.X, state.normal, run.model
    if run.constrained:
        if run.border_v.size:
            run.tangent[run.border_v] = run.surf.border_tangent(run.border_edge)
    model.start_step(X, normal)
    F, energy = model.forces(X)
    watch.energy0 = energy if watch.energy0 is None else watch.energy0
    residual = float(np.sqrt(np.mean(np.sum(filtered(F, run.mode, normal, run.tangent) ** 2,
                                            axis=1))))
    if not (np.isfinite(energy) and np.isfinite(residual)):
        raise RelaxError(f"diverged: the energy is not finite at step {step}",
                         element=f"step {step}", fix=_divergence_fix(params))
    watch.lowest = min(watch.lowest, energy)
    watch.residual0 = residual if watch.residual0 is None else watch.residual0
    if energy > DIVERGED_ENERGY * watch.lowest > 0:
        raise RelaxError(f"diverged: by step {step} the energy went from {watch.energy0:.4g} "
                         f"(lowest {watch.lowest:.4g}) to {energy:.4g} and the residual from "
                         f"{watch.residual0:.3g} to {residual:.3g}", element=f"step {step}",
                         fix=_divergence_fix(params))
    return F, energy, residual


def _solved_step(run: _Setup, state: _State, F: np.ndarray, params: Params, step: int,
                 residual: float) -> CGResult:
    """The backward Euler step's motion (V, 3) from the modified CG solve; raises RelaxError
    when it is not finite."""
    h = run.h
    x, iterations, rel = solve(run.model, h * F, h, run.model.diagonal(h), run.mode,
                               state.normal, run.tangent, float(params.cg_tolerance),
                               int(params.cg_max_iterations))
    cg = CGResult(x, int(iterations), float(rel), rel <= float(params.cg_tolerance))
    if not np.isfinite(cg.x).all():
        raise RelaxError(f"diverged: the step's solve gave non-finite motion at step {step} "
                         f"(residual {residual:.3g}, CG {cg.iterations} iterations)",
                         element=f"step {step}", fix=_divergence_fix(params))
    return cg


def _backtracked(run: _Setup, state: _State, dx: np.ndarray, energy: float
                 ) -> tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray]] | None:
    """(fraction, moved state as _move gives it) of the largest fraction 1, 1/2, ... of the
    motion dx (V, 3) that does not raise the energy, None after MAX_HALVINGS halvings."""
    # the step is halved until the energy (with this step's frozen rest lengths and normals)
    # does not grow; the barrier's energy is infinite past a fold, and a step is also refused
    # if a corner is folded against the normals of the surface triangles it moves onto (the
    # next step's frozen normals: a vertex that crosses a crease of the surface sees its
    # normal turn)
    fraction = 1.0
    for _ in range(MAX_HALVINGS + 1):
        new, t_new, b_new = _move(run, state, fraction * dx)
        if (run.model.energy(new) <= energy + ENERGY_SLACK * abs(energy)
                and not (run.constrained and run.model.folds(new, run.surf.face_normals(t_new)))):
            return fraction, (new, t_new, b_new)
        fraction *= 0.5
    return None


def _advance(sm: KnitMesh, run: _Setup, state: _State,
             moved: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[float, float]:
    """Moves the state to ``moved``, refreezing the normals; returns (largest vertex motion,
    largest change of an edge length), stitch sizes."""
    new, t_new, b_new = moved
    motion = float(np.sqrt(np.max(np.sum((new - state.X) ** 2, axis=1))))
    lengths = np.linalg.norm(new[sm.edges[:, 1]] - new[sm.edges[:, 0]], axis=1)
    shape_change = float(np.max(np.abs(lengths - state.old_lengths))) if len(lengths) else 0.0
    state.old_lengths = lengths
    state.X, state.tri, state.bary = new, t_new, b_new
    if run.constrained:
        state.normal = run.surf.face_normals(state.tri)      # also the next step's frozen normals
    return motion, shape_change


def _step_record(sm: KnitMesh, run: _Setup, state: _State, t0: float, step: int,
                 residual: float, energy: float, motion: float, shape_change: float,
                 cg: CGResult, fraction: float) -> dict:
    """One history record (HISTORY_FIELDS) of a step just made."""
    areas = vector_areas(state.X, sm.face_offsets, sm.face_vertices)
    now = _orientation(sm, run.constrained, areas, state.normal)
    return {"wall_time": time.perf_counter() - t0, "step": step, "residual": residual,
            "energy": float(energy), "max_motion": motion,
            "max_shape_change": shape_change, "cg_iterations": cg.iterations,
            "cg_residual": cg.relative_residual, "step_fraction": fraction,
            "inverted_faces": len(inverted_faces(run.areas_before, now)),
            "degenerate_faces": len(degenerate_faces(np.linalg.norm(areas, axis=1)))}


def _run_steps(sm: KnitMesh, run: _Setup, state: _State, params: Params, history: dict,
               on_step) -> _Outcome:
    """The backward Euler steps until converged, stalled or the step cap; appends each step's
    record to history and calls on_step(step, record, X)."""
    out, watch = _Outcome(), _Watch()
    t0 = time.perf_counter()
    for step in range(1, int(params.max_steps) + 1):
        F, energy, residual = _checked_forces(run, state, watch, params, step)
        cg = _solved_step(run, state, F, params, step, residual)
        found = _backtracked(run, state, cg.x, energy)
        if found is None:
            out.reason = (f"not converged: stalled at step {step}: no fraction of the step down "
                          f"to 1/{2 ** MAX_HALVINGS} lowered the energy (residual {residual:.3g})")
            out.stalled = True
            break
        fraction, moved = found
        motion, shape_change = _advance(sm, run, state, moved)
        record = _step_record(sm, run, state, t0, step, residual, energy, motion, shape_change,
                              cg, fraction)
        for k, val in record.items():
            history[k].append(val)
        if on_step:
            on_step(step, record, state.X)
        measure = shape_change if run.stop_on == "shape" else motion
        if measure < run.threshold and fraction == 1.0:
            out.converged = True
            what = "change of an edge length" if run.stop_on == "shape" else "motion"
            out.reason = (f"converged: the largest {what} in step {step} was {measure:.3g} "
                          f"stitch sizes, below the tolerance {run.threshold:.3g}")
            break
    return out


def _stop_reason(sm: KnitMesh, run: _Setup, out: _Outcome, params: Params, history: dict) -> str:
    """Why the run stopped, with hints when it did not converge; raises RelaxError when no step
    was made."""
    reason = out.reason
    folds = fold_hint(run.S) if out.stalled and run.constrained else ""
    if not history["step"]:
        raise RelaxError((reason or "no step was made") + (f"; {folds}" if folds else ""),
                         element="step 1", fix=FOLD_FIX if folds else _divergence_fix(params))
    if not out.converged and (out.stalled or not reason):
        # a run that stalls is told why as one that reaches the step cap (which of the two a
        # hopeless case such as rest lengths far too long for the surface comes to turns on the
        # last bits of its sums)
        if not out.stalled:
            last = history["max_shape_change" if run.stop_on == "shape" else "max_motion"][-1]
            what = "change of an edge length" if run.stop_on == "shape" else "motion"
            reason = (f"not converged: stopped at the step cap max_steps = {params.max_steps} "
                      f"with a largest {what} of {last:.3g} stitch sizes (tolerance "
                      f"{run.threshold:.3g})")
        reason += _not_converged_hints(params, history, run.time_scale, (run.rc, run.rw),
                                       rest_lengths(run.area, sm.n_faces, float(params.alpha),
                                                    float(params.aspect)))
        reason += f"; {folds}" if folds else ""
    return reason


def _relax_result(sm: KnitMesh, im: KnitMesh, run: _Setup, state: _State, history: dict,
                  converged: bool, reason: str, setup_seconds: float) -> RelaxResult:
    """The result: positions in scene units, places on the input mesh, face metrics and the
    faces inverted or degenerate at the end."""
    X, tri, bary, rc, rw = state.X, state.tri, state.bary, run.rc, run.rw
    if run.constrained:
        pf, po, pw = face_places(run.S, im.face_offsets, im.face_vertices, im.vertices, tri, bary)
    else:
        pf, po, pw = sm.vertex_parent_face, sm.vertex_parent_offsets, sm.vertex_parent_weights
    n_sub = np.bincount(run.el.subquad_face, minlength=sm.n_faces)
    positions = X * rc
    metrics = face_metrics(sm, positions, rc, rw, n_sub)
    areas = vector_areas(X, sm.face_offsets, sm.face_vertices)
    inverted = inverted_faces(run.areas_before, _orientation(sm, run.constrained, areas,
                                                             state.normal))
    degenerate = degenerate_faces(np.linalg.norm(areas, axis=1))
    return RelaxResult(positions, (rc, rw), {k: np.asarray(v) for k, v in history.items()},
                       converged, reason, pf, po, pw, metrics, setup_seconds, inverted,
                       degenerate)


def relax(sm: KnitMesh, im: KnitMesh, params, on_step=None, log=None) -> RelaxResult:
    """Relax a stitch mesh on the subdivision surface of its input mesh (see module docstring).

    params: the [mesh-relax] parameters (a Params or a mapping of them all); on_step(step,
    record, X): called after every step with the history record and the positions X (V, 3) in
    stitch sizes (read only).
    """
    params = STAGE.params(params)
    log = log or (lambda msg: None)
    t_setup = time.perf_counter()
    run, state = _set_up(sm, im, params)
    history = {k: [] for k in HISTORY_FIELDS}
    setup = time.perf_counter() - t_setup
    log(f"surface: Catmull-Clark level {int(params.levels)}, {len(run.S.triangles)} "
        f"triangles, area {run.area:.6g}; rest lengths course {run.rc:.6g}, wale {run.rw:.6g} "
        f"(setup {setup:.2f} s)")
    out = _run_steps(sm, run, state, params, history, on_step)
    reason = _stop_reason(sm, run, out, params, history)
    return _relax_result(sm, im, run, state, history, out.converged, reason, setup)


def guarded_corner_areas(sm: KnitMesh, X: np.ndarray, normal: np.ndarray,
                         corners: np.ndarray) -> np.ndarray:
    """(C,) signed corner areas of the starting state along the surface normals, the inversion
    barrier's reference; 0 (unguarded) for a corner turned against its own face (a reflex
    corner) or one that is nearly straight (under STRAIGHT_CORNER of its face's area: the
    middle of three stitches along one side of an increase, where the slightest motion or a
    turn of the surface normal would flip the sign of an area that guards nothing)."""
    area0 = np.zeros(len(corners))
    corner_areas(X, normal, corners, area0)
    face = sm.slot_faces()
    va = vector_areas(X, sm.face_offsets, sm.face_vertices)
    face_side = np.einsum("ci,ci->c", va[face], normal[corners[:, 1]])
    face_area = np.linalg.norm(va, axis=1)[face]
    keep = (area0 * face_side > 0) & (np.abs(area0) > STRAIGHT_CORNER * face_area)
    return np.where(keep, area0, 0.0)


def _divergence_fix(params: Params) -> str:
    """What to change when a run diverges: the spring far stiffer than the stretch springs (the
    struts then stretch the wale edges without bound), or else the step."""
    stretch = float(params.kappa_stretch)
    ratios = {k: float(getattr(params, k)) / stretch for k in ("kappa_shear", "kappa_wale")}
    worst = max(ratios, key=ratios.get)
    if ratios[worst] > STIFFNESS_RATIO:
        return (f"{worst} = {getattr(params, worst):g} is {ratios[worst]:.3g} times kappa_stretch = "
                f"{stretch:g}: keep the stiffnesses within a factor {STIFFNESS_RATIO:g} of "
                "kappa_stretch (defaults: kappa_stretch 2, kappa_shear 0.2, kappa_wale 2)")
    return (f"lower step (now {params.step:g}; default 10), or check the stitch mesh for "
            "collapsed faces")


def _not_converged_hints(params: Params, history: dict, time_scale: float,
                         rest: tuple[float, float], area_rest: tuple[float, float]) -> str:
    """Why a capped run may not have converged, from what the parameters and history show."""
    hints = []
    if time_scale < 1.0:
        hints.append(f"step x stiffness = {time_scale:.3g}: the springs need about "
                     f"{1.0 / time_scale:.3g} steps to relax; raise step (or max_steps)")
    res = history["residual"]
    if res[-1] > 10 * res[0]:
        ratio = rest[0] / area_rest[0]
        if params.rest_lengths and not 0.5 < ratio < 2.0:
            hints.append(f"the residual grew from {res[0]:.3g} to {res[-1]:.3g}: the rest lengths "
                         f"({rest[0]:.4g}, {rest[1]:.4g}) are {ratio:.3g} times what the surface "
                         "area gives, so the stitches cannot fit it")
        else:
            hints.append(f"the residual grew from {res[0]:.3g} to {res[-1]:.3g}")
    if history["inverted_faces"][-1]:
        hints.append(f"{history['inverted_faces'][-1]} faces are inverted")
    return "".join(f"; {h}" for h in hints)
