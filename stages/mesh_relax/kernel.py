"""The mesh-relax kernel (paper 6.1): arrays in, relaxed positions and a history out.

1. Catmull-Clark subdivide the input mesh (``levels``) and triangulate it; map every stitch
   vertex onto that surface through its input face and mean value coordinates.
2. Rest lengths from N r_wale r_course = alpha A and r_wale = a r_course (A: area of the
   subdivided surface, N: stitch faces), unless given.
3. Backward Euler steps of dx/dt = f(x): (I - h df/dx) dx = h f, solved by the modified
   conjugate gradient method of Baraff and Witkin with a per-vertex filter that removes the
   normal component (border vertices keep only the border's tangent); the vertices then move on
   the triangle surface (border vertices along its border) in the direction of dx.
4. Stop when the largest motion in a step falls below ``tolerance`` stitch sizes (times the
   step when it is below 1) (converged), or after ``max_steps`` (not converged); either way the
   result says which, with a hint when the residual grew or the step is too small. The motion
   measured is, by default (``stop_on = "shape"``), the largest change of an edge length: on a
   surface with a symmetry (a tube, a cone) the whole mesh may keep turning slowly about the axis
   at no cost in energy, and that turning is not relaxation; ``stop_on = "motion"`` takes the
   largest vertex motion instead.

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
from stitchmesh.stages.mesh_relax.elements import build_elements
from stitchmesh.stages.mesh_relax.forces import ForceModel
from stitchmesh.stages.mesh_relax.solver import solve
from stitchmesh.stages.mesh_relax.spec import HISTORY

HISTORY_FIELDS = tuple(HISTORY)


@dataclass
class RelaxResult:
    """positions: (V, 3) relaxed, scene units; rest: (course, wale) rest lengths, scene units;
    history: per step arrays (HISTORY_FIELDS); converged / stop_reason: why it stopped;
    parent_face, parent_offsets, parent_weights: the vertices' new places on the input mesh;
    face_metrics: name -> (F,) stretch and compression ratios to rest."""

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
    model = ForceModel(len(X), el.springs, rest, params["kappa_stretch"], el.struts, rw / rc,
                       params["kappa_wale"], el.shear, params["kappa_shear"])
    on_border = np.zeros(len(X), dtype=bool)
    on_border[sm.edges[sm.edge_faces[:, 1] < 0].ravel()] = True
    border_v = np.flatnonzero(on_border) if constrained and len(surf.border) else np.zeros(0, np.int64)
    inner_v = np.flatnonzero(~np.isin(np.arange(len(X)), border_v))
    border_edge = surf.nearest_border_edge(X[border_v]) if border_v.size else np.zeros(0, np.int64)
    if border_v.size:
        X[border_v], _ = surf.project_border(X[border_v], border_edge)
        _, bary[border_v] = surf.project(X[border_v], tri_b := tri[border_v].copy())
        tri[border_v] = tri_b
    h = float(params["step"])
    # motion per step scales with a small step, so the tolerance does too (a tiny step must not
    # look converged after one step)
    threshold = float(params["tolerance"]) * min(1.0, h)
    stop_on = params.get("stop_on", "shape")
    old_lengths = np.linalg.norm(X[sm.edges[:, 1]] - X[sm.edges[:, 0]], axis=1)
    mode = np.full(len(X), 1 if constrained else 0, dtype=np.int8)
    mode[border_v] = 2
    normal = np.zeros_like(X)
    tangent = np.zeros_like(X)
    history = {k: [] for k in HISTORY_FIELDS}
    setup = time.perf_counter() - t_setup
    log(f"surface: Catmull-Clark level {levels}, {len(S.triangles)} triangles, area {area:.6g}; "
        f"rest lengths course {rc:.6g}, wale {rw:.6g} (setup {setup:.2f} s)")
    converged, reason = False, ""
    t0 = time.perf_counter()
    for step in range(1, int(params["max_steps"]) + 1):
        model.start_step(X)
        F, energy = model.forces(X)
        if constrained:
            normal = surf.face_normals(tri)
            if border_v.size:
                tangent[border_v] = surf.border_tangent(border_edge)
        residual = float(np.sqrt(np.mean(np.sum(filtered(F, mode, normal, tangent) ** 2, axis=1))))
        x, iterations, rel = solve(model, h * F, h, model.diagonal(h), mode, normal, tangent,
                                   float(params["cg_tolerance"]), int(params["cg_max_iterations"]))
        cg = CGResult(x, int(iterations), float(rel), rel <= float(params["cg_tolerance"]))
        target = X + cg.x
        if not np.isfinite(target).all():
            raise RelaxError(f"the relaxation produced non-finite positions at step {step} "
                             f"(residual {residual:.3g}, CG {cg.iterations} iterations)",
                             element=f"step {step}",
                             fix="lower step, or check the stitch mesh for collapsed faces")
        if constrained:
            new = np.empty_like(X)
            new[inner_v], bary[inner_v] = surf.project(target[inner_v], tri_i := tri[inner_v].copy())
            tri[inner_v] = tri_i
            if border_v.size:
                new[border_v], _ = surf.project_border(target[border_v], border_edge)
                _, bary[border_v] = surf.project(new[border_v], tri_b := tri[border_v].copy())
                tri[border_v] = tri_b
        else:
            new = target
        motion = float(np.sqrt(np.max(np.sum((new - X) ** 2, axis=1))))
        lengths = np.linalg.norm(new[sm.edges[:, 1]] - new[sm.edges[:, 0]], axis=1)
        shape_change = float(np.max(np.abs(lengths - old_lengths))) if len(lengths) else 0.0
        old_lengths = lengths
        X = new
        record = {"wall_time": time.perf_counter() - t0, "step": step, "residual": residual,
                  "energy": float(energy), "max_motion": motion,
                  "max_shape_change": shape_change, "cg_iterations": cg.iterations,
                  "cg_residual": cg.relative_residual}
        for k, val in record.items():
            history[k].append(val)
        if on_step:
            on_step(step, record, X)
        measure = shape_change if stop_on == "shape" else motion
        if measure < threshold:
            converged = True
            what = "change of an edge length" if stop_on == "shape" else "motion"
            reason = (f"converged: the largest {what} in step {step} was {measure:.3g} stitch "
                      f"sizes, below the tolerance {threshold:.3g}")
            break
    if not converged:
        last = history["max_shape_change" if stop_on == "shape" else "max_motion"][-1]
        what = "change of an edge length" if stop_on == "shape" else "motion"
        reason = (f"not converged: stopped at the step cap max_steps = {params['max_steps']} "
                  f"with a largest {what} of {last:.3g} stitch sizes (tolerance {threshold:.3g})")
        res = history["residual"]
        if res[-1] > 10 * res[0]:
            reason += (f"; the residual grew from {res[0]:.3g} to {res[-1]:.3g}: the rest lengths "
                       f"({rc:.4g}, {rw:.4g}) are far too large for the surface, so stitches fold")
        elif h * int(params["max_steps"]) < 10:
            reason += f"; step = {h} is small: raise it or max_steps"
    if constrained:
        pf, po, pw = face_places(S, im.face_offsets, im.face_vertices, im.vertices, tri, bary)
    else:
        pf, po, pw = sm.vertex_parent_face, sm.vertex_parent_offsets, sm.vertex_parent_weights
    n_sub = np.bincount(el.subquad_face, minlength=sm.n_faces)
    positions = X * scale
    metrics = face_metrics(sm, positions, rc, rw, n_sub)
    return RelaxResult(positions, (rc, rw), {k: np.asarray(v) for k, v in history.items()},
                       converged, reason, pf, po, pw, metrics, setup)
