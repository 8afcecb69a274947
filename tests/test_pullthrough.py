"""The pull-through detector of section 6.3 (numerics.pullthrough, the yarn-relax guard):
centre lines that meet within a step are always caught, a reported hit is never farther off
than the resolution allows, safe bounds keep segments apart, and a yarn driven through another
is stopped (and goes through with the detector off). The independent sign check of
pullthrough_checks confirms both outcomes."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from stitchmesh.checks.crossings import chords, polylines, sign_flips
from stitchmesh.numerics import pullthrough as pt
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.yarn_relax.kernel import Constraint, relax
from stitchmesh.numerics import yarn_energy as ye

RES = 0.02
CONTROLS = np.array([[0, 1, 2, 3], [4, 5, 6, 7]])


def curve(P: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(n, 3) points of the Catmull-Rom segment of P (4, 3) at s (n,) (the formula of
    numerics.splines' docstring, written out here)."""
    t = np.asarray(s)[:, None]
    p0, p1, p2, p3 = P
    return 0.5 * (2 * p1 + (p2 - p0) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t ** 2
                  + (3 * p1 - p0 - 3 * p2 + p3) * t ** 3)


def min_distance(X, dX, times=97, params=129) -> tuple[float, float]:
    """(smallest distance of the two segments' curves over the step, densely sampled; how far
    above the true smallest distance that sampling can be)."""
    s = np.linspace(0, 1, params)
    best, slack = np.inf, 0.0
    for t in np.linspace(0, 1, times):
        Y = X + t * dX
        a, b = curve(Y[:4], s), curve(Y[4:], s)
        best = min(best, float(np.linalg.norm(a[:, None] - b[None], axis=2).min()))
        for c in (a, b):
            slack = max(slack, float(np.linalg.norm(np.diff(c, axis=0), axis=1).max()))
    motion = np.abs(curve(dX[:4], s)).max() + np.abs(curve(dX[4:], s)).max()
    return best, slack + 2 * float(motion) * np.sqrt(3) / (times - 1)


coords = st.floats(-3.0, 3.0, allow_nan=False)
points = st.lists(st.tuples(coords, coords, coords), min_size=8, max_size=8)


