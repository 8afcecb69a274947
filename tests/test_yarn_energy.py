"""The yarn model's energies (numerics.yarn_energy): gradients and exact Hessians match
finite differences; the solver's Hessians are positive semi-definite (contact:
test_yarn_contact.py)."""

from __future__ import annotations

import numpy as np
import pytest

from stitchmesh.numerics import yarn_energy as ye


def helix_pair(seed: int = 0):
    """Two interleaved helices (radii units) with points jittered off their rest shape."""
    t = np.linspace(0, 4 * np.pi, 24)
    a = np.stack([np.cos(t) * 2.2, np.sin(t) * 2.2, 0.45 * t], axis=1)
    b = a + [0.4, -0.3, 0.9]
    rest = np.vstack([a, b])
    rng = np.random.default_rng(seed)
    X = rest + 0.15 * rng.normal(size=rest.shape)
    topo = ye.topology(np.array([0, 24, 48]), np.array([False, True]), rest, 0.9)
    return X, topo


def fd_gradient(fun, X, h=1e-6):
    g = np.zeros_like(X)
    for p in range(X.shape[0]):
        for c in range(3):
            Xp, Xm = X.copy(), X.copy()
            Xp[p, c] += h
            Xm[p, c] -= h
            g[p, c] = (fun(Xp) - fun(Xm)) / (2 * h)
    return g


TERMS = {
    "stretch": lambda X, topo, pairs, psd: ye.stretch(X, topo, 30.0, psd),
    "bend": lambda X, topo, pairs, psd: ye.bend(X, topo, 2.0, psd),
}


@pytest.mark.parametrize("name", sorted(TERMS))
def test_gradient_and_hessian_match_finite_differences(name):
    X, topo = helix_pair()
    pairs = None
    term = TERMS[name]
    energy, grad, hess = term(X, topo, pairs, False)
    assert energy > 0
    fd = fd_gradient(lambda Y: term(Y, topo, pairs, False)[0], X)
    assert np.allclose(grad, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())
    H = hess.toarray()
    assert np.allclose(H, H.T, atol=1e-9 * np.abs(H).max())
    cols = np.random.default_rng(1).choice(3 * len(X), 30, replace=False)
    h = 1e-6
    for col in cols:
        Xp, Xm = X.copy(), X.copy()
        Xp.flat[col] += h
        Xm.flat[col] -= h
        column = (term(Xp, topo, pairs, False)[1] - term(Xm, topo, pairs, False)[1]).ravel() / (2 * h)
        assert np.allclose(H[:, col], column, rtol=1e-4, atol=1e-5 * np.abs(H).max())


@pytest.mark.parametrize("name", sorted(TERMS))
def test_solver_hessians_are_positive_semidefinite(name):
    X, topo = helix_pair(3)
    X *= 0.8                                  # compressed springs, deep contacts
    pairs = None
    H = TERMS[name](X, topo, pairs, True)[2].toarray()
    assert np.linalg.eigvalsh(0.5 * (H + H.T)).min() > -1e-9 * max(1.0, np.abs(H).max())


