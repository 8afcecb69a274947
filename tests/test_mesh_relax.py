"""mesh-relax (paper 6.1): Jacobians against finite differences, vertices kept on the
subdivision surface and borders on its border, stretch evened out, energy decreasing at small
steps, flame ribbing relaxing unevenly, and stiff and extreme cases that stay finite."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import label_params
from stitchmesh.catalog import load_catalog
from stitchmesh.registry import stage_defaults
from stitchmesh.numerics import generators
from stitchmesh.numerics.mcg import modified_pcg
from stitchmesh.numerics.subdivision import subdivide
from stitchmesh.numerics.surface_walk import border_edges
from stitchmesh.stages.label.kernel import label_mesh
from stitchmesh.stages.mesh_relax.elements import build_elements
from stitchmesh.stages.mesh_relax.forces import ForceModel, jacobian_exact
from stitchmesh.stages.mesh_relax.kernel import relax
from stitchmesh.stages.mesh_relax.solver import solve
from stitchmesh.stages.pattern.kernel import run_edits
from stitchmesh.stages.pattern.library import PatternLibrary
from stitchmesh.stages.tessellate.kernel import tessellate


def stitch_mesh(gen, size, overrides=(), seeds=None, **kw):
    v, o, c = generators.GENERATORS[gen](**kw)
    lm = label_mesh(v, o, c, label_params(**({"seeds": seeds} if seeds else {}))).mesh
    res = tessellate(lm, size, dict(stage_defaults("tessellate"), overrides=list(overrides)))
    return res.mesh, res.input_mesh


def params(**kw):
    return dict(stage_defaults("mesh-relax"), **kw)


TUBE = stitch_mesh("tube", (0.1, 0.1), radius=0.5, height=1.0, segments=8, rings=4)


def model_for(sm, seed=0):
    el = build_elements(sm)
    rng = np.random.default_rng(seed)
    X = sm.vertices / 0.1 + 0.05 * rng.standard_normal(sm.vertices.shape)
    rest = np.where(el.kind == 0, 1.0, np.where(el.kind == 1, 0.9, np.hypot(1.0, 0.9)))
    m = ForceModel(len(X), el.springs, rest, 2.0, el.struts, 0.9, 2.0, el.shear, 0.2)
    m.start_step(X)
    return m, X


def test_analytic_jacobian_matches_finite_differences():
    sm, _ = stitch_mesh("sheet", (0.25, 0.25), width=1.0, height=0.75, columns=2, rows=2)
    m, X = model_for(sm)
    J = jacobian_exact(m, X)
    eps = 1e-6
    fd = np.zeros_like(J)
    for k in range(X.size):
        d = np.zeros(X.size)
        d[k] = eps
        fp = m.forces(X + d.reshape(X.shape))[0].ravel().copy()
        fm = m.forces(X - d.reshape(X.shape))[0].ravel().copy()
        fd[:, k] = (fp - fm) / (2 * eps)
    assert np.abs(J - fd).max() <= 1e-6 * max(1.0, np.abs(J).max())
    assert np.allclose(J, J.T, atol=1e-9), "forces derive from an energy: the Jacobian is symmetric"
    # the energy's gradient is minus the force
    F, E = m.forces(X)
    F = F.copy()
    g = np.array([(m.forces(X + eps * e.reshape(X.shape))[1] - m.forces(X - eps * e.reshape(X.shape))[1])
                  / (2 * eps) for e in np.eye(X.size)])
    assert np.abs(g + F.ravel()).max() < 1e-5 * max(1.0, np.abs(F).max())


def test_inversion_barrier_derivatives_match_finite_differences():
    from stitchmesh.stages.mesh_relax.elements import face_corners
    from stitchmesh.stages.mesh_relax.forces import corner_areas

    sm, _ = stitch_mesh("sheet", (0.25, 0.25), width=1.0, height=0.75, columns=2, rows=2)
    el = build_elements(sm)
    X0 = sm.vertices / 0.25
    normal = np.tile([0.0, 0.0, 1.0], (len(X0), 1))
    corners = face_corners(sm)
    area0 = np.zeros(len(corners))
    corner_areas(X0, normal, corners, area0)
    assert (area0 > 0).all()                        # the sheet's faces turn with +z
    rest = np.where(el.kind == 0, 1.0, np.where(el.kind == 1, 1.0, np.sqrt(2.0)))
    m = ForceModel(len(X0), el.springs, rest, 2.0, el.struts, 1.0, 2.0, el.shear, 0.2,
                   corners, area0, k_area=3.0, s_hat=0.5)
    X = X0.copy()
    X[:, 1] *= 0.3                                  # squash the rows: every corner at 0.3
    X += 0.01 * np.random.default_rng(3).standard_normal(X.shape) * [1, 1, 0]
    m.start_step(X, normal)
    F, _ = m.forces(X)
    assert (m.coef > 0).sum() == len(corners)       # the barrier acts on every corner
    J = jacobian_exact(m, X)
    eps = 1e-6
    fd = np.zeros_like(J)
    g = np.zeros(X.size)
    for k in range(X.size):
        d = np.zeros(X.size)
        d[k] = eps
        fp, ep = m.forces(X + d.reshape(X.shape))
        fp = fp.ravel().copy()
        fm, em = m.forces(X - d.reshape(X.shape))
        fd[:, k] = (fp - fm.ravel()) / (2 * eps)
        g[k] = (ep - em) / (2 * eps)
    F, _ = m.forces(X)
    assert np.abs(J - fd).max() <= 1e-6 * max(1.0, np.abs(J).max())
    assert np.abs(g + F.ravel()).max() < 1e-5 * max(1.0, np.abs(F).max())
    # the barrier pushes a squashed sheet back open: its force along y points outward
    top = X[:, 1] > X[:, 1].mean()
    assert F[top, 1].mean() > 0 and F[~top, 1].mean() < 0
    assert m.energy(np.where(top[:, None], X * [1, -1, 1], X)) == np.inf   # folded: no way through


def test_solver_matches_the_reference_modified_cg_and_is_positive_definite():
    sm, _ = TUBE
    m, X = model_for(sm, 1)
    F, _ = m.forces(X)
    h = 2.0
    n = np.random.default_rng(2).standard_normal(X.shape)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    mode = np.ones(len(X), dtype=np.int8)
    tangent = np.zeros_like(X)
    x, it, rel = solve(m, h * F, h, m.diagonal(h), mode, n, tangent, 1e-10, 2000)

    def filt(v):
        return v - n * np.einsum("ij,ij->i", n, v)[:, None]

    ref = modified_pcg(lambda v, out: m.apply(v, h, out), h * F, filt, m.diagonal(h), 1e-10, 2000)
    assert ref.converged and rel <= 1e-10
    assert np.abs(x - ref.x).max() <= 1e-7 * np.abs(ref.x).max()
    assert np.abs(np.einsum("ij,ij->i", x, n)).max() < 1e-12        # no normal motion
    for _ in range(5):                                              # v^T A v > 0
        v = filt(np.random.default_rng(_).standard_normal(X.shape))
        out = np.empty_like(v)
        m.apply(v, h, out)
        assert np.sum(v * out) > 0


def _distance_to_surface(points, S):
    """Brute-force distance of points to the subdivided surface's triangles."""
    from stitchmesh.numerics.surface_walk import closest_on_triangle

    out = np.empty(len(points))
    cent = S.vertices[S.triangles].mean(axis=1)
    for i, p in enumerate(points):
        near = np.argsort(np.linalg.norm(cent - p, axis=1))[:40]
        out[i] = min(np.sqrt(closest_on_triangle(p, S.vertices, S.triangles, t)[0]) for t in near)
    return out


