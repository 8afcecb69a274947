"""Forces, energy and Jacobians of the mesh-based relaxation (paper 6.1, Eq. 2 to 4), compiled
with numba. Lengths are in units of the course rest length (so the parameters mean the same in
every scene's units); forces are then dimensionless as in Eq. 2.

- Stretch (Eq. 2) on every wale and course edge and sub-quad diagonal:
  f_i = k (l / d - 1) u, the force of the energy k (d - l - l ln(d / l)) (d = |x_i - x_j|,
  u = (x_i - x_j) / d); it grows without bound as d -> 0.
- Shear (Eq. 3) at corner j of a sub-quad with neighbours i, k: the energy (k / 4) (a . b)^2
  with a = x_i - x_j, b = x_k - x_j, whose force on j is exactly Eq. 3,
  -k (a . b) (x_j - (x_i + x_k) / 2). Its forces on i and k, -(k / 2) (a . b) b and
  -(k / 2) (a . b) a, sum to the opposite of that force like the paper's two halves, but they
  are the gradient of an energy, so the Jacobian is symmetric (conjugate gradients need it) and
  the energy can be monitored.
- Wale strut (Eq. 4) between i and k across the wale edges i-j and j-k:
  f_i = -k (|x_i - x_k| / r - 1) (x_i - x_k) / |x_i - x_k|, with
  r = max(r_wale, |x_i - x_j| + |x_k - x_j|) evaluated at the start of each step (a rest length,
  lagged by one step), i.e. the energy (k / 2 r) (|x_i - x_k| - r)^2.

The solver uses each element's Hessian with its indefinite part removed (the transverse term of
a compressed spring, the (a . b) second-derivative term of shear), so that I + h K is symmetric
positive definite; `jacobian_exact` gives the full derivative, which the tests compare with
finite differences.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _direction(X, i, j):
    """(d, ux, uy, uz): distance and unit vector from x_j to x_i (d at least 1e-12)."""
    dx = X[i, 0] - X[j, 0]
    dy = X[i, 1] - X[j, 1]
    dz = X[i, 2] - X[j, 2]
    d = max(np.sqrt(dx * dx + dy * dy + dz * dz), 1e-12)
    return d, dx / d, dy / d, dz / d


@njit(cache=True, inline="always")
def _scatter(i, j, s, ux, uy, uz, f, a_, b_, F, D, u, a_out, b_out):
    """A two-vertex element's force f along u onto i (and -f onto j), its Hessian
    a u u^T + b (I - u u^T) stored in row s and added to the diagonal D of both vertices."""
    u[s, 0], u[s, 1], u[s, 2] = ux, uy, uz
    a_out[s] = a_
    b_out[s] = b_
    for t, ut in ((0, ux), (1, uy), (2, uz)):
        F[i, t] += f * ut
        F[j, t] -= f * ut
        diag = b_ + (a_ - b_) * ut * ut
        D[i, t] += diag
        D[j, t] += diag


@njit(cache=True)
def evaluate(X, springs, rest, k_stretch, struts, strut_rest, k_wale, shear, k_shear,
             F, su, sa, sb, wu, wa, wb, g, D):
    """Fill F (V, 3) with forces and the Hessian data of every element; return the energy.

    su (S, 3), sa, sb (S,): spring direction and the along / transverse Hessian coefficients
    (transverse clamped at 0); wu, wa, wb: the same for struts; g (H, 9): shear gradients of
    a . b (for the Gauss-Newton Hessian (k_shear / 2) g g^T); D (V, 3): the diagonal of that
    Hessian (so the system's diagonal is 1 + h D)."""
    F[:] = 0.0
    D[:] = 0.0
    energy = 0.0
    for s in range(springs.shape[0]):            # Eq. 2: energy k (d - l - l ln(d / l))
        i, j = springs[s, 0], springs[s, 1]
        d, ux, uy, uz = _direction(X, i, j)
        l0 = rest[s]
        energy += k_stretch * (d - l0 - l0 * np.log(d / l0))
        _scatter(i, j, s, ux, uy, uz, k_stretch * (l0 / d - 1.0), k_stretch * l0 / (d * d),
                 k_stretch * max(0.0, 1.0 - l0 / d) / d, F, D, su, sa, sb)
    for w in range(struts.shape[0]):             # Eq. 4, r lagged: energy (k / 2 r) (d - r)^2
        i, k = struts[w, 0], struts[w, 2]
        d, ux, uy, uz = _direction(X, i, k)
        r = strut_rest[w]
        energy += 0.5 * k_wale / r * (d - r) * (d - r)
        _scatter(i, k, w, ux, uy, uz, -k_wale * (d / r - 1.0), k_wale / r,
                 k_wale / r * max(0.0, 1.0 - r / d), F, D, wu, wa, wb)
    for h in range(shear.shape[0]):
        i, j, k = shear[h, 0], shear[h, 1], shear[h, 2]
        c = 0.0
        for t in range(3):
            a_t = X[i, t] - X[j, t]
            b_t = X[k, t] - X[j, t]
            c += a_t * b_t
            g[h, t] = b_t                 # d(a.b)/dx_i
            g[h, 3 + t] = -(a_t + b_t)    # d(a.b)/dx_j
            g[h, 6 + t] = a_t             # d(a.b)/dx_k
        energy += 0.25 * k_shear * c * c
        coef = 0.5 * k_shear * c
        for t in range(3):
            F[i, t] -= coef * g[h, t]
            F[j, t] -= coef * g[h, 3 + t]
            F[k, t] -= coef * g[h, 6 + t]
            D[i, t] += 0.5 * k_shear * g[h, t] * g[h, t]
            D[j, t] += 0.5 * k_shear * g[h, 3 + t] * g[h, 3 + t]
            D[k, t] += 0.5 * k_shear * g[h, 6 + t] * g[h, 6 + t]
    return energy


@njit(cache=True)
def strut_rest_lengths(X, struts, r_wale):
    out = np.empty(struts.shape[0])
    for w in range(struts.shape[0]):
        i, j, k = struts[w, 0], struts[w, 1], struts[w, 2]
        a = 0.0
        b = 0.0
        for t in range(3):
            a += (X[i, t] - X[j, t]) ** 2
            b += (X[k, t] - X[j, t]) ** 2
        out[w] = max(r_wale, np.sqrt(a) + np.sqrt(b))
    return out


class ForceModel:
    """The elements and stiffnesses; ``forces(X)`` evaluates and keeps the Hessian data."""

    def __init__(self, n_vertices, springs, rest, k_stretch, struts, r_wale, k_wale, shear, k_shear):
        self.n = n_vertices
        self.springs, self.rest, self.k_stretch = springs, rest, float(k_stretch)
        self.struts, self.r_wale, self.k_wale = struts, float(r_wale), float(k_wale)
        self.shear, self.k_shear = shear, float(k_shear)
        self.F = np.zeros((n_vertices, 3))
        self.su = np.zeros((len(springs), 3))
        self.sa = np.zeros(len(springs))
        self.sb = np.zeros(len(springs))
        self.wu = np.zeros((len(struts), 3))
        self.wa = np.zeros(len(struts))
        self.wb = np.zeros(len(struts))
        self.g = np.zeros((len(shear), 9))
        self.strut_rest = np.ones(len(struts))
        self.D = np.zeros((n_vertices, 3))

    def start_step(self, X) -> None:
        self.strut_rest = strut_rest_lengths(X, self.struts, self.r_wale)

    def forces(self, X) -> tuple[np.ndarray, float]:
        e = evaluate(X, self.springs, self.rest, self.k_stretch, self.struts, self.strut_rest,
                     self.k_wale, self.shear, self.k_shear, self.F, self.su, self.sa, self.sb,
                     self.wu, self.wa, self.wb, self.g, self.D)
        return self.F, e

    def apply(self, v, h, out) -> None:
        """out = (I + h K) v with K the clamped Hessian (matrix-free, all cores)."""
        from stitchmesh.stages.mesh_relax.solver import system_data, system_product

        system_product(system_data(self, h), np.ascontiguousarray(v), out)

    def diagonal(self, h) -> np.ndarray:
        """(V, 3) diagonal of I + h K at the last evaluated state."""
        return 1.0 + h * self.D


def jacobian_exact(model: ForceModel, X: np.ndarray) -> np.ndarray:
    """(3V, 3V) dense df/dx of all forces, every term kept (strut rest lengths frozen), for
    tests on small meshes."""
    n = model.n
    J = np.zeros((3 * n, 3 * n))
    eye = np.eye(3)

    def add_pair(i, j, block):
        for a, b, sgn in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
            J[3 * a:3 * a + 3, 3 * b:3 * b + 3] += sgn * block

    for (i, j), l0 in zip(model.springs, model.rest):
        d = X[i] - X[j]
        L = np.linalg.norm(d)
        u = d / L
        H = model.k_stretch * (l0 / L**2 * np.outer(u, u) + (1 - l0 / L) / L * (eye - np.outer(u, u)))
        add_pair(i, j, -H)
    for (i, _, k), r in zip(model.struts, model.strut_rest):
        d = X[i] - X[k]
        L = np.linalg.norm(d)
        u = d / L
        H = model.k_wale / r * (np.outer(u, u) + (1 - r / L) * (eye - np.outer(u, u)))
        add_pair(i, k, -H)
    C = np.array([[0, -1, 1], [-1, 2, -1], [1, -1, 0]], dtype=float)   # d2(a.b) blocks / I
    for i, j, k in model.shear:
        a, b = X[i] - X[j], X[k] - X[j]
        c = a @ b
        gvec = np.concatenate([b, -(a + b), a])
        H = 0.5 * model.k_shear * (np.outer(gvec, gvec) + c * np.kron(C, eye))
        idx = np.concatenate([np.arange(3 * v, 3 * v + 3) for v in (i, j, k)])
        J[np.ix_(idx, idx)] -= H
    return J
