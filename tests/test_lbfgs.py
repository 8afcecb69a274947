"""numerics.lbfgs: the two-loop recursion is the BFGS update (finite termination on a
quadratic with exact line searches), directions descend, non-convex pairs are not stored, and
the memory's state round-trips."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from stitchmesh.numerics.lbfgs import LbfgsMemory


def spd(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return Q @ np.diag(np.geomspace(1.0, 1e3, n)) @ Q.T


def test_exact_line_searches_minimise_a_quadratic_in_n_steps():
    n = 12
    A = spd(n, 1)
    b = np.random.default_rng(2).normal(size=n)
    x = np.zeros(n)
    memory = LbfgsMemory(n)
    for _ in range(n):
        g = A @ x - b
        memory.observe(x, g)
        d = memory.direction(g, lambda v: v)
        x = x + (-(g @ d) / (d @ A @ d)) * d       # exact line search
    assert np.linalg.norm(A @ x - b) < 1e-8 * np.linalg.norm(b)


def test_with_the_exact_inverse_as_h0_the_first_direction_is_newtons():
    A = spd(6, 3)
    g = np.arange(6.0) - 2.5
    memory = LbfgsMemory(5)
    memory.observe(np.zeros(6), g)
    d = memory.direction(g, lambda v: np.linalg.solve(A, v))
    assert np.allclose(A @ d, -g)


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 10), st.integers(0, 10_000), st.integers(1, 8))
def test_directions_descend_and_negative_curvature_is_not_stored(n, seed, size):
    rng = np.random.default_rng(seed)
    memory = LbfgsMemory(size)
    x = rng.normal(size=n)
    for _ in range(12):
        g = rng.normal(size=n)              # gradients of no convex function
        before = len(memory)
        stored = memory.observe(x, g)
        assert len(memory) == min(size, before + stored)
        d = memory.direction(g, lambda v: 2.0 * v)
        assert d @ g < 0
        x = x + 0.1 * d
    for s, y, rho in memory._pairs:
        assert s @ y > 0 and np.isclose(rho, 1 / (s @ y))


def test_the_state_round_trips():
    rng = np.random.default_rng(4)
    A = spd(5, 5)
    memory = LbfgsMemory(3)
    x = rng.normal(size=5)
    for _ in range(6):
        g = A @ x
        memory.observe(x, g)
        x = x + 0.01 * memory.direction(g, lambda v: v)
    again = LbfgsMemory.from_state(3, memory.state())
    g = A @ x
    assert np.array_equal(memory.direction(g, lambda v: v), again.direction(g, lambda v: v))
    empty = LbfgsMemory.from_state(3, LbfgsMemory(3).state())
    assert len(empty) == 0
