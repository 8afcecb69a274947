"""Gauss linking number of two closed polygonal curves: a topological invariant, so a yarn
pulled through another changes it (the oracle of ../shared/NOTES.md for pull-through).

Exact for polygons: the sum over segment pairs of the signed solid angle each pair subtends
(Klenin and Langowski 2000), divided by 4 pi; the result is an integer up to rounding when the
curves do not touch.
"""

from __future__ import annotations

import numpy as np


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-300)


def linking_number(a: np.ndarray, b: np.ndarray) -> float:
    """Gauss linking number of closed polygons a (n, 3) and b (m, 3) (each closes from its
    last point back to its first)."""
    p1, p2 = a, np.roll(a, -1, axis=0)
    p3, p4 = b, np.roll(b, -1, axis=0)
    P1, P2 = p1[:, None], p2[:, None]
    P3, P4 = p3[None], p4[None]
    r13, r14, r23, r24 = P3 - P1, P4 - P1, P3 - P2, P4 - P2
    n1 = _unit(np.cross(r13, r14))
    n2 = _unit(np.cross(r14, r24))
    n3 = _unit(np.cross(r24, r23))
    n4 = _unit(np.cross(r23, r13))
    dot = lambda x, y: np.clip(np.einsum("ijk,ijk->ij", x, y), -1.0, 1.0)   # noqa: E731
    omega = (np.arcsin(dot(n1, n2)) + np.arcsin(dot(n2, n3)) + np.arcsin(dot(n3, n4))
             + np.arcsin(dot(n4, n1)))
    sign = np.sign(np.einsum("ijk,ijk->ij", np.cross(P4 - P3, P2 - P1), r13))
    return float(np.sum(omega * sign) / (4 * np.pi))