def test_tube_vertices_stay_on_the_surface_and_borders_on_its_border():
    sm, im = TUBE
    res = relax(sm, im, params(max_steps=40))
    S = subdivide(im.vertices, im.face_offsets, im.face_vertices, 3)
    rc = res.rest[0]
    d = _distance_to_surface(res.positions, S)
    assert d.max() < 1e-6 * rc
    border_v = np.unique(sm.edges[sm.edge_faces[:, 1] < 0])
    be = border_edges(S.triangles)
    a, b = S.vertices[be[:, 0]], S.vertices[be[:, 1]]
    for p in res.positions[border_v]:
        t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
        assert np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1).min() < 1e-6 * rc
    assert np.isfinite(res.positions).all() and res.history["step"][-1] <= 40


def test_uneven_tessellation_evens_out():
    # one column of input faces gets three times the stitches of its neighbours
    sm, im = stitch_mesh("sheet", (0.1, 0.1), width=1.2, height=0.8, columns=3, rows=2)
    lm = im
    course = np.flatnonzero(lm.edge_label == 2)
    mid = lm.vertices[lm.edges[course]].mean(axis=1)
    narrow = course[(mid[:, 0] > 0.4) & (mid[:, 0] < 0.8)]
    sm, im = stitch_mesh("sheet", (0.1, 0.1), overrides=[{"edge": int(e), "n": 12} for e in narrow],
                         width=1.2, height=0.8, columns=3, rows=2)
    start = relax(sm, im, params(max_steps=1, step=1e-9))
    end = relax(sm, im, params(max_steps=300))
    before = np.std(start.face_metrics["stretch_course"])
    after = np.std(end.face_metrics["stretch_course"])
    assert after < 0.5 * before, (before, after)


