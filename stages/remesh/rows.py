"""One knitting row between two course lines, as faces of the labelled mesh (paper 4.1): every
face has exactly two wale edges, its bottom course edges and its top course edges.

The course lines are sequences of vertex ids, both run in the same direction (left to right
seen from the front with the wale direction up; the caller reverses the top line, which the
band's boundary runs the other way). Wale edges join the two lines at matching arc-length
positions; the line with fewer vertices gets a wale edge at every vertex, so most faces are
quads and the others take the extra course edges of the longer line (increases or decreases).

Each face is returned as (corners, b): corners in canonical order (bottom course edges left to
right, right wale edge, top course edges right to left, left wale edge), b its bottom edges.
"""

from __future__ import annotations

import numpy as np

Face = tuple[list[int], int]


def arc_fractions(points: np.ndarray, closed: bool) -> np.ndarray:
    """(k,) the arc-length position of each of the points (k, 3) along their polyline, as a
    fraction of its length (a closed one's includes the closing segment)."""
    seg = np.linalg.norm(np.diff(np.vstack([points, points[:1]]) if closed else points, axis=0),
                         axis=1)
    total = max(float(seg.sum()), 1e-300)
    return np.concatenate([[0.0], np.cumsum(seg)[:len(points) - 1]]) / total


MAX_EXTRA = 3      # a face takes at most this many course edges on its longer side per edge on
                   # its shorter (tessellate joins at most 3 stitches to one in a stitch row)