def test_patch_forces_match_finite_differences_on_both_sides_of_the_threshold():
    """Eq. 6 and 7: gradient and the Hessian J^T D J (applied, not assembled) against finite
    differences, with patches moved less and more than the biphasic threshold."""
    import scipy.sparse as sp

    from stitchmesh.numerics import yarn_patches as yp

    rng = np.random.default_rng(4)
    P, F = 40, 6
    point_loop = np.repeat(np.arange(8), 5)
    point_face = np.repeat(np.arange(8) % F, 5)
    loop_face = np.arange(8) % F
    edges = [(k, k + 1) for k in range(F - 1)]
    a, b = np.array(edges).T
    adjacency = sp.csr_matrix((np.ones(2 * len(a)), (np.r_[a, b], np.r_[b, a])), shape=(F, F))
    normal = rng.normal(size=(F, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    patches = yp.build_patches(point_loop, point_face, loop_face, adjacency, normal, ring=1)
    X0 = rng.normal(size=(P, 3))
    for size in (0.01, 3.0):                 # inside and beyond the threshold
        X = X0 + size * rng.normal(size=(P, 3))
        args = (X0, patches, 1.5, 20.0, 0.4, 0.3)
        e, g, D = yp.patch_energy(X, *args)
        fd = fd_gradient(lambda Y: yp.patch_energy(Y, *args)[0], X)
        assert np.allclose(g, fd, rtol=1e-5, atol=1e-7 * max(1.0, np.abs(fd).max()))
        V = rng.normal(size=(P, 3))
        h = 1e-6
        directional = (yp.patch_energy(X + h * V, *args)[1] - yp.patch_energy(X - h * V, *args)[1]) / (2 * h)
        assert np.allclose(yp.apply_hessian(patches, D, V), directional, rtol=1e-4, atol=1e-6)
        # the diagonal the preconditioner uses is the operator's own
        diag = yp.hessian_diagonal(patches, D)
        for col in rng.choice(3 * P, 6, replace=False):
            unit = np.zeros(3 * P)
            unit[col] = 1.0
            assert yp.apply_hessian(patches, D, unit.reshape(P, 3)).ravel()[col] == pytest.approx(diag[col])


def test_the_solvers_along_yarn_matrix_is_the_sum_of_its_terms():
    """AlongYarnHessian (fixed block pattern, assembled every step) equals the springs' PSD
    Hessian + the bending Hessian + the diagonal, on compressed and stretched springs."""
    X, topo = helix_pair(5)
    along = ye.AlongYarnHessian(topo, 2.0)
    for scale in (0.8, 1.2):
        d = np.random.default_rng(1).random(3 * len(X))
        got = along.matrix(X * scale, 30.0, d).toarray()
        want = (ye.stretch(X * scale, topo, 30.0)[2] + ye.bend(X * scale, topo, 2.0)[2]).toarray()
        assert np.allclose(got, want + np.diag(d), rtol=0, atol=1e-12 * np.abs(want).max())


def test_value_only_energies_match_the_full_terms():
    X, topo = helix_pair(2)
    assert ye.stretch_energy(X, topo, 30.0) == pytest.approx(ye.stretch(X, topo, 30.0)[0],
                                                             rel=1e-12)
    assert ye.bend_energy(X, topo, 2.0) == pytest.approx(ye.bend(X, topo, 2.0)[0], rel=1e-12)


def test_the_lower_band_is_exactly_the_matrix_band():
    """lower_band (assembled from X, no sparse matrix) holds the along-yarn matrix's diagonal
    and its entries (i, i - d) for d up to the half width, on compressed and stretched
    springs, and the band splits into one block per yarn."""
    X, topo = helix_pair(6)
    along = ye.AlongYarnHessian(topo, 2.0)
    d = np.random.default_rng(3).random(3 * len(X))
    for scale in (0.8, 1.2):
        dense = along.matrix(X * scale, 30.0, d).toarray()
        for width in (2, 8):
            band = along.lower_band(X * scale, 30.0, d, width)
            want = np.zeros_like(band)
            for k in range(width + 1):
                want[k:, k] = np.diagonal(dense, -k)
            assert np.allclose(band, want, rtol=0, atol=1e-12 * np.abs(dense).max())
    starts = along.dof_starts
    assert starts[0] == 0 and starts[-1] == 3 * len(X) and len(starts) == len(topo.closed) + 1
    for first, end in zip(starts[1:-1], starts[2:]):     # nothing couples two yarns
        assert not dense[first:end, :first].any()


def test_the_compiled_along_yarn_terms_equal_the_numpy_ones():
    """along_energy (one compiled pass) gives stretch's and bend's energies and the sum of
    their gradients, on compressed and stretched springs."""
    X, topo = helix_pair(7)
    for scale in (0.8, 1.25):
        e_s, e_b, g = ye.along_energy(X * scale, topo, 30.0, 2.0)
        s = ye.stretch(X * scale, topo, 30.0, hessian=False)
        b = ye.bend(X * scale, topo, 2.0, hessian=False)
        assert np.isclose(e_s, s[0], rtol=1e-12) and np.isclose(e_b, b[0], rtol=1e-12)
        assert np.allclose(g, s[1] + b[1], rtol=1e-10, atol=1e-12)
        assert ye.along_energy(X * scale, topo, 30.0, 2.0, gradient=False)[2] is None
