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
from stitchmesh.numerics.subdivision import (face_places, locate, subdivide, surface_area,
                                             vertex_normals)
from stitchmesh.numerics.surface_walk import TriangleSurface, border_edges
from stitchmesh.numerics.face_quality import (degenerate_faces, face_normal_areas, inverted_faces,
                                              vector_areas)
from stitchmesh.stages.mesh_relax.elements import build_elements, face_corners
from stitchmesh.stages.mesh_relax.forces import ForceModel, corner_areas
from stitchmesh.stages.mesh_relax.solver import solve
from stitchmesh.stages.mesh_relax.spec import HISTORY

HISTORY_FIELDS = tuple(HISTORY)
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


def relax(sm: KnitMesh, im: KnitMesh, params: dict, on_step=None, log=None) -> RelaxResult:
    """Relax a stitch mesh on the subdivision surface of its input mesh (see module docstring).

    params: resolved [mesh-relax] parameters; on_step(step, record, X): called after every step
    with the history record and the positions X (V, 3) in stitch sizes (read only).
    """
    log = log or (lambda msg: None)
    t_setup = time.perf_counter()
    levels = int(params["levels"])
    S = subdivide(im.vertices, im.face_offsets, im.face_vertices, levels)
    area = surface_area(S.vertices, S.triangles)
    if params.get("rest_lengths"):
        rc, rw = (float(x) for x in params["rest_lengths"])
    else:
        rc, rw = rest_lengths(area, sm.n_faces, float(params["alpha"]), float(params["aspect"]))
    scale = rc
    surf = TriangleSurface(S.vertices / scale, S.triangles,
                           vertex_normals(S.vertices, S.triangles), border_edges(S.triangles))
    tri, bary = locate(S, im.face_offsets, im.face_vertices, im.vertices, sm.vertex_parent_face,
                       sm.vertex_parent_offsets, sm.vertex_parent_weights)
    X = np.einsum("pk,pkd->pd", bary, surf.vertices[surf.triangles[tri]])
    constrained = bool(params["constrained"])
    el = build_elements(sm)
    rest = np.where(el.kind == 0, 1.0, np.where(el.kind == 1, rw / rc, math.hypot(1.0, rw / rc)))
    on_border = np.zeros(len(X), dtype=bool)
    on_border[sm.edges[sm.edge_faces[:, 1] < 0].ravel()] = True
    border_v = np.flatnonzero(on_border) if constrained and len(surf.border) else np.zeros(0, np.int64)
    inner_v = np.flatnonzero(~np.isin(np.arange(len(X)), border_v))
    border_edge = surf.nearest_border_edge(X[border_v]) if border_v.size else np.zeros(0, np.int64)
    if border_v.size:
        X[border_v], _ = surf.project_border(X[border_v], border_edge)
        _, bary[border_v] = surf.project(X[border_v], tri_b := tri[border_v].copy())
        tri[border_v] = tri_b
    corners = face_corners(sm)
    normal = surf.face_normals(tri) if constrained else np.zeros_like(X)
    model = ForceModel(len(X), el.springs, rest, params["kappa_stretch"], el.struts, rw / rc,
                       params["kappa_wale"], el.shear, params["kappa_shear"], corners,
                       guarded_corner_areas(sm, X, normal, corners) if constrained else None,
                       params["kappa_area"] if constrained else 0.0, params["area_threshold"])
    def orientation(va, normal):
        """Per face: signed area along the surface (constrained) or the vector area (free)."""
        if not constrained:
            return va
        return face_normal_areas(va, normal, sm.face_offsets, sm.face_vertices)

    areas_before = orientation(vector_areas(X, sm.face_offsets, sm.face_vertices), normal)
    h = float(params["step"])
    # the step in units of the stiffest spring's relaxation time: convergence is judged per unit
    # of it, so soft springs or a tiny step do not look converged because nothing moved
    time_scale = h * max(float(params["kappa_stretch"]), float(params["kappa_wale"]))
    threshold = float(params["tolerance"]) * min(1.0, time_scale)
    stop_on = params.get("stop_on", "shape")
    old_lengths = np.linalg.norm(X[sm.edges[:, 1]] - X[sm.edges[:, 0]], axis=1)
    mode = np.full(len(X), 1 if constrained else 0, dtype=np.int8)
    mode[border_v] = 2
    tangent = np.zeros_like(X)
    history = {k: [] for k in HISTORY_FIELDS}
    setup = time.perf_counter() - t_setup
    log(f"surface: Catmull-Clark level {levels}, {len(S.triangles)} triangles, area {area:.6g}; "
        f"rest lengths course {rc:.6g}, wale {rw:.6g} (setup {setup:.2f} s)")

    def move(dx):
        """Positions, triangles and barycentric coordinates after moving by dx on the surface."""
        target = X + dx
        if not constrained:
            return target, tri, bary
        new, t_new, b_new = np.empty_like(X), tri.copy(), bary.copy()
        new[inner_v], b_new[inner_v] = surf.project(target[inner_v], t_i := tri[inner_v].copy())
        t_new[inner_v] = t_i
        if border_v.size:
            new[border_v], _ = surf.project_border(target[border_v], border_edge)
            _, b_new[border_v] = surf.project(new[border_v], t_b := tri[border_v].copy())
            t_new[border_v] = t_b
        return new, t_new, b_new

    converged, reason, energy0, residual0, lowest = False, "", None, None, np.inf
    stalled = False
    t0 = time.perf_counter()
    for step in range(1, int(params["max_steps"]) + 1):
        if constrained:
            if border_v.size:
                tangent[border_v] = surf.border_tangent(border_edge)
        model.start_step(X, normal)
        F, energy = model.forces(X)
        energy0 = energy if energy0 is None else energy0
        residual = float(np.sqrt(np.mean(np.sum(filtered(F, mode, normal, tangent) ** 2, axis=1))))
        if not (np.isfinite(energy) and np.isfinite(residual)):
            raise RelaxError(f"diverged: the energy is not finite at step {step}",
                             element=f"step {step}", fix=_divergence_fix(params))
        lowest = min(lowest, energy)
        residual0 = residual if residual0 is None else residual0
        if energy > DIVERGED_ENERGY * lowest > 0:
            raise RelaxError(f"diverged: by step {step} the energy went from {energy0:.4g} (lowest "
                             f"{lowest:.4g}) to {energy:.4g} and the residual from "
                             f"{residual0:.3g} to {residual:.3g}", element=f"step {step}",
                             fix=_divergence_fix(params))
        x, iterations, rel = solve(model, h * F, h, model.diagonal(h), mode, normal, tangent,
                                   float(params["cg_tolerance"]), int(params["cg_max_iterations"]))
        cg = CGResult(x, int(iterations), float(rel), rel <= float(params["cg_tolerance"]))
        if not np.isfinite(cg.x).all():
            raise RelaxError(f"diverged: the step's solve gave non-finite motion at step {step} "
                             f"(residual {residual:.3g}, CG {cg.iterations} iterations)",
                             element=f"step {step}", fix=_divergence_fix(params))
        # backtracking: the step is halved until the energy (with this step's frozen rest
        # lengths and normals) does not grow; the barrier's energy is infinite past a fold,
        # and a step is also refused if a corner is folded against the normals of the surface
        # triangles it moves onto (the next step's frozen normals: a vertex that crosses a
        # crease of the surface sees its normal turn)
        fraction = 1.0
        for _ in range(MAX_HALVINGS + 1):
            new, t_new, b_new = move(fraction * cg.x)
            if (model.energy(new) <= energy + ENERGY_SLACK * abs(energy)
                    and not (constrained and model.folds(new, surf.face_normals(t_new)))):
                break
            fraction *= 0.5
        else:
            reason = (f"not converged: stalled at step {step}: no fraction of the step down to "
                      f"1/{2 ** MAX_HALVINGS} lowered the energy (residual {residual:.3g})")
            stalled = True
            break
        motion = float(np.sqrt(np.max(np.sum((new - X) ** 2, axis=1))))
        lengths = np.linalg.norm(new[sm.edges[:, 1]] - new[sm.edges[:, 0]], axis=1)
        shape_change = float(np.max(np.abs(lengths - old_lengths))) if len(lengths) else 0.0
        old_lengths = lengths
        X, tri, bary = new, t_new, b_new
        if constrained:
            normal = surf.face_normals(tri)      # also the next step's frozen normals
        areas = vector_areas(X, sm.face_offsets, sm.face_vertices)
        record = {"wall_time": time.perf_counter() - t0, "step": step, "residual": residual,
                  "energy": float(energy), "max_motion": motion,
                  "max_shape_change": shape_change, "cg_iterations": cg.iterations,
                  "cg_residual": cg.relative_residual, "step_fraction": fraction,
                  "inverted_faces": len(inverted_faces(areas_before, orientation(areas, normal))),
                  "degenerate_faces": len(degenerate_faces(np.linalg.norm(areas, axis=1)))}
        for k, val in record.items():
            history[k].append(val)
        if on_step:
            on_step(step, record, X)
        measure = shape_change if stop_on == "shape" else motion
        if measure < threshold and fraction == 1.0:
            converged = True
            what = "change of an edge length" if stop_on == "shape" else "motion"
            reason = (f"converged: the largest {what} in step {step} was {measure:.3g} stitch "
                      f"sizes, below the tolerance {threshold:.3g}")
            break
    if not history["step"]:
        raise RelaxError(reason or "no step was made", element="step 1",
                         fix=_divergence_fix(params))
    if not converged and (stalled or not reason):
        # a run that stalls is told why as one that reaches the step cap (which of the two a
        # hopeless case such as rest lengths far too long for the surface comes to turns on the
        # last bits of its sums)
        if not stalled:
            last = history["max_shape_change" if stop_on == "shape" else "max_motion"][-1]
            what = "change of an edge length" if stop_on == "shape" else "motion"
            reason = (f"not converged: stopped at the step cap max_steps = {params['max_steps']} "
                      f"with a largest {what} of {last:.3g} stitch sizes (tolerance "
                      f"{threshold:.3g})")
        reason += _not_converged_hints(params, history, time_scale, (rc, rw),
                                       rest_lengths(area, sm.n_faces, float(params["alpha"]),
                                                    float(params["aspect"])))
    if constrained:
        pf, po, pw = face_places(S, im.face_offsets, im.face_vertices, im.vertices, tri, bary)
    else:
        pf, po, pw = sm.vertex_parent_face, sm.vertex_parent_offsets, sm.vertex_parent_weights
    n_sub = np.bincount(el.subquad_face, minlength=sm.n_faces)
    positions = X * scale
    metrics = face_metrics(sm, positions, rc, rw, n_sub)
    areas = vector_areas(X, sm.face_offsets, sm.face_vertices)
    inverted = inverted_faces(areas_before, orientation(areas, normal))
    degenerate = degenerate_faces(np.linalg.norm(areas, axis=1))
    return RelaxResult(positions, (rc, rw), {k: np.asarray(v) for k, v in history.items()},
                       converged, reason, pf, po, pw, metrics, setup, inverted, degenerate)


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


