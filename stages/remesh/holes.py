"""Holes inside the knitting (eye slots, thumb holes, button holes): border loops that the rows
pass on both sides of, as opposed to a hem or a cuff, where the rows end.

A knitter makes a hole by binding off stitches in one row and casting them on again in a later
one: the hole's lower arc is the top of the rows below it, its upper arc the bottom of the rows
above, the rows beside it run on past it, and beyond it the rows lie as if it were not there.
Two things stand in the way of that in remesh:

- The geodesic distance bends round a hole: above it, in its shadow, it runs along the hole's
  upper arc, the rows there curve up, and a level that grazes the hole's top leaves an island
  of a few triangles (a band "holding both course lines and another loop"). So holes are found
  (hole_loops: the time function does not rise across a fifth of the loop's length or more,
  as it does along a hem or a cuff) and the time function is solved again on the mesh with
  them closed (filled): the rows run straight across.
- A hole smaller than a row lies between two course lines, inside one band, and cannot be
  knitted. So each hole's values are remapped linearly onto a range that straddles m >= 1
  course lines and ends a quarter row beyond the outermost (hole_targets), the difference
  spread harmonically over the surface (zero on the seeds and the other fixed borders).

The band mesher then meets each hole as arcs that leave a course line and come back to it
(notches), and keeps a vertex on each, so that the arcs above and below stay apart.
"""

from __future__ import annotations

import numpy as np


MARGIN = 0.25           # rows: a hole's extremes lie this far beyond the course lines it crosses
OFF_LEVEL = 0.0731      # rows: the range shifted by this, so that a symmetric hole's middle
                        # vertices (on its sides) do not fall on a course line (a tie the level
                        # cut breaks by a step of 1e-6 rows: a collapsed edge)
ACROSS = 0.5            # rows end at a border edge where t rises off it at least this steeply
HOLE_SHARE = 0.2        # a loop with this share of its length not so is a hole


def _edge_triangles(T: np.ndarray, n: int) -> dict[int, int]:
    """Undirected edge key u * n + v (u < v) -> a triangle holding it (border edges have one)."""
    e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    tri = np.tile(np.arange(len(T)), 3)
    key = np.minimum(e[:, 0], e[:, 1]).astype(np.int64) * n + np.maximum(e[:, 0], e[:, 1])
    return dict(zip(key.tolist(), tri.tolist()))