def test_energy_does_not_increase_at_small_steps():
    sm, im = stitch_mesh("hat", (0.1, 0.1), seeds=[{"lowest": "y", "extent": "loop"}],
                         radius=0.8, segments=12, rings=5)
    res = relax(sm, im, params(step=0.05, max_steps=40, tolerance=1e-9))
    e = res.history["energy"]
    assert (np.diff(e) <= 1e-9 * abs(e[0])).all(), np.diff(e).max()
    assert e[-1] < e[0]


def _course_line_waviness(sm, X, wale_height):
    """Largest spread of vertex heights along the course lines between interior rows."""
    top_side = {}
    for f in range(sm.n_faces):
        c = sm.face_vertices[sm.face_offsets[f]:sm.face_offsets[f + 1]]
        b = sm.face_bottom_count[f]
        top_side.setdefault(int(sm.face_row[f]), set()).update(c[b + 1:].tolist())
    rows = sorted(top_side)[2:-3]
    return max(np.ptp(X[list(top_side[r]), 1]) for r in rows) / wale_height


def test_flame_ribbing_relaxes_into_an_uneven_layout():
    cat = load_catalog()
    lib = PatternLibrary(cat)
    sm, im = stitch_mesh("sheet", (0.005, 0.004), width=0.12, height=0.104, columns=4, rows=4)
    out = {}
    for name in ("flame-ribbing", "stockinette"):
        p = run_edits(sm, im, [{"op": "pattern", "pattern": name, "rows": [1, 25]}], cat, lib)
        res = relax(p.mesh, p.input_mesh, params())
        assert res.converged
        out[name] = _course_line_waviness(p.mesh, res.positions, res.rest[1])
    # the course lines bend around the flames (Fig. 14c); plain knitting stays nearly straight
    assert out["flame-ribbing"] > 0.2 and out["flame-ribbing"] > 5 * out["stockinette"], out


# case: (parameters, how it ends: "converged" or words the not-converged reason must hold)
EXTREME = {
    "stiff stretch": (dict(kappa_stretch=2.0e4), "converged"),
    "tiny step": (dict(step=1e-3 * stage_defaults("mesh-relax")["step"]), "converged"),
    "huge step": (dict(step=1e3 * stage_defaults("mesh-relax")["step"]), "converged"),
    "small rest": (dict(rest_lengths="0.1"), "converged"),
    "large rest": (dict(rest_lengths="10"), "times what the surface area gives"),
    "soft springs": (dict(kappa_stretch=1e-8, kappa_shear=1e-8, kappa_wale=1e-8),
                     "step x stiffness = 1e-07"),
    "near-degenerate faces": ({}, "converged"),
}


