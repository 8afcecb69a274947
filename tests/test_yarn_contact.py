"""Contact along the yarn curves (numerics.yarn_contact): samples lie on the Catmull-Rom curves
of numerics.splines; gradient and Hessian match finite differences; the solver's Hessian is
PSD and its matrix-free product and diagonal match the assembled matrix; pairs match brute
force; a lone pair has the Kaldor profile; the quadrature converges; a crossing between
control points is seen."""

from __future__ import annotations

import numpy as np
import pytest

from stitchmesh.numerics import splines
from stitchmesh.numerics import yarn_contact as yc
from stitchmesh.numerics import yarn_energy as ye


def helix_pair(seed: int = 0):
    """Two interleaved helices (radii) with points jittered off their rest shape; the first
    open, the second closed."""
    t = np.linspace(0, 4 * np.pi, 24)
    a = np.stack([np.cos(t) * 2.2, np.sin(t) * 2.2, 0.45 * t], axis=1)
    b = a + [0.4, -0.3, 0.9]
    rest = np.vstack([a, b])
    X = rest + 0.15 * np.random.default_rng(seed).normal(size=rest.shape)
    topo = ye.topology(np.array([0, 24, 48]), np.array([False, True]), rest, 0.9)
    return X, topo


def test_samples_lie_on_the_catmull_rom_curves():
    X, topo = helix_pair()
    rest = topo.rest[0]                         # the helices' chords are all alike ...
    s = yc.curve_samples(topo, rest / 2.5)      # ... so 3 samples per segment, ...
    S = yc.sample_positions(X, s)
    counts = np.bincount(s.segment)
    assert (counts[:21] == 3).all()             # ... open: n - 3 segments; closed: n
    assert len(counts) == 21 + 24 and counts[-1] > 3   # its closing chord is long: more
    dense, _ = splines.sample(X[:24], False, 6)    # t = k / 6: every other is (j + 1/2) / 3
    assert np.allclose(S[:63], dense[1:126:2], atol=1e-12)
    # no gap wider than the spacing, and each segment's samples carry its rest length
    assert (s.segment_rest / counts <= rest / 2.5 + 1e-12).all()
    assert np.isclose(s.weight.sum(), s.segment_rest.sum())


def _term(topo, samples, pairs, psd):
    return lambda Y: yc.contact(Y, samples, 5.0, pairs, psd)


def test_gradient_and_hessian_match_finite_differences():
    X, topo = helix_pair()
    samples = yc.curve_samples(topo, 0.4)
    pairs = yc.contact_pairs(X, topo, samples, exclusion=6.0)
    assert len(pairs) > 20
    fun = _term(topo, samples, pairs, False)
    energy, grad, hess = fun(X)
    assert energy > 0
    h = 1e-6
    fd = np.zeros_like(X)
    for p in range(len(X)):
        for c in range(3):
            Xp, Xm = X.copy(), X.copy()
            Xp[p, c] += h
            Xm[p, c] -= h
            fd[p, c] = (fun(Xp)[0] - fun(Xm)[0]) / (2 * h)
    assert np.allclose(grad, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())
    H = hess.to_sparse().toarray()
    assert np.allclose(H, H.T, atol=1e-9 * np.abs(H).max())
    for col in np.random.default_rng(1).choice(3 * len(X), 30, replace=False):
        Xp, Xm = X.copy(), X.copy()
        Xp.flat[col] += h
        Xm.flat[col] -= h
        column = (fun(Xp)[1] - fun(Xm)[1]).ravel() / (2 * h)
        assert np.allclose(H[:, col], column, rtol=1e-4, atol=1e-5 * np.abs(H).max())


def test_solver_hessian_is_psd_and_its_product_and_diagonal_match_the_matrix():
    X, topo = helix_pair(3)
    X *= 0.8                                    # deep contacts
    samples = yc.curve_samples(topo, 0.3)
    pairs = yc.contact_pairs(X, topo, samples, exclusion=6.0)
    hess = yc.contact(X, samples, 5.0, pairs, psd=True)[2]
    H = hess.to_sparse().toarray()
    assert np.linalg.eigvalsh(0.5 * (H + H.T)).min() > -1e-9 * np.abs(H).max()
    V = np.random.default_rng(2).normal(size=X.shape)
    assert np.allclose(hess.matvec(V).ravel(), H @ V.ravel(), atol=1e-10 * np.abs(H).max())
    assert np.allclose(hess.diagonal(), np.diag(H), atol=1e-12 * np.abs(H).max())


def test_pairs_skip_neighbours_along_the_yarn_and_match_brute_force():
    X, topo = helix_pair()
    samples = yc.curve_samples(topo, 0.6)
    pairs = yc.contact_pairs(X, topo, samples, exclusion=6.0)
    S = yc.sample_positions(X, samples)
    assert (np.linalg.norm(S[pairs[:, 0]] - S[pairs[:, 1]], axis=1) < ye.DIAMETER).all()
    same = samples.yarn[pairs[:, 0]] == samples.yarn[pairs[:, 1]]
    assert (np.abs(samples.arc[pairs[same, 0]] - samples.arc[pairs[same, 1]]) > 6.0).all()
    i, j = np.triu_indices(len(S), 1)
    close = (np.linalg.norm(S[i] - S[j], axis=1) < ye.DIAMETER) & \
        (samples.yarn[i] != samples.yarn[j])
    assert {tuple(p) for p in pairs[~same].tolist()} == set(zip(i[close].tolist(),
                                                                 j[close].tolist()))