def rise_off(V: np.ndarray, T: np.ndarray, loop: np.ndarray, grad: np.ndarray,
             edge_tri: dict[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """((k,) how steeply t rises going off the surface across each border edge of the closed
    ``loop`` (k,) (edge i from loop[i] to loop[i+1]), as the cosine between t's gradient and
    the edge's outward normal in its triangle (1: the rows end along it, 0: they run into it
    end on, -1: they start from it), (k,) the edges' lengths). grad: (m, 3) t's gradient on each
    triangle T (m, 3) of V (n, 3); edge_tri: from _edge_triangles."""
    n = len(V)
    a, b = loop, np.roll(loop, -1)
    key = np.minimum(a, b).astype(np.int64) * n + np.maximum(a, b)
    tri = np.array([edge_tri[k] for k in key.tolist()], np.int64)
    third = T[tri].sum(axis=1) - a - b
    edge = V[b] - V[a]
    normal = np.cross(V[T[tri, 1]] - V[T[tri, 0]], V[T[tri, 2]] - V[T[tri, 0]])
    out = np.cross(normal, edge)
    out *= np.where(np.einsum("ij,ij->i", out, V[third] - V[a]) > 0, -1.0, 1.0)[:, None]
    g = grad[tri]
    cos = np.einsum("ij,ij->i", g, out) / np.maximum(
        np.linalg.norm(g, axis=1) * np.linalg.norm(out, axis=1), 1e-300)
    return cos, np.linalg.norm(edge, axis=1)


def hole_loops(V: np.ndarray, T: np.ndarray, t: np.ndarray, loops: list[np.ndarray],
               seeded: np.ndarray) -> list[int]:
    """Indices into ``loops`` (vertex ids of V (n, 3), triangles T (m, 3)) of the holes:
    unseeded border loops with HOLE_SHARE of their length or more where the time function t
    (n,) does not rise steeply off the surface. At a hem or a cuff the rows end along the whole
    loop (t rises across it); round a hole they end along its lower arc only, and beside and
    above it the geodesic distance runs along it (in the hole's shadow). seeded: (n,) bool."""
    from stitchmesh.numerics.heat_geodesic import face_gradients

    grad = face_gradients(V, T, t)
    edge_tri = _edge_triangles(T, len(V))
    holes = []
    for i, loop in enumerate(loops):
        if seeded[loop].any() or len(loop) < 3:
            continue
        cos, length = rise_off(V, T, loop, grad, edge_tri)
        if length[cos < ACROSS].sum() >= HOLE_SHARE * length.sum():
            holes.append(i)
    return holes


ABOVE_REACH = 1.5       # rows: a hole has surface this close to it ...
ABOVE = 1.2             # rows: ... that the closed-hole time function takes this far past its top
                        # (rows running on above rise at one row per row: 1.45 over 1.5 rows
                        # above a cap's slots; a dress's armholes and neck 0.48 to 1.05)


def rows_go_over(V: np.ndarray, t: np.ndarray, loop: np.ndarray, height: float) -> bool:
    """Whether the rows run on above the hole ``loop`` (vertex ids of V (n, 3)): with the time
    function t (n,) solved with the hole closed, surface within ABOVE_REACH rows of the loop
    reaches ABOVE rows past the loop's highest value (a cap's crown above an eye slot). A dress's
    armholes and neck open up to the shoulders, where the front's rows meet the back's: no
    surface there runs higher, and they are left to the band mesher as borders."""
    from scipy.spatial import cKDTree

    hits = cKDTree(V).query_ball_point(V[loop], ABOVE_REACH * height)
    near = np.unique(np.concatenate([np.asarray(h, np.int64) for h in hits]))
    return bool(t[near].max() > t[loop].max() + ABOVE * height)


def filled(V: np.ndarray, T: np.ndarray, loops: list[np.ndarray], rings: int = 3
           ) -> tuple[np.ndarray, np.ndarray]:
    """(V' (n + k, 3), T' (m + j, 3)): the mesh with each ``loops`` hole closed by ``rings``
    rings of the loop shrunk towards its centroid and a fan at it, so that a time function on
    it runs across the holes as a knitter's rows do (bound off below a slot, cast on above,
    level beyond it) instead of bending round them. The first n vertices are V's."""
    Vs, Ts = [V], [T]
    n = len(V)
    for loop in loops:
        centre = V[loop].mean(axis=0)
        k = len(loop)
        prev = loop
        for r in range(1, rings + 1):
            f = 1.0 - r / (rings + 1)
            ring = np.arange(n, n + k)
            Vs.append(centre + f * (V[loop] - centre))
            n += k
            nxt = np.roll(np.arange(k), -1)
            Ts.append(np.stack([prev, prev[nxt], ring[nxt]], 1))
            Ts.append(np.stack([prev, ring[nxt], ring], 1))
            prev = ring
        Vs.append(centre[None])
        Ts.append(np.stack([prev, np.roll(prev, -1), np.full(k, n)], 1))
        n += 1
    return np.vstack(Vs), np.vstack(Ts).astype(np.int64)


def hole_targets(t_loop: np.ndarray, height: float) -> np.ndarray:
    """(k,) the values a hole's vertices (their time function t_loop (k,)) are given: t_loop
    mapped linearly onto [(j + 1) h - MARGIN h, (j + m) h + MARGIN h], which straddles the m
    course lines (j + 1) h ... (j + m) h (m = 1 + its span in whole rows, rounded down), the
    range's middle nearest the hole's."""
    lo, hi = float(t_loop.min()), float(t_loop.max())
    m = max(1, int(np.floor((hi - lo) / height + 1.0)))
    length = (m - 1 + 2 * MARGIN) * height
    first = np.floor(0.5 * (lo + hi) / height - 0.5 * (m - 1) + 0.5)     # (j + 1)
    start = (first - MARGIN + OFF_LEVEL) * height
    return start + (t_loop - lo) * (length / max(hi - lo, 1e-300))
