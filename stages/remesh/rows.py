"""One knitting row between two course lines, as faces of the labelled mesh (paper 4.1): every
face has exactly two wale edges, its bottom course edges and its top course edges.

The course lines are sequences of vertex ids, both run in the same direction (left to right
seen from the front with the wale direction up; the caller reverses the top line, which the
band's boundary runs the other way). Wale edges join the two lines where the sum of their
squared lengths is least (a shortest-path match, as in contour stitching), so they run across
the row wherever either line has vertices the other lacks; most faces are quads and the
others take the extra course edges of one line (increases or decreases, up to MAX_EXTRA).

Each face is returned as (corners, b): corners in canonical order (bottom course edges left to
right, right wale edge, top course edges right to left, left wale edge), b its bottom edges.
"""

from __future__ import annotations

import numpy as np

Face = tuple[list[int], int]


MAX_EXTRA = 3      # a face takes at most this many course edges on its longer side per edge on
                   # its shorter (tessellate joins at most 3 stitches to one in a stitch row)
NON_QUAD = 0.1     # the cost of a face that is not a quad, in squared wale heights
STEEP = 1e4        # times NON_QUAD: a face whose one side is over MAX_EXTRA times the other
                   # (tessellate cannot join that many stitches to one in a stitch row)


def _arc(points: np.ndarray) -> np.ndarray:
    """(k,) arc length along the polyline points (k, 3) at each point."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def _cheapest_path(W: np.ndarray, sb: np.ndarray, st: np.ndarray, cap: int,
                   penalty: float) -> tuple[float, list]:
    """The cheapest monotone path of wale edges from (0, 0) to (nb, nt) over the squared
    wale lengths W (nb + 1, nt + 1): each step is a face of 1 bottom and q top edges or p
    bottom and 1 top (p, q <= cap), costing its new wale edge, the square of the difference
    of its bottom and top widths (sb: (nb + 1,), st: (nt + 1,) arc lengths along the lines),
    ``penalty`` per extra edge, and STEEP penalties for a side over MAX_EXTRA times the other's
    width. Returns (cost, [(i, j, p, q), ...] in order)."""
    nb, nt = W.shape[0] - 1, W.shape[1] - 1
    moves = [(1, q) for q in range(1, cap + 1)] + [(p, 1) for p in range(2, cap + 1)]
    D = np.full((nb + 1, nt + 1), np.inf)
    how = np.full((nb + 1, nt + 1), -1, np.int64)
    D[0, 0] = W[0, 0]
    for i in range(nb):
        row = D[i]
        if not np.isfinite(row).any():
            continue
        for m, (p, q) in enumerate(moves):
            if i + p > nb or q > nt:
                continue
            wb, wt = sb[i + p] - sb[i], st[q:] - st[:nt + 1 - q]
            taper = wb - wt
            steep = np.maximum(wb, wt) > MAX_EXTRA * np.minimum(wb, wt)
            cand = (row[:nt + 1 - q] + W[i + p, q:] + taper * taper + penalty * (p + q - 2)
                    + STEEP * penalty * steep)
            better = cand < D[i + p, q:]
            D[i + p, q:][better] = cand[better]
            how[i + p, q:][better] = m
    if not np.isfinite(D[nb, nt]):
        raise ValueError(f"no row of faces joins {nb} bottom and {nt} top edges")
    steps = []
    i, j = nb, nt
    while i or j:
        p, q = moves[how[i, j]]
        i, j = i - p, j - q
        steps.append((i, j, p, q))
    return float(D[nb, nt]), steps[::-1]


def _join(B: np.ndarray, T: np.ndarray, xyz: np.ndarray, closed: bool,
          anchors: list[int]) -> list[Face]:
    """The faces between course lines B and T (vertex ids; closed lines start again at their
    first vertex, the top from each of ``anchors``) with the least squared wale length: wale
    edges run across the row instead of slanting, wherever either line has extra vertices."""
    nb, nt = (len(B), len(T)) if closed else (len(B) - 1, len(T) - 1)
    cap = max(MAX_EXTRA, -(-nt // nb), -(-nb // nt))
    ib = np.arange(nb + 1) % len(B)
    best = None
    for a in anchors:
        jt = (a + np.arange(nt + 1)) % len(T)
        W = ((xyz[B[ib]][:, None, :] - xyz[T[jt]][None, :, :]) ** 2).sum(axis=2)
        height2 = float(np.median(W.min(axis=1)))
        cost, steps = _cheapest_path(W, _arc(xyz[B[ib]]), _arc(xyz[T[jt]]), cap,
                                     NON_QUAD * height2)
        if best is None or cost < best[0]:
            best = (cost, steps, jt)
    _, steps, jt = best
    return [([int(B[ib[i + s]]) for s in range(p + 1)]
             + [int(T[jt[j + s]]) for s in range(q, -1, -1)], p) for i, j, p, q in steps]


def ring(bottom: list[int], top: list[int], xyz: np.ndarray) -> list[Face]:
    """The faces of a closed row between the closed course lines ``bottom`` and ``top``
    (vertex ids, each at least 1 long; a line may pass a vertex twice, as a bridge does)."""
    B, T = np.asarray(bottom), np.asarray(top)
    near = int(np.argmin(((xyz[T] - xyz[B[0]]) ** 2).sum(axis=1)))
    return _join(B, T, xyz, True, sorted({(near + d) % len(T) for d in (-1, 0, 1)}))


def strip(bottom: list[int], top: list[int], xyz: np.ndarray) -> list[Face]:
    """The faces of an open row between the open course lines ``bottom`` and ``top`` (vertex
    ids, at least 2 each), whose first vertices are joined by the left end's wale edge and
    whose last by the right end's."""
    return _join(np.asarray(bottom), np.asarray(top), xyz, False, [0])


def fan_to_apex(bottom: list[int], apex: int) -> list[Face]:
    """A row that ends at a point (a cone tip): triangles from each edge of the closed
    ``bottom`` line to ``apex`` (one bottom edge, no top)."""
    n = len(bottom)
    return [([int(bottom[i]), int(bottom[(i + 1) % n]), int(apex)], 1) for i in range(n)]


def fan_from_apex(apex: int, top: list[int]) -> list[Face]:
    """A row that starts at a point (a seed point): triangles from ``apex`` to each edge of the
    closed ``top`` line, given in the band's direction (right to left seen from the front)."""
    n = len(top)
    return [([int(apex), int(top[i]), int(top[(i + 1) % n])], 0) for i in range(n)]