def whole_gaps(gaps: np.ndarray, total: int) -> np.ndarray:
    """(k,) integers from 1 to MAX_EXTRA (more only where total needs it) summing to ``total``
    (>= k) that round the real ``gaps`` (k,) (summing to about total) by largest remainders."""
    k = len(gaps)
    if total < k:
        raise ValueError(f"{k} gaps of at least 1 cannot sum to {total}")
    cap = max(MAX_EXTRA, -(-total // k))
    g = np.clip(np.floor(gaps), 1, cap).astype(np.int64)
    rest = gaps - g
    while g.sum() < total:
        room = np.flatnonzero(g < cap)
        i = int(room[np.argmax(rest[room])])
        g[i] += 1
        rest[i] -= 1.0
    while g.sum() > total:
        can = np.flatnonzero(g > 1)
        i = int(can[np.argmin(rest[can])])
        g[i] -= 1
        rest[i] += 1.0
    return g


def _positions(src_frac: np.ndarray, dst_frac: np.ndarray, closed: bool) -> np.ndarray:
    """(k,) fractional indices into the destination line of the source fractions."""
    n = len(dst_frac)
    if closed:
        x = np.concatenate([dst_frac, [1.0]])
        return np.interp(src_frac % 1.0, x, np.arange(n + 1))
    return np.interp(src_frac, dst_frac, np.arange(n))


def _offset(bottom: np.ndarray, top: np.ndarray, fb: np.ndarray, ft: np.ndarray) -> float:
    """The rotation (a fraction) that best aligns a closed top line with a closed bottom one:
    the circular mean of (nearest top point's fraction - bottom point's fraction)."""
    d2 = ((bottom[:, None, :] - top[None, :, :]) ** 2).sum(axis=2)
    near = np.argmin(d2, axis=1)
    angle = 2 * np.pi * (ft[near] - fb)
    return float(np.arctan2(np.sin(angle).mean(), np.cos(angle).mean()) / (2 * np.pi)) % 1.0


def project(points: np.ndarray, line: np.ndarray, closed: bool) -> np.ndarray:
    """(k,) fractional vertex indices along the polyline ``line`` (n, 3) of the points (k, 3)
    nearest to each of ``points`` (k, 3)."""
    a = line
    b = np.roll(line, -1, axis=0) if closed else line[1:]
    a = a if closed else line[:-1]
    if not len(a):
        return np.zeros(len(points))
    ab = b - a                                                    # (s, 3)
    ap = points[:, None, :] - a[None, :, :]                       # (k, s, 3)
    f = np.clip(np.einsum("ksi,si->ks", ap, ab) / np.maximum((ab * ab).sum(1), 1e-300), 0, 1)
    d2 = ((ap - f[:, :, None] * ab[None]) ** 2).sum(axis=2)
    j = np.argmin(d2, axis=1)
    return j + f[np.arange(len(points)), j]


def _monotone_turn(r: np.ndarray, n: int) -> np.ndarray | None:
    """Unwrap fractional indices r (k,) on a closed line of n vertices into a non-decreasing
    sequence going once round (or None if they do not go round once)."""
    d = (np.diff(r) + n / 2) % n - n / 2
    u = np.concatenate([[r[0]], r[0] + np.cumsum(d)])
    closing = (r[0] + n - u[-1] + n / 2) % n - n / 2 + (u[-1] - r[0])
    if abs(closing - n) > 0.25 * n:
        return None
    return np.maximum.accumulate(u)


def _matched(nearest: np.ndarray, by_length: np.ndarray, n: int) -> np.ndarray:
    """Where the vertices of one closed line meet the other (fractional indices, once round,
    non-decreasing): the mean of their nearest points (kept in order) and their arc-length
    positions, or the latter alone where the nearest points do not go round once."""
    length = np.concatenate([[by_length[0]], by_length[0] + np.cumsum(np.diff(by_length) % n)])
    near = _monotone_turn(nearest, n)
    if near is None:
        return length
    near = near + n * np.round((length[0] - near[0]) / n)
    return near


def _gaps_round(r: np.ndarray, n: int) -> np.ndarray:
    gaps = np.diff(np.concatenate([r, [r[0] + n]]))
    gaps = np.maximum(gaps, 1e-9)
    return whole_gaps(gaps * n / gaps.sum(), n)


def ring(bottom: list[int], top: list[int], xyz: np.ndarray) -> list[Face]:
    """The faces of a closed row between the closed course lines ``bottom`` and ``top``
    (vertex ids, each at least 1 long; a line may pass a vertex twice, as a bridge does)."""
    B, T = np.asarray(bottom), np.asarray(top)
    fb, ft = arc_fractions(xyz[B], True), arc_fractions(xyz[T], True)
    shift = _offset(xyz[B], xyz[T], fb, ft)
    nb, nt = len(B), len(T)
    faces: list[Face] = []
    if nb <= nt:
        # where each bottom vertex meets the top line: its nearest point, kept in order round
        # the loop, else (the lines too unlike) the same arc-length fraction
        r = _matched(project(xyz[B], xyz[T], True), _positions(fb + shift, ft, True), nt)
        G = _gaps_round(r, nt)
        j = (int(np.floor(r[0] + 0.5)) + np.concatenate([[0], np.cumsum(G)[:-1]])) % nt
        for i in range(nb):
            tops = [int(T[(j[i] + s) % nt]) for s in range(G[i] + 1)]
            faces.append(([int(B[i]), int(B[(i + 1) % nb])] + tops[::-1], 1))
    else:
        q = _matched(project(xyz[T], xyz[B], True), _positions(ft - shift, fb, True), nb)
        G = _gaps_round(q, nb)
        i = (int(np.floor(q[0] + 0.5)) + np.concatenate([[0], np.cumsum(G)[:-1]])) % nb
        for k in range(nt):
            bottoms = [int(B[(i[k] + s) % nb]) for s in range(G[k] + 1)]
            faces.append((bottoms + [int(T[(k + 1) % nt]), int(T[k])], int(G[k])))
    return faces


def strip(bottom: list[int], top: list[int], xyz: np.ndarray) -> list[Face]:
    """The faces of an open row between the open course lines ``bottom`` and ``top`` (vertex
    ids, at least 2 each), whose first vertices are joined by the left end's wale edge and
    whose last by the right end's."""
    B, T = np.asarray(bottom), np.asarray(top)
    fb, ft = arc_fractions(xyz[B], False), arc_fractions(xyz[T], False)
    fb, ft = fb / max(fb[-1], 1e-300), ft / max(ft[-1], 1e-300)
    nb, nt = len(B) - 1, len(T) - 1             # course edges
    faces: list[Face] = []
    if nb <= nt:
        r = _positions(fb, ft, False)
        G = whole_gaps(np.maximum(np.diff(r), 1e-9) * nt / max(np.diff(r).sum(), 1e-300), nt)
        j = np.concatenate([[0], np.cumsum(G)])
        for i in range(nb):
            tops = [int(T[s]) for s in range(j[i], j[i + 1] + 1)]
            faces.append(([int(B[i]), int(B[i + 1])] + tops[::-1], 1))
    else:
        q = _positions(ft, fb, False)
        G = whole_gaps(np.maximum(np.diff(q), 1e-9) * nb / max(np.diff(q).sum(), 1e-300), nb)
        i = np.concatenate([[0], np.cumsum(G)])
        for k in range(nt):
            bottoms = [int(B[s]) for s in range(i[k], i[k + 1] + 1)]
            faces.append((bottoms + [int(T[k + 1]), int(T[k])], int(G[k])))
    return faces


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