@settings(max_examples=60, deadline=None)
@given(points, points, st.floats(0.05, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_centre_lines_that_meet_in_the_step_are_caught(X, dX, t_meet, sa, sb):
    """Move B by a translation that brings its point at sb onto A's point at sa at t_meet:
    the detector must report a hit no later than t_meet."""
    X = np.array(X) * [3.0, 1.0, 1.0]
    dX = 0.3 * np.array(dX)
    A = curve(X[:4] + t_meet * dX[:4], np.array([sa]))[0]
    B = curve(X[4:] + t_meet * dX[4:], np.array([sb]))[0]
    dX[4:] += (A - B) / t_meet
    hit, t_hit, *_ = pt.test_pairs(X, dX, CONTROLS, np.array([[0, 1]]), RES)
    assert hit[0]
    assert t_hit[0] <= t_meet + 1e-9


@settings(max_examples=60, deadline=None)
@given(points, points)
def test_a_hit_is_never_farther_than_the_resolution_and_a_miss_keeps_them_apart(X, dX):
    X = np.array(X) * [3.0, 1.0, 1.0]
    dX = 0.5 * np.array(dX)
    hit, _, ba, bb, _ = pt.test_pairs(X, dX, CONTROLS, np.array([[0, 1]]), RES)
    d, slack = min_distance(X, dX)
    if hit[0]:
        assert d <= 2 * RES + slack
    else:
        assert d > 0.0
        assert ba[0] > 0 and bb[0] > 0


@settings(max_examples=40, deadline=None)
@given(points, points, st.floats(0.0, 1.0), st.integers(0, 2 ** 31))
def test_motions_within_the_safe_bounds_keep_the_segments_apart(X, dX, fraction, seed):
    """Eq. 8 to 10: after a step without a hit, from any fraction of it, control points that
    move by less than their bounds cannot bring the curves together."""
    X = np.array(X) * [3.0, 1.0, 1.0]
    dX = 0.5 * np.array(dX)
    hit, _, ba, bb, _ = pt.test_pairs(X, dX, CONTROLS, np.array([[0, 1]]), RES)
    assume(not hit[0])                          # nothing is promised after a hit
    rng = np.random.default_rng(seed)
    move = rng.normal(size=(8, 3))
    move /= np.linalg.norm(move, axis=1, keepdims=True)
    move *= np.r_[np.full(4, ba[0]), np.full(4, bb[0])][:, None] * rng.uniform(0, 1, (8, 1))
    assert min_distance(X + fraction * dX, move)[0] > 0.0


def _through(pullthrough: bool, steps: int = 150):
    """A V-shaped yarn A (ends held) over a straight yarn B (ends held) with rest lengths so
    short that A's tension pulls it straight, down through B. No contact forces: only the
    detector stands in the way. Returns (result, states)."""
    n = 21
    x = np.linspace(-12, 12, n)
    A = np.stack([x, np.zeros(n), 2.0 - 0.6 * np.abs(x)], axis=1)   # apex above B at z = 2
    B = np.stack([np.full(n, 0.37), x + 0.37, np.full(n, -1.0)], axis=1)   # off the samples
    X = np.vstack([A, B])
    topo = ye.topology(np.array([0, n, 2 * n]), np.array([False, False]), X,
                       np.r_[np.full(n - 1, 0.7), np.ones(n - 1)])
    ends = Constraint([np.array([i]) for i in (0, 1, n - 2, n - 1, n, n + 1, 2 * n - 2,
                                               2 * n - 1)])
    params = dict(stage_defaults("yarn-relax"), k_contact=0.0, k_bend=0.1, tau=0.25,
                  max_steps=steps, tolerance=1e-9, pullthrough=pullthrough)
    states = [X.copy()]
    res = relax(X, topo, params, ends, on_step=lambda s, r, Y: states.append(Y.copy()))
    return res, states, topo


def test_a_yarn_driven_through_another_is_stopped_by_the_detector():
    for pullthrough in (True, False):
        res, states, topo = _through(pullthrough)
        offsets, closed = np.array([0, 21, 42]), np.array([False, False])
        lines = [polylines(Y, offsets, closed)[0] for Y in states]
        segs = chords(polylines(states[0], offsets, closed)[1], closed)
        flips = sum(sign_flips(a, b, segs, ye.DIAMETER)[1] for a, b in zip(lines, lines[1:]))
        apex = res.X[10, 2]
        if pullthrough:
            assert res.history["pullthrough_hits"].sum() > 0
            assert res.history["pullthrough_fraction"].min() < 1.0
            assert flips == 0
            assert apex > -1.0                  # A's apex still above B
        else:
            assert flips > 0                    # the same case without the detector goes through
            assert apex < -1.0


def test_safe_bounds_skip_tests_without_changing_the_result():
    """Thirty steps of a stockinette swatch, the detector testing every pair in contact (the
    paper's broad phase), with and without safe bounds: the same states (no pair the bounds
    let through would have been cut), and far fewer pairs tested."""
    import swatch_builder

    y, mesh = swatch_builder.swatch(None, "sheet", width=0.03, height=0.024, columns=2, rows=2)
    runs = {bounds: swatch_builder.relax_swatch(y, mesh, safe_bounds=bounds, max_steps=30,
                                                tolerance=1e-9, pullthrough_pairs="contact")[0]
            for bounds in (True, False)}
    with_bounds, without = runs[True].history, runs[False].history
    assert without["pullthrough_skipped"].sum() == 0
    assert with_bounds["pullthrough_skipped"].sum() > 0.5 * with_bounds["pullthrough_candidates"].sum()
    assert with_bounds["pullthrough_tested"].sum() < 0.5 * without["pullthrough_tested"].sum()
    assert np.array_equal(runs[True].X, runs[False].X)


def test_the_broad_phase_spheres_hold_their_segments():
    """Every point of a densely sampled curve lies in one of its segment's small spheres (the
    broad phase's cover), on a random 400-point yarn."""
    X = np.cumsum(np.random.default_rng(0).normal(size=(400, 3)) * 2, axis=0)
    controls = np.stack([np.arange(396) + k for k in range(4)], axis=1)
    seg, centre, radius = pt.sub_spheres(X, controls)
    s = np.linspace(0, 1, 201)
    for c in range(len(controls)):
        pts = curve(X[controls[c]], s)
        mine = seg == c
        excess = np.linalg.norm(pts[:, None] - centre[mine][None], axis=2) - radius[mine][None]
        assert excess.min(axis=1).max() < 1e-9


def _tangle(seed: int, yarns: int = 4, n: int = 40):
    """Random-walk yarns crowded into a small box (many near pairs, some crossings)."""
    rng = np.random.default_rng(seed)
    X = np.concatenate([np.cumsum(rng.normal(size=(n, 3)), axis=0) * 0.8 for _ in range(yarns)])
    off = np.arange(yarns + 1) * n
    topo = ye.topology(off, np.zeros(yarns, bool), X)
    from stitchmesh.numerics.yarn_contact import curve_samples

    controls = curve_samples(topo, 0.75).segment_controls
    start = controls[:, 1]
    return X, topo, controls, topo.yarn[start], topo.arc[start]


def _brute_candidates(cl: pt.CandidateList, X, dX):
    """The list's criterion over every sphere pair of its current partition (no search)."""
    from stitchmesh.numerics.splines import BASIS_ABS_SUM

    count, first, seg, _, _ = cl._built
    centre, radius = cl._spheres(X, count, first, seg)
    motion = np.linalg.norm(dX, axis=1)[cl.controls].max(axis=1)
    reach = radius + BASIS_ABS_SUM * motion[seg] + 0.5 * cl.margin + cl.resolution
    i, j = np.triu_indices(len(seg), 1)
    near = np.linalg.norm(centre[i] - centre[j], axis=1) <= reach[i] + reach[j]
    a, b = np.minimum(seg[i[near]], seg[j[near]]), np.maximum(seg[i[near]], seg[j[near]])
    c = cl.controls
    gap = np.abs(cl.arc[a] - cl.arc[b])
    joined = (a == b) | (c[a, 2] == c[b, 1]) | (c[b, 2] == c[a, 1])
    keep = ~joined & ((cl.yarn[a] != cl.yarn[b]) | (gap >= cl.exclusion))
    return {(int(p), int(q)) for p, q in zip(a[keep], b[keep])}


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2 ** 31), st.floats(0.05, 1.5), st.sampled_from([0.0, ye.DIAMETER]))
def test_the_verlet_candidate_list_equals_its_criterion_and_holds_every_hit(seed, step, margin):
    """Over 12 steps of random motions (the list rebuilt only when it must be), the listed
    candidates equal a brute-force evaluation of the same criterion, and every segment pair
    the narrow phase finds meeting (tested over all pairs) is among them."""
    X, topo, controls, yarn, arc = _tangle(seed)
    cl = pt.CandidateList(controls, yarn, arc, topo.yarn_length, topo.closed, 6.0, margin, 0.02)
    rng = np.random.default_rng(seed + 1)
    C = len(controls)
    every = np.array([(a, b) for a in range(C) for b in range(a + 2, C)], np.int64)
    for _ in range(12):
        dX = rng.normal(size=X.shape) * step * rng.random()
        got = {tuple(p) for p in cl.pairs(X, dX).tolist()}
        assert got == _brute_candidates(cl, X, dX)
        hit = pt.test_pairs(X, dX, controls, every, 0.02)[0]
        gap = np.abs(arc[every[:, 0]] - arc[every[:, 1]])
        far = (yarn[every[:, 0]] != yarn[every[:, 1]]) | (gap >= 6.0)
        joined = controls[every[:, 1], 1] == controls[every[:, 0], 2]
        assert {tuple(p) for p in every[hit & far & ~joined].tolist()} <= got
        X = X + 0.5 * dX


def test_the_candidate_list_is_reused_while_it_holds_and_rebuilt_when_it_may_not():
    X, topo, controls, yarn, arc = _tangle(7)
    cl = pt.CandidateList(controls, yarn, arc, topo.yarn_length, topo.closed, 6.0, 0.0, 0.02)
    rng = np.random.default_rng(3)
    for _ in range(10):
        dX = rng.normal(size=X.shape) * 0.01
        cl.pairs(X, dX)
        X = X + dX
    assert cl.builds == 1
    big = rng.normal(size=X.shape) * 2.0
    C = len(controls)
    every = np.array([(a, b) for a in range(C) for b in range(a + 2, C)], np.int64)
    hit = pt.test_pairs(X, big, controls, every, 0.02)[0]
    got = {tuple(p) for p in cl.pairs(X, big).tolist()}
    assert cl.builds == 2
    gap = np.abs(arc[every[:, 0]] - arc[every[:, 1]])
    far = (yarn[every[:, 0]] != yarn[every[:, 1]]) | (gap >= 6.0)
    meeting = {tuple(p) for p in every[hit & far].tolist()}
    assert len(meeting) > 3 and meeting <= got
