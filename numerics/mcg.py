"""The modified preconditioned conjugate gradient method of Baraff and Witkin (1998), with the
initialisation of Ascher and Boxerman (2003): solves A x = b for x restricted, vertex by vertex,
to a subspace given by a filter S_i (here: the tangent plane of a surface, a border tangent, or
nothing). A must be symmetric positive definite on the filtered space.

Unknowns are (n, 3) arrays. Stops when the preconditioned residual falls below
``tolerance`` times its initial value, or after ``max_iterations`` (the result says which).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass
class CGResult:
    x: np.ndarray
    iterations: int
    relative_residual: float
    converged: bool


def modified_pcg(apply_a: Callable[[np.ndarray, np.ndarray], None], b: np.ndarray,
                 filt: Callable[[np.ndarray], np.ndarray], diagonal: np.ndarray,
                 tolerance: float = 1e-3, max_iterations: int = 200) -> CGResult:
    """apply_a(v, out) writes A v into out; filt(v) returns S v; diagonal: (n, 3) of A, > 0."""
    inv_p = 1.0 / diagonal
    x = np.zeros_like(b)
    q = np.empty_like(b)
    r = filt(b)
    c = filt(inv_p * r)
    delta0 = float(np.sum(filt(b) * inv_p * filt(b)))
    delta = float(np.sum(r * c))
    if delta0 <= 0.0 or not np.isfinite(delta0):
        return CGResult(x, 0, 0.0 if delta0 == 0.0 else np.inf, delta0 == 0.0)
    it = 0
    while it < max_iterations and delta > tolerance * tolerance * delta0:
        apply_a(c, q)
        q = filt(q)
        cq = float(np.sum(c * q))
        if cq <= 0.0 or not np.isfinite(cq):
            break                               # not positive definite along c: stop here
        alpha = delta / cq
        x += alpha * c
        r -= alpha * q
        s = inv_p * r
        delta_old, delta = delta, float(np.sum(r * s))
        c = filt(s + (delta / delta_old) * c)
        it += 1
    rel = float(np.sqrt(max(delta, 0.0) / delta0))
    return CGResult(x, it, rel, rel <= tolerance)
