"""Limited-memory BFGS directions with a preconditioner as the initial inverse Hessian
(Nocedal and Wright, Numerical Optimization, 2nd ed., Algorithm 7.4), kept outside any
solver loop so a caller can bound, cut and line-search the step itself.

Vectors are flat (n,) float64 arrays. The caller supplies H0: v -> an approximation of
(Hessian)^-1 v that is symmetric positive definite on the motions it searches (for example a
banded Cholesky solve of the stiff part of the Hessian). Curvature pairs with s.y <= 0 (the
energy is not convex there) are not stored, so every direction is a descent direction.
"""

from __future__ import annotations

from collections import deque
from typing import Callable

import numpy as np

Vector = np.ndarray


class LbfgsMemory:
    """The last ``size`` curvature pairs (s = x_{k+1} - x_k, y = g_{k+1} - g_k)."""

    def __init__(self, size: int):
        if size < 0:
            raise ValueError(f"an L-BFGS memory holds a non-negative count of pairs, not {size}")
        self.size = int(size)
        self._pairs: deque = deque(maxlen=max(self.size, 1))
        self._last: tuple[Vector, Vector] | None = None

    def __len__(self) -> int:
        return len(self._pairs) if self.size else 0

    def clear(self) -> None:
        """Forget every pair (the point and gradient of the next ``observe`` start afresh)."""
        self._pairs.clear()
        self._last = None

    def observe(self, x: Vector, g: Vector) -> bool:
        """Record the point x (n,) and its gradient g (n,); store the pair from the last point
        seen if its curvature s.y is positive. Returns whether a pair was stored."""
        stored = False
        if self._last is not None and self.size:
            s, y = x - self._last[0], g - self._last[1]
            sy = float(s @ y)
            if sy > 1e-12 * float(np.linalg.norm(s) * np.linalg.norm(y)) and sy > 0.0:
                self._pairs.append((s, y, 1.0 / sy))
                stored = True
        self._last = (x.copy(), g.copy())
        return stored

    def direction(self, g: Vector, H0: Callable[[Vector], Vector]) -> Vector:
        """-H g (n,): the two-loop recursion over the stored pairs, with H0 scaled by
        s.y / y.H0 y of the newest pair (Nocedal and Wright, Eq. 7.20, for a preconditioner)."""
        q = g.copy()
        pairs = list(self._pairs) if self.size else []
        alphas = []
        for s, y, rho in reversed(pairs):
            a = rho * float(s @ q)
            alphas.append(a)
            q -= a * y
        r = H0(q)
        if pairs:
            s, y, rho = pairs[-1]
            H0y = H0(y)
            yHy = float(y @ H0y)
            if yHy > 0.0:
                r *= (1.0 / rho) / yHy
        for (s, y, rho), a in zip(pairs, reversed(alphas)):
            b = rho * float(y @ r)
            r += (a - b) * s
        return -r

    def state(self) -> dict:
        """The memory as arrays (for a checkpoint): s, y (k, n) oldest first; last_x, last_g
        (n,) or (0,) when nothing was observed."""
        n = len(self._last[0]) if self._last is not None else 0
        pairs = list(self._pairs) if self.size else []
        return {"s": np.array([p[0] for p in pairs]).reshape(len(pairs), n),
                "y": np.array([p[1] for p in pairs]).reshape(len(pairs), n),
                "last_x": self._last[0] if self._last is not None else np.zeros(0),
                "last_g": self._last[1] if self._last is not None else np.zeros(0)}

    @classmethod
    def from_state(cls, size: int, state: dict) -> "LbfgsMemory":
        """The memory ``state`` describes, holding ``size`` pairs at most (its newest ones)."""
        memory = cls(size)
        for s, y in zip(state["s"], state["y"]):
            memory._pairs.append((np.array(s, np.float64), np.array(y, np.float64),
                                  1.0 / float(s @ y)))
        if len(state["last_x"]):
            memory._last = (np.array(state["last_x"], np.float64),
                            np.array(state["last_g"], np.float64))
        return memory