def crossing(gap: float, per_segment: int, spacing: float = 3.0):
    """Two straight open yarns crossing at right angles, ``gap`` radii apart at the crossing,
    their control points ``spacing`` radii apart with the crossing half-way between two."""
    s = spacing * (np.arange(8) - 3.5)
    a = np.stack([s, np.zeros(8), np.zeros(8)], axis=1)
    b = np.stack([np.zeros(8), s, np.full(8, gap)], axis=1)
    X = np.vstack([a, b])
    topo = ye.topology(np.array([0, 8, 16]), np.array([False, False]), X)
    return X, topo, yc.curve_samples(topo, spacing / per_segment * (1 + 1e-9))


def test_a_lone_pair_has_the_kaldor_profile():
    """With one sample per segment, the midpoints of the two middle segments are the only
    pair closer than a diameter: k w_a w_b (1/d^2 + d^2 - 2), zero from one diameter on."""
    for d in (0.3, 0.6, 0.99, 1.2):
        X, topo, s = crossing(d * ye.DIAMETER, 1)
        pairs = yc.contact_pairs(X, topo, s, exclusion=6.0)
        energy = yc.contact(X, s, 1.0, pairs)[0]
        assert len(pairs) == (1 if d < 1 else 0)
        want = 3.0 * 3.0 * (1 / d ** 2 + d ** 2 - 2) if d < 1 else 0.0
        assert energy == pytest.approx(want, rel=1e-12, abs=1e-15)


def test_the_quadrature_converges_along_the_curves():
    """The crossing's energy with 1, 2, 4, 8 samples per segment against 16: one sample (about
    a quadrature at the control points) is far off; 4 (the default spacing, 0.75 radii, on
    these 3-radii segments) is within 1 %."""
    def energy(q):
        X, topo, s = crossing(1.2, q)
        return yc.contact(X, s, 1.0, yc.contact_pairs(X, topo, s, 6.0))[0]

    fine = energy(16)
    error = {q: abs(energy(q) - fine) / fine for q in (1, 2, 4, 8)}
    assert error[1] > 1.0 and error[2] > 0.1
    assert error[4] < 1e-2 and error[8] < 1e-2


def test_a_crossing_between_control_points_is_seen():
    """Control points 3 radii apart, the crossing half-way: no two control points are within a
    diameter, but the curves are 0.8 radii apart and the sampled contact pushes them apart."""
    X, topo, s = crossing(0.8, 4)
    P = np.linalg.norm(X[:8, None] - X[None, 8:], axis=2)
    assert P.min() > ye.DIAMETER
    pairs = yc.contact_pairs(X, topo, s, exclusion=6.0)
    energy, grad, _ = yc.contact(X, s, 1.0, pairs)
    assert energy > 0
    assert grad[:8, 2].sum() > 0 and grad[8:, 2].sum() < 0   # -grad pushes b up, a down


def test_the_compiled_contact_terms_equal_the_pair_matrix_ones():
    """contact_gradient (compiled, no pair matrix; L-BFGS) gives contact's energy, gradient
    and PSD Hessian diagonal, where pairs share control points too (many, with exclusion 0);
    contact_energy and contact_line give the energy at X and along a step, where the line
    keeps only the pairs that can touch."""
    X, topo = helix_pair(4)
    samples = yc.curve_samples(topo, 0.4)
    for exclusion in (6.0, 0.0):
        pairs = yc.contact_pairs(X, topo, samples, exclusion, margin=2.0)
        shared = [len(set(samples.controls[a]) & set(samples.controls[b])) > 0
                  for a, b in pairs]
        assert len(pairs) > 20
        if exclusion == 0.0:
            assert sum(shared) > 100
        energy, grad, hess = yc.contact(X, samples, 5.0, pairs, psd=True)
        e2, g2, diag = yc.contact_gradient(X, samples, 5.0, pairs)
        assert e2 == pytest.approx(energy, rel=1e-12)
        assert np.allclose(g2, grad, rtol=0, atol=1e-12 * np.abs(grad).max())
        assert np.allclose(diag, hess.diagonal(), rtol=0, atol=1e-12 * np.abs(diag).max())
        assert yc.contact_energy(X, samples, 5.0, pairs) == pytest.approx(energy, rel=1e-12)
        dX = 0.3 * np.random.default_rng(5).normal(size=X.shape)
        line = yc.contact_line(X, dX, samples, 5.0, pairs)
        for f in (0.0, 0.4, 1.0):
            want = yc.contact(X + f * dX, samples, 5.0, pairs, hessian=False)[0]
            assert line(f) == pytest.approx(want, rel=1e-12, abs=1e-12)
