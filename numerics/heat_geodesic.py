"""Geodesic distance on a triangle mesh by the heat method (Crane, Weischedel and Wardetzky,
"Geodesics in Heat", ACM TOG 2013), with scipy's sparse LU: the cotangent Laplacian and
lumped mass matrix, one heat step from the sources, the normalised gradient field, and a
Poisson solve for the distance (zero on the sources). Lengths in the mesh's units.

Why this and not potpourri3d (a C++ build of the same method) or libigl: the whole method is
two sparse solves with scipy, which stitchmesh already depends on, and its parts (cotangent
Laplacian, per-face gradients) are tested here on their own; the accuracy is the method's
(about the mesh's edge length near the sources, less far from them).

Boundary: the heat step takes the average of its Neumann and Dirichlet solutions, as the paper
recommends for meshes with boundary (Neumann alone bends the distance's level sets towards
the border; Dirichlet alone pulls them away).

Sparse solves (:func:`sparse_solve`): SuperLU with its default COLAMD ordering (its minimum
degree ordering on A + A^T halves the time on some of these matrices but takes ten times as
long on others of the same fill: the Laplacian of a tube fixed at both ends). A large one
runs in a forked child process while this one answers SIGINT and SIGTERM
(stitchmesh.interrupt) every POLL seconds and kills the child at a signal, so a run on a
2-million-triangle mesh stops within a fraction of a second, not after the minutes one
factorisation takes (a thread would do, as SuperLU releases the GIL, but one left running in
it breaks the interpreter's exit: exit code 120).
"""

from __future__ import annotations

import multiprocessing
import os

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from stitchmesh import interrupt

POLL = 0.1              # seconds between signal checks while a child process solves
SEPARATE_FROM = 20_000  # unknowns: smaller systems are solved in this process


def sparse_solve(A: sp.spmatrix, b: np.ndarray) -> np.ndarray:
    """x with A x = b (A square and sparse, b (n,)), by SuperLU. From SEPARATE_FROM
    unknowns on, in a forked child process while this one checks for signals
    (interrupt.check) every POLL seconds: Interrupted kills the child. RuntimeError for a
    singular A (as from splu) or a child that ended without an answer (killed: memory)."""
    A = sp.csc_matrix(A)
    b = np.asarray(b, np.float64)
    interrupt.check()
    if A.shape[0] < SEPARATE_FROM or not hasattr(os, "fork"):
        return splu(A).solve(b)
    context = multiprocessing.get_context("fork")
    receive, send = context.Pipe(duplex=False)
    child = context.Process(target=_solve_in_child, args=(A, b, send, os.getpid()),
                            name="sparse-solve", daemon=True)
    child.start()
    send.close()
    try:
        while not receive.poll(POLL):
            interrupt.check()
        kind, value = receive.recv()
    except EOFError:
        child.join()
        raise RuntimeError(f"the solver process ended without an answer (exit code "
                           f"{child.exitcode}: out of memory?)") from None
    finally:
        if child.is_alive():                # (a signal: the answer is not wanted)
            child.kill()
        child.join()
        receive.close()
    if kind == "error":
        raise RuntimeError(value)
    return value


def _die_with(parent: int) -> None:
    """Have the kernel kill this process when its parent dies (Linux; elsewhere nothing)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, 9)      # PR_SET_PDEATHSIG, SIGKILL
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:                              # it died before the call
        os._exit(1)


def _solve_in_child(A: sp.csc_matrix, b: np.ndarray, send, parent: int) -> None:
    _die_with(parent)
    try:
        send.send(("x", splu(A).solve(b)))
    except RuntimeError as err:
        send.send(("error", str(err)))
    finally:
        send.close()


def _cotangents(V: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(m, 3) the cotangent of each triangle's angle at corner k (opposite edge k+1 -> k+2)."""
    cot = np.empty((len(T), 3))
    for k in range(3):
        a, b, c = T[:, k], T[:, (k + 1) % 3], T[:, (k + 2) % 3]
        u, v = V[b] - V[a], V[c] - V[a]
        cross = np.linalg.norm(np.cross(u, v), axis=1)
        cot[:, k] = np.einsum("ij,ij->i", u, v) / np.maximum(cross, 1e-300)
    return cot


def cotan_laplacian(V: np.ndarray, T: np.ndarray) -> sp.csr_matrix:
    """(n, n) the cotangent Laplacian L (negative semi-definite; (L f)_i = 1/2 sum over the
    edges ij of (cot a + cot b)(f_j - f_i)) of the triangles T (m, 3) over V (n, 3)."""
    n = len(V)
    cot = _cotangents(V, T)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j = T[:, (k + 1) % 3], T[:, (k + 2) % 3]          # the edge opposite corner k
        w = 0.5 * cot[:, k]
        rows += [i, j, i, j]
        cols += [j, i, i, j]
        vals += [w, w, -w, -w]
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(n, n))