@pytest.mark.parametrize("case", sorted(EXTREME))
def test_stiff_and_extreme_cases_stay_finite_and_say_how_they_ended(case):
    sm, im = TUBE
    kw, ending = EXTREME[case]
    if "rest_lengths" in kw:
        base = relax(sm, im, params(max_steps=1, step=1e-9)).rest
        kw = dict(rest_lengths=[float(kw["rest_lengths"]) * r for r in base])
    if case == "near-degenerate faces":
        v, o, c = generators.sheet(1.0, 0.5, 3, 2)
        v = v.copy()
        v[np.isclose(v[:, 0], 1 / 3), 0] = 2 / 3 - 1e-3      # a column of sliver faces
        lm = label_mesh(v, o, c, label_params()).mesh
        # tessellate now refuses these slivers (min_face_area); a stitch mesh from another
        # tool may still bring them, so mesh-relax must stay finite on them
        r = tessellate(lm, (0.05, 0.05), dict(stage_defaults("tessellate"), min_face_area=0.0))
        sm, im = r.mesh, r.input_mesh
    res = relax(sm, im, params(max_steps=60, **kw))
    assert np.isfinite(res.positions).all()
    for key in ("residual", "energy", "max_motion"):
        assert np.isfinite(res.history[key]).all()
    for v in res.face_metrics.values():
        assert np.isfinite(v).all()
    if ending == "converged":
        assert res.converged, res.stop_reason
        assert len(res.inverted) == 0
    else:
        # a hopeless case ends at the step cap or stalls before it, as the last bits of its
        # sums fall (rest lengths 10 times too long: one run stalled at step 42, residual
        # 4.29e+13); either way the diagnosis names the ending, the step and the cause, and the
        # history holds every step made
        assert not res.converged
        made = _steps_made(res.stop_reason, 60)
        assert list(res.history["step"]) == list(range(1, made + 1)), res.stop_reason
        assert ending in res.stop_reason, res.stop_reason


def _steps_made(reason: str, cap: int) -> int:
    """The steps a run that did not converge says it made: the cap, or one less than the step
    it stalled at; an ending it does not name fails the test."""
    import re

    m = re.match(rf"not converged: (?:stopped at the step cap max_steps = {cap} |stalled at "
                 r"step (\d+): no fraction of the step)", reason)
    assert m, f"the diagnosis names no ending: {reason}"
    return cap if m.group(1) is None else int(m.group(1)) - 1


def test_a_stalled_run_is_told_why_as_a_capped_one(monkeypatch):
    """Rest lengths 10 times too long, every step refused from step 31 on: the run stalls there,
    and the diagnosis says so, with the cause a run that reaches the step cap is given."""
    sm, im = TUBE
    base = relax(sm, im, params(max_steps=1, step=1e-9)).rest
    steps = []
    start, energy = ForceModel.start_step, ForceModel.energy
    monkeypatch.setattr(ForceModel, "start_step",
                        lambda self, *a: (steps.append(1), start(self, *a))[1])
    monkeypatch.setattr(ForceModel, "energy",
                        lambda self, X: np.inf if len(steps) > 30 else energy(self, X))
    res = relax(sm, im, params(max_steps=60, rest_lengths=[10.0 * r for r in base]))
    assert res.stop_reason.startswith("not converged: stalled at step 31: "), res.stop_reason
    assert list(res.history["step"]) == list(range(1, 31))
    assert "times what the surface area gives, so the stitches cannot fit it" in res.stop_reason


def test_a_diverging_run_says_so_and_names_the_stiffness():
    from stitchmesh.errors import RelaxError

    sm, im = TUBE
    with pytest.raises(RelaxError, match="diverged") as info:
        relax(sm, im, params(kappa_wale=1e8, max_steps=60))
    assert "kappa_wale = 1e+08 is 5e+07 times kappa_stretch" in str(info.value)


@pytest.mark.parametrize("segments", [24, 16])
def test_a_crown_closed_by_a_fan_of_triangles_relaxes_without_folding(segments):
    sm, im = stitch_mesh("hat", (0.005, 0.004), seeds=[{"lowest": "y", "extent": "loop"}],
                         radius=0.09, segments=segments, rings=8)
    res = relax(sm, im, params())
    crown = sm.face_row >= sm.n_rows() - 3
    assert res.converged, res.stop_reason
    assert len(res.inverted) == 0 and len(res.degenerate) == 0
    assert (res.history["inverted_faces"] == 0).all()
    # the barrier is what holds the crown: without it the crown folds
    free = relax(sm, im, params(kappa_area=0.0))
    assert len(free.inverted) > 0 and crown[free.inverted].all()


def test_unconstrained_swatch_takes_its_natural_shape():
    sm, im = stitch_mesh("sheet", (0.1, 0.1), width=1.0, height=0.6, columns=2, rows=2)
    res = relax(sm, im, params(constrained=False, aspect=1.0, max_steps=300))
    assert res.converged
    ratio = res.face_metrics["stretch_course"]
    interior = (sm.face_row > 0) & (sm.face_row < sm.n_rows() - 1)
    assert abs(np.median(ratio[interior]) - 1.0) < 0.1       # stitches take their rest size
    assert np.isfinite(res.positions).all()
