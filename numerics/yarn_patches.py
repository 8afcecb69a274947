"""Soft shape-preserving patch forces of the paper's Eq. 6 and 7 (section 6.3).

A patch P_k is centred at a yarn loop and holds the loops whose stitch faces lie within a
``ring`` of faces of the centre's face; each loop j carries the tent weight
w_j = 1 - dist_j / (ring + 1) of its face distance from the centre. With q the current and q0
the initial points (radii), v_k = sum_j w_j sum_{i in S_j} (q_i - q0_i) and n_k the surface
normal at the centre at the start:

    E_k = (kappa_N(s) s^2 + kappa_T |v_k - s n_k|^2) / W_k,   s = n_k . v_k,
    W_k = sum_j w_j |S_j|

with the linearly biphasic normal stiffness of the paper: kappa_N s^2 below |s| = threshold and
kappa_N s^2 + kappa_N_stiff (|s| - threshold)^2 beyond, so patches may move along the surface
but resist leaving it. v_k = J_k q - J_k q0 is linear in the points: J (K, P) sparse holds the
weights, and the Hessian J^T D J (D: a 3x3 block per patch) is applied without assembling it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True)
class Patches:
    """J: (K, P) CSR weights of each patch's points; W: (K,) normalisers; normal: (K, 3);
    JT and J2T: J^T and (J * J)^T as CSR, made once (a transpose every CG iteration costs
    more than the product)."""

    J: sp.csr_matrix
    W: np.ndarray
    normal: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "JT", self.J.T.tocsr())
        object.__setattr__(self, "J2T", self.J.multiply(self.J).T.tocsr())


def face_rings(face_adjacency: sp.csr_matrix, centres: np.ndarray, ring: int) -> list[dict]:
    """For each centre face, {face: distance} of the faces within ``ring`` steps."""
    out = []
    for c in centres:
        seen = {int(c): 0}
        frontier = [int(c)]
        for d in range(1, ring + 1):
            nxt = []
            for f in frontier:
                for g in face_adjacency.indices[face_adjacency.indptr[f]:face_adjacency.indptr[f + 1]]:
                    if int(g) not in seen:
                        seen[int(g)] = d
                        nxt.append(int(g))
            frontier = nxt
        out.append(seen)
    return out


def build_patches(point_loop: np.ndarray, point_face: np.ndarray, loop_face: np.ndarray,
                  face_adjacency: sp.csr_matrix, face_normal: np.ndarray, ring: int) -> Patches:
    """One patch per yarn loop that has a face (loop_face (L,) its home face, -1 none).

    point_loop, point_face: (P,) the yarn group's arrays; face_adjacency: (F, F) faces sharing
    an edge; face_normal: (F, 3) unit normals at the start."""
    P = len(point_loop)
    n_loops = len(loop_face)
    members = [[] for _ in range(n_loops)]
    for p, j in enumerate(point_loop):
        members[j].append(p)
    loops_of_face: dict[int, list[int]] = {}
    for j, f in enumerate(loop_face):
        if f >= 0:
            loops_of_face.setdefault(int(f), []).append(j)
    centres = np.flatnonzero(loop_face >= 0)
    rings = face_rings(face_adjacency, loop_face[centres], ring)
    rows, cols, vals, W = [], [], [], []
    for k, (c, dist) in enumerate(zip(centres, rings)):
        total = 0.0
        for f, d in dist.items():
            w = 1.0 - d / (ring + 1.0)
            for j in loops_of_face.get(f, []):
                pts = members[j]
                rows += [k] * len(pts)
                cols += pts
                vals += [w] * len(pts)
                total += w * len(pts)
        W.append(total)
    J = sp.csr_matrix((vals, (rows, cols)), shape=(len(centres), P))
    return Patches(J, np.maximum(np.array(W), 1e-12), face_normal[loop_face[centres]])


def patch_energy(X: np.ndarray, X0: np.ndarray, patches: Patches, k_normal: float,
                 k_normal_stiff: float, threshold: float, k_tangent: float):
    """(energy, gradient (P, 3), per-patch 3x3 Hessian blocks D (K, 3, 3)): the Hessian is
    J^T D J (apply_hessian)."""
    v = patches.J @ (X - X0)                                   # (K, 3)
    n = patches.normal
    s = np.einsum("ki,ki->k", v, n)
    t = v - s[:, None] * n
    over = np.maximum(np.abs(s) - threshold, 0.0)
    W = patches.W
    energy = float(np.sum((k_normal * s ** 2 + k_normal_stiff * over ** 2
                           + k_tangent * np.einsum("ki,ki->k", t, t)) / W))
    ds = (2 * k_normal * s + 2 * k_normal_stiff * over * np.sign(s)) / W   # dE/ds
    dv = ds[:, None] * n + (2 * k_tangent / W)[:, None] * t               # dE/dv
    grad = np.asarray(patches.JT @ dv)
    stiff = np.where(np.abs(s) > threshold, k_normal_stiff, 0.0)
    nn = n[:, :, None] * n[:, None, :]
    D = ((2 * (k_normal + stiff) / W)[:, None, None] * nn
         + (2 * k_tangent / W)[:, None, None] * (np.eye(3) - nn))
    return energy, grad, D


def apply_hessian(patches: Patches, D: np.ndarray, V: np.ndarray) -> np.ndarray:
    """(P, 3) J^T D J V for motions V (P, 3)."""
    jv = patches.J @ V
    return np.asarray(patches.JT @ np.einsum("kij,kj->ki", D, jv))


def hessian_diagonal(patches: Patches, D: np.ndarray) -> np.ndarray:
    """(3P,) the diagonal of J^T D J (for the Jacobi preconditioner)."""
    diag = patches.J2T @ np.einsum("kii->ki", D)                # w^2 per (patch, point)
    return np.asarray(diag).ravel()


def patch_energy_value(X: np.ndarray, X0: np.ndarray, patches: Patches, k_normal: float,
                       k_normal_stiff: float, threshold: float, k_tangent: float) -> float:
    """The patch energy alone (line search trials)."""
    v = patches.J @ (X - X0)
    s = np.einsum("ki,ki->k", v, patches.normal)
    t = v - s[:, None] * patches.normal
    over = np.maximum(np.abs(s) - threshold, 0.0)
    return float(np.sum((k_normal * s ** 2 + k_normal_stiff * over ** 2
                         + k_tangent * np.einsum("ki,ki->k", t, t)) / patches.W))


def patch_line(X: np.ndarray, X0: np.ndarray, dX: np.ndarray, patches: Patches,
               k_normal: float, k_normal_stiff: float, threshold: float, k_tangent: float):
    """f -> the patch energy at X + f dX (the patch products made once)."""
    v0, dv = patches.J @ (X - X0), patches.J @ dX
    n = patches.normal

    def at(f: float) -> float:
        v = v0 + f * dv
        s = np.einsum("ki,ki->k", v, n)
        t = v - s[:, None] * n
        over = np.maximum(np.abs(s) - threshold, 0.0)
        return float(np.sum((k_normal * s ** 2 + k_normal_stiff * over ** 2
                             + k_tangent * np.einsum("ki,ki->k", t, t)) / patches.W))

    return at