def triangle_areas(V: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(m,) triangle areas."""
    return 0.5 * np.linalg.norm(np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]]),
                                axis=1)


def lumped_mass(V: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(n,) a third of the area of every triangle at each vertex."""
    return np.bincount(T.ravel(), weights=np.repeat(triangle_areas(V, T) / 3.0, 3),
                       minlength=len(V))


def face_gradients(V: np.ndarray, T: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(m, 3) the gradient of the piecewise linear f (n,) on each triangle."""
    p0, p1, p2 = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    normal = np.cross(p1 - p0, p2 - p0)
    area2 = np.maximum(np.linalg.norm(normal, axis=1), 1e-300)
    nhat = normal / area2[:, None]
    grad = np.zeros((len(T), 3))
    for k, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):   # edge opposite corner k
        e = V[T[:, b]] - V[T[:, a]]
        grad += f[T[:, k]][:, None] * np.cross(nhat, e)
    return grad / area2[:, None]


def _divergence(V: np.ndarray, T: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(n,) the integrated divergence of the per-face field X (m, 3) at each vertex."""
    cot = _cotangents(V, T)
    div = np.zeros(len(V))
    for k in range(3):
        i, j, l = T[:, k], T[:, (k + 1) % 3], T[:, (k + 2) % 3]
        e1, e2 = V[j] - V[i], V[l] - V[i]
        # cot of the angle opposite e1 (at l) and opposite e2 (at j)
        val = 0.5 * (cot[:, (k + 2) % 3] * np.einsum("ij,ij->i", e1, X)
                     + cot[:, (k + 1) % 3] * np.einsum("ij,ij->i", e2, X))
        div += np.bincount(i, weights=val, minlength=len(V))
    return div


def border_vertices(T: np.ndarray, n: int) -> np.ndarray:
    """(n,) bool: vertices on an edge that only one triangle uses."""
    e = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    key, count = np.unique(e[:, 0].astype(np.int64) * n + e[:, 1], return_counts=True)
    on = np.zeros(n, bool)
    single = key[count == 1]
    on[single // n] = True
    on[single % n] = True
    return on


REACH = 25.0        # the heat must reach the farthest vertex above rounding: e^-REACH >> 1e-16


def _heat_step(V: np.ndarray, T: np.ndarray, time_factor: float) -> float:
    """The heat step (length squared): time_factor x the larger of (mean edge length)^2 and
    (bounding box diagonal / REACH)^2."""
    edges = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    h = float(np.mean(np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1)))
    diagonal = float(np.linalg.norm(np.ptp(V, axis=0)))
    return time_factor * max(h * h, (diagonal / REACH) ** 2)


def _heat(V: np.ndarray, T: np.ndarray, sources: np.ndarray, L: sp.spmatrix,
          step: float) -> np.ndarray:
    """(n,) heat after one backward Euler step from unit heat on the sources (k,); on a mesh
    with a border the average of the Neumann and Dirichlet (u = 0 on the border) solutions."""
    n = len(V)
    M = sp.diags(lumped_mass(V, T))
    A = (M - step * L).tocsc()
    delta = np.zeros(n)
    delta[sources] = 1.0
    u = sparse_solve(A, delta)
    border = border_vertices(T, n)
    if border.any():                      # the average with the Dirichlet (u = 0) solution
        keep = np.flatnonzero(~border | np.isin(np.arange(n), sources))
        ud = np.zeros(n)
        ud[keep] = sparse_solve(A[keep][:, keep], delta[keep])
        u = 0.5 * (u + ud)
    return u


def _poisson_distance(V: np.ndarray, T: np.ndarray, sources: np.ndarray, L: sp.spmatrix,
                      u: np.ndarray) -> np.ndarray:
    """(n,) distance whose gradient is the heat's normalised negative gradient, zero on the
    sources (k,), inf on vertices no source reaches; mesh units."""
    n = len(V)
    g = face_gradients(V, T, u)
    X = -g / np.maximum(np.linalg.norm(g, axis=1), 1e-300)[:, None]
    div = _divergence(V, T, X)
    # L phi = div with phi = 0 on the sources: the unknowns are the other vertices
    free = np.ones(n, bool)
    free[sources] = False
    idx = np.flatnonzero(free)
    reached = _reached(T, n, sources)
    idx = idx[reached[idx]]
    phi = np.full(n, np.inf)
    phi[sources] = 0.0
    if len(idx):
        phi[idx] = sparse_solve(L[idx][:, idx], div[idx])
    if np.isfinite(phi).any() and np.nanmean(phi[np.isfinite(phi)]) < 0:
        phi = -phi
    return phi


def geodesic_distance(V: np.ndarray, T: np.ndarray, sources: np.ndarray,
                      time_factor: float = 1.0) -> np.ndarray:
    """(n,) the geodesic distance from the ``sources`` (k,) vertex ids over the triangles T
    (m, 3) of V (n, 3): the heat method with time step time_factor x the larger of (mean edge
    length)^2 (the paper's choice) and (diagonal / REACH)^2 (larger is smoother). The heat
    decays like exp(-distance / sqrt(time)), so on a mesh many edges across the paper's step
    leaves the far side below rounding error and its gradient directions noise; the second
    bound keeps them. Vertices of a piece without a source get inf."""
    V = np.asarray(V, np.float64)
    T = np.asarray(T, np.int64)
    n = len(V)
    sources = np.unique(np.asarray(sources, np.int64))
    used = np.unique(T)
    if len(used) < n:                    # vertices of no triangle: solve without them (inf)
        remap = np.full(n, -1, np.int64)
        remap[used] = np.arange(len(used))
        inner = remap[sources[np.isin(sources, used)]]
        out = np.full(n, np.inf)
        if len(inner):
            out[used] = geodesic_distance(V[used], remap[T], inner, time_factor)
        return out
    step = _heat_step(V, T, time_factor)
    L = cotan_laplacian(V, T)
    u = _heat(V, T, sources, L, step)
    interrupt.check()
    return _poisson_distance(V, T, sources, L, u)


def _reached(T: np.ndarray, n: int, sources: np.ndarray) -> np.ndarray:
    """(n,) bool: vertices connected to a source through the triangles."""
    from scipy.sparse.csgraph import connected_components

    e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]]])
    G = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, label = connected_components(G, directed=False)
    return np.isin(label, np.unique(label[sources]))
