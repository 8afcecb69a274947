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

- Inversion barrier (ours, not the paper's) on every face corner (i, j, k) = (previous, corner,
  next): the signed area A = n_j . ((x_k - x_j) x (x_i - x_j)) / 2 along the surface normal n_j
  at the corner (frozen during a step), over its value A0 in the tessellated mesh, s = A / A0.
  Below s_hat it costs k_area |A0| b(s) with the barrier of Li et al. 2020 (IPC),
  b(s) = -(s - s_hat)^2 ln(s / s_hat), which grows without bound as s -> 0: a face cannot fold
  through zero area. It acts only where a corner has lost most of its area (a crown closed by a
  fan of triangles, where the stitches want more room than the surface has), so elsewhere the
  paper's model is unchanged. Constrained runs only (it needs the surface's normal).

The solver uses each element's Hessian with its indefinite part removed (the transverse term of
a compressed spring, the (a . b) second-derivative term of shear), so that I + h K is symmetric
positive definite; `jacobian_exact` gives the full derivative, which the tests compare with
finite differences.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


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


@njit(cache=True, inline="always")
def _corner_area(X, normal, i, j, k, g):
    """Signed area of corner (i, j, k) along n_j, and its gradient into g (9,) for i, j, k."""
    n0, n1, n2 = normal[j, 0], normal[j, 1], normal[j, 2]
    a0, a1, a2 = X[i, 0] - X[j, 0], X[i, 1] - X[j, 1], X[i, 2] - X[j, 2]   # to previous
    b0, b1, b2 = X[k, 0] - X[j, 0], X[k, 1] - X[j, 1], X[k, 2] - X[j, 2]   # to next
    area = 0.5 * (n0 * (b1 * a2 - b2 * a1) + n1 * (b2 * a0 - b0 * a2) + n2 * (b0 * a1 - b1 * a0))
    # dA/dx_i = (n x b) / 2, dA/dx_k = (a x n) / 2, dA/dx_j = -(both)
    g[0], g[1], g[2] = 0.5 * (n1 * b2 - n2 * b1), 0.5 * (n2 * b0 - n0 * b2), 0.5 * (n0 * b1 - n1 * b0)
    g[6], g[7], g[8] = 0.5 * (a1 * n2 - a2 * n1), 0.5 * (a2 * n0 - a0 * n2), 0.5 * (a0 * n1 - a1 * n0)
    for t in range(3):
        g[3 + t] = -(g[t] + g[6 + t])
    return area


@njit(cache=True, inline="always")
def _corner_area_only(X, normal, i, j, k):
    """Signed area of corner (i, j, k) along n_j (as _corner_area, without the gradient)."""
    a0, a1, a2 = X[i, 0] - X[j, 0], X[i, 1] - X[j, 1], X[i, 2] - X[j, 2]
    b0, b1, b2 = X[k, 0] - X[j, 0], X[k, 1] - X[j, 1], X[k, 2] - X[j, 2]
    return 0.5 * (normal[j, 0] * (b1 * a2 - b2 * a1) + normal[j, 1] * (b2 * a0 - b0 * a2)
                  + normal[j, 2] * (b0 * a1 - b1 * a0))


@njit(cache=True)
def corner_areas(X, normal, corners, out):
    """out (C,): signed area of every corner (i, j, k) along n_j."""
    g = np.empty(9)
    for c in range(corners.shape[0]):
        out[c] = _corner_area(X, normal, corners[c, 0], corners[c, 1], corners[c, 2], g)


@njit(cache=True, parallel=True)
def _corner_ratios(X, normal, corners, area0, out):
    """out (C,): A / A0 of every guarded corner (inf where unguarded)."""
    for c in prange(corners.shape[0]):
        a0 = area0[c]
        out[c] = np.inf if a0 == 0.0 else _corner_area_only(
            X, normal, corners[c, 0], corners[c, 1], corners[c, 2]) / a0