def _divergence_fix(params: dict) -> str:
    """What to change when a run diverges: the spring far stiffer than the stretch springs (the
    struts then stretch the wale edges without bound), or else the step."""
    stretch = float(params["kappa_stretch"])
    ratios = {k: float(params[k]) / stretch for k in ("kappa_shear", "kappa_wale")}
    worst = max(ratios, key=ratios.get)
    if ratios[worst] > STIFFNESS_RATIO:
        return (f"{worst} = {params[worst]:g} is {ratios[worst]:.3g} times kappa_stretch = "
                f"{stretch:g}: keep the stiffnesses within a factor {STIFFNESS_RATIO:g} of "
                "kappa_stretch (defaults: kappa_stretch 2, kappa_shear 0.2, kappa_wale 2)")
    return (f"lower step (now {params['step']:g}; default 10), or check the stitch mesh for "
            "collapsed faces")


def _not_converged_hints(params: dict, history: dict, time_scale: float,
                         rest: tuple[float, float], area_rest: tuple[float, float]) -> str:
    """Why a capped run may not have converged, from what the parameters and history show."""
    hints = []
    if time_scale < 1.0:
        hints.append(f"step x stiffness = {time_scale:.3g}: the springs need about "
                     f"{1.0 / time_scale:.3g} steps to relax; raise step (or max_steps)")
    res = history["residual"]
    if res[-1] > 10 * res[0]:
        ratio = rest[0] / area_rest[0]
        if params.get("rest_lengths") and not 0.5 < ratio < 2.0:
            hints.append(f"the residual grew from {res[0]:.3g} to {res[-1]:.3g}: the rest lengths "
                         f"({rest[0]:.4g}, {rest[1]:.4g}) are {ratio:.3g} times what the surface "
                         "area gives, so the stitches cannot fit it")
        else:
            hints.append(f"the residual grew from {res[0]:.3g} to {res[-1]:.3g}")
    if history["inverted_faces"][-1]:
        hints.append(f"{history['inverted_faces'][-1]} faces are inverted")
    return "".join(f"; {h}" for h in hints)