@njit(cache=True)
def barrier(X, normal, corners, area0, k_area, s_hat, F, G, coef, D):
    """Add the inversion barrier's forces to F and its Gauss-Newton Hessian
    coef[c] g g^T (gradient g in G[c]) to the diagonal D; return its energy (inf when a corner
    the barrier guards has no positive area left). Only the corners below s_hat cost work
    beyond their area."""
    ratio = np.empty(corners.shape[0])
    _corner_ratios(X, normal, corners, area0, ratio)
    coef[:] = 0.0
    energy = 0.0
    for c in range(corners.shape[0]):
        s = ratio[c]
        if s >= s_hat:
            continue
        if s <= 0.0:
            return np.inf
        a0 = area0[c]
        i, j, k = corners[c, 0], corners[c, 1], corners[c, 2]
        _corner_area(X, normal, i, j, k, G[c])
        ln = np.log(s / s_hat)
        dsh = s - s_hat
        energy += k_area * abs(a0) * (-dsh * dsh * ln)
        db = -2.0 * dsh * ln - dsh * dsh / s                 # b'(s) < 0
        ddb = -2.0 * ln - 4.0 * dsh / s + dsh * dsh / (s * s)  # b''(s) > 0
        f = -k_area * abs(a0) * db / a0                       # -dE/dA
        coef[c] = k_area * ddb / abs(a0)
        for t in range(3):
            F[i, t] += f * G[c, t]
            F[j, t] += f * G[c, 3 + t]
            F[k, t] += f * G[c, 6 + t]
            D[i, t] += coef[c] * G[c, t] * G[c, t]
            D[j, t] += coef[c] * G[c, 3 + t] * G[c, 3 + t]
            D[k, t] += coef[c] * G[c, 6 + t] * G[c, 6 + t]
    return energy


ENERGY_BLOCK = 1024     # elements per partial sum of energy_only (fixed: see its docstring)


@njit(cache=True, inline="always")
def _blocks(n):
    """How many blocks of ENERGY_BLOCK elements n elements fill (the last one partly)."""
    return (n + ENERGY_BLOCK - 1) // ENERGY_BLOCK


@njit(cache=True, parallel=True)
def energy_only(X, springs, rest, k_stretch, struts, strut_rest, k_wale, shear, k_shear,
                normal, corners, area0, k_area, s_hat):
    """The energy ``evaluate`` and ``barrier`` return, without forces or Hessians (for the line
    search): the same terms, in parallel, each kind's summed over fixed blocks of ENERGY_BLOCK
    elements, the block sums then added in order, so the sum is the same whatever the thread
    count."""
    n_s, n_w, n_h = springs.shape[0], struts.shape[0], shear.shape[0]
    n_c = corners.shape[0] if k_area > 0.0 else 0
    b_s, b_w, b_h, b_c = _blocks(n_s), _blocks(n_w), _blocks(n_h), _blocks(n_c)
    partial = np.zeros(b_s + b_w + b_h + b_c)
    folded = np.zeros(b_c, np.int64)
    for b in prange(b_s):
        e = 0.0
        for s in range(b * ENERGY_BLOCK, min(n_s, (b + 1) * ENERGY_BLOCK)):
            d = _direction(X, springs[s, 0], springs[s, 1])[0]
            e += k_stretch * (d - rest[s] - rest[s] * np.log(d / rest[s]))
        partial[b] = e
    for b in prange(b_w):
        e = 0.0
        for w in range(b * ENERGY_BLOCK, min(n_w, (b + 1) * ENERGY_BLOCK)):
            d = _direction(X, struts[w, 0], struts[w, 2])[0]
            e += 0.5 * k_wale / strut_rest[w] * (d - strut_rest[w]) ** 2
        partial[b_s + b] = e
    for b in prange(b_h):
        e = 0.0
        for h in range(b * ENERGY_BLOCK, min(n_h, (b + 1) * ENERGY_BLOCK)):
            i, j, k = shear[h, 0], shear[h, 1], shear[h, 2]
            c = 0.0
            for t in range(3):
                c += (X[i, t] - X[j, t]) * (X[k, t] - X[j, t])
            e += 0.25 * k_shear * c * c
        partial[b_s + b_w + b] = e
    for b in prange(b_c):
        e = 0.0
        f = 0
        for c in range(b * ENERGY_BLOCK, min(n_c, (b + 1) * ENERGY_BLOCK)):
            a0 = area0[c]
            if a0 != 0.0:
                s = _corner_area_only(X, normal, corners[c, 0], corners[c, 1], corners[c, 2]) / a0
                if s <= 0.0:
                    f += 1
                elif s < s_hat:
                    e += k_area * abs(a0) * (-(s - s_hat) ** 2 * np.log(s / s_hat))
        partial[b_s + b_w + b_h + b] = e
        folded[b] = f
    if folded.sum():
        return np.inf
    e = 0.0
    for b in range(partial.shape[0]):
        e += partial[b]
    return e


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
    """The elements and stiffnesses; ``forces(X)`` evaluates and keeps the Hessian data.

    corners (C, 3), area0 (C,), k_area, s_hat: the inversion barrier (``corners`` None: none);
    its normals (V, 3) are set per step by ``start_step``."""

    def __init__(self, n_vertices, springs, rest, k_stretch, struts, r_wale, k_wale, shear, k_shear,
                 corners=None, area0=None, k_area=0.0, s_hat=0.1):
        self.n = n_vertices
        self.springs, self.rest, self.k_stretch = springs, rest, float(k_stretch)
        self.struts, self.r_wale, self.k_wale = struts, float(r_wale), float(k_wale)
        self.shear, self.k_shear = shear, float(k_shear)
        self.corners = np.zeros((0, 3), np.int64) if corners is None else corners
        self.area0 = np.zeros(0) if area0 is None else area0
        self.k_area, self.s_hat = float(k_area), float(s_hat)
        self.normal = np.zeros((n_vertices, 3))
        self.F = np.zeros((n_vertices, 3))
        self.su = np.zeros((len(springs), 3))
        self.sa = np.zeros(len(springs))
        self.sb = np.zeros(len(springs))
        self.wu = np.zeros((len(struts), 3))
        self.wa = np.zeros(len(struts))
        self.wb = np.zeros(len(struts))
        self.g = np.zeros((len(shear), 9))
        self.G = np.zeros((len(self.corners), 9))
        self.coef = np.zeros(len(self.corners))
        self.strut_rest = np.ones(len(struts))
        self.D = np.zeros((n_vertices, 3))

    def start_step(self, X, normal=None) -> None:
        """Freeze the strut rest lengths (and the barrier's normals) for a step."""
        self.strut_rest = strut_rest_lengths(X, self.struts, self.r_wale)
        if normal is not None:
            self.normal = np.ascontiguousarray(normal)

    def forces(self, X) -> tuple[np.ndarray, float]:
        e = evaluate(X, self.springs, self.rest, self.k_stretch, self.struts, self.strut_rest,
                     self.k_wale, self.shear, self.k_shear, self.F, self.su, self.sa, self.sb,
                     self.wu, self.wa, self.wb, self.g, self.D)
        if len(self.corners) and self.k_area > 0:
            e += barrier(X, self.normal, self.corners, self.area0, self.k_area, self.s_hat,
                         self.F, self.G, self.coef, self.D)
        return self.F, e

    def energy(self, X) -> float:
        """The energy at X with this step's frozen rest lengths and normals (infinite past a
        fold the barrier guards); the Hessian data of the last ``forces`` call is kept."""
        return energy_only(X, self.springs, self.rest, self.k_stretch, self.struts,
                           self.strut_rest, self.k_wale, self.shear, self.k_shear, self.normal,
                           self.corners, self.area0, self.k_area, self.s_hat)

    def folds(self, X, normal) -> bool:
        """Whether a corner the barrier guards has no positive area left at X, seen along
        ``normal`` (V, 3) (the surface's normals where X lies, which the next step freezes)."""
        if not len(self.corners) or self.k_area <= 0:
            return False
        ratio = np.empty(self.corners.shape[0])
        _corner_ratios(X, np.ascontiguousarray(normal), self.corners, self.area0, ratio)
        return bool((ratio <= 0.0).any())

    def active_barrier(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(corners (A, 3), gradients (A, 9), coefficients (A,)) of the barrier terms that act
        at the last evaluated state."""
        on = np.flatnonzero(self.coef > 0)
        return self.corners[on], self.G[on], self.coef[on]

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
    if len(model.corners) and model.k_area > 0:
        g = np.zeros(9)
        for (i, j, k), a0 in zip(model.corners, model.area0):
            if a0 == 0.0:
                continue
            s = _corner_area(X, model.normal, i, j, k, g) / a0
            if s >= model.s_hat:
                continue
            sh, ln = model.s_hat, np.log(s / model.s_hat)
            db = -2.0 * (s - sh) * ln - (s - sh) ** 2 / s
            ddb = -2.0 * ln - 4.0 * (s - sh) / s + (s - sh) ** 2 / s ** 2
            n = model.normal[j]
            cross = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
            # d2A: A = n . (b x a) / 2 with a = x_i - x_j, b = x_k - x_j
            d2 = np.zeros((9, 9))
            blocks = {(0, 2): 0.5 * cross, (2, 0): -0.5 * cross}
            for (p, q), blk in blocks.items():
                for (pp, sp), (qq, sq) in (((p, 1), (q, 1)), ((p, 1), (1, -1)), ((1, -1), (q, 1)),
                                           ((1, -1), (1, -1))):
                    d2[3 * pp:3 * pp + 3, 3 * qq:3 * qq + 3] += sp * sq * blk
            H = model.k_area * abs(a0) * (ddb / a0 ** 2 * np.outer(g, g) + db / a0 * d2)
            idx = np.concatenate([np.arange(3 * v, 3 * v + 3) for v in (i, j, k)])
            J[np.ix_(idx, idx)] -= H
    return J
