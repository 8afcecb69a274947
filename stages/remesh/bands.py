"""The bands of a level-cut triangle mesh: connected pieces of the surface between two
consecutive course lines, each with its boundary cycles split into runs along the lower
course line ("B"), the upper one ("T") and the mesh border ("W"). Every cycle keeps its band
on the left (the triangles' orientation), so a band's upper line runs the other way to its
lower one. A signal (SIGINT, SIGTERM) stops the search between two bands (stitchmesh.interrupt).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from stitchmesh import interrupt
from stitchmesh.numerics.level_cut import LevelCut


@dataclass
class Run:
    """kind "B", "T" or "W"; vertices: (k,) the cut mesh's vertices along it in order, both
    ends included (a closed run's last vertex is not repeated); closed: a whole cycle."""

    kind: str
    vertices: np.ndarray
    closed: bool


@dataclass
class Band:
    """index: k (between levels k - 1 and k); triangles: (m,) of the cut mesh; cycles: the
    boundary cycles as runs, in order."""

    index: int
    triangles: np.ndarray
    cycles: list[list[Run]]


def bands(cut: LevelCut) -> list[Band]:
    """Every band piece of ``cut``, ordered by band index (then by first triangle)."""
    T = cut.T
    n = len(cut.V)
    m = len(T)
    src = T.ravel()
    dst = np.roll(T, -1, axis=1).ravel()
    tri = np.repeat(np.arange(m), 3)
    key = np.minimum(src, dst) * n + np.maximum(src, dst)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = np.flatnonzero(ks[1:] == ks[:-1])
    twin = np.full(len(src), -1, np.int64)
    twin[order[same]] = order[same + 1]
    twin[order[same + 1]] = order[same]
    lv = cut.level
    on_level = (lv[src] >= 0) & (lv[src] == lv[dst])
    inner = twin >= 0
    joins = inner & ~on_level
    a, b = tri[joins], tri[twin[joins]]
    graph = sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(m, m))
    _, piece = connected_components(graph, directed=False)
    boundary = ~inner | on_level
    out = []
    first_tri = np.full(piece.max() + 1, m)
    np.minimum.at(first_tri, piece, np.arange(m))
    pieces = sorted(range(piece.max() + 1), key=lambda p: (int(cut.band[first_tri[p]]),
                                                           int(first_tri[p])))
    h_of_piece = {}
    for h in np.flatnonzero(boundary):
        h_of_piece.setdefault(int(piece[tri[h]]), []).append(int(h))
    tris = np.argsort(piece, kind="stable")           # each piece's triangles, in order
    starts = np.searchsorted(piece[tris], np.arange(piece.max() + 2))
    for p in pieces:
        interrupt.check()
        k = int(cut.band[first_tri[p]])
        hs = h_of_piece.get(p, [])
        out.append(Band(k, tris[starts[p]:starts[p + 1]], _cycles(hs, src, dst, lv, on_level, k)))
    return out


def _cycles(hs: list[int], src, dst, lv, on_level, k: int) -> list[list[Run]]:
    """The boundary half-edges hs of one band chained into cycles of runs."""
    starting = {}
    for h in hs:
        starting.setdefault(int(src[h]), []).append(h)
    used = set()
    cycles = []
    for h0 in hs:
        if h0 in used:
            continue
        chain = []
        h = h0
        while h not in used:
            used.add(h)
            chain.append(h)
            options = [x for x in starting.get(int(dst[h]), []) if x not in used]
            if not options:
                break
            h = options[0]
        kinds = ["B" if on_level[x] and lv[src[x]] == k - 1 else
                 "T" if on_level[x] and lv[src[x]] == k else "W" for x in chain]
        cycles.append(_runs(chain, kinds, src))
    return cycles


def _runs(chain: list[int], kinds: list[str], src) -> list[Run]:
    n = len(chain)
    if all(x == kinds[0] for x in kinds):
        return [Run(kinds[0], np.array([src[h] for h in chain], np.int64), True)]
    start = next(i for i in range(n) if kinds[i] != kinds[i - 1])
    runs: list[Run] = []
    i = start
    while True:
        kind = kinds[i % n]
        verts = []
        while kinds[i % n] == kind and (not verts or i % n != start):
            verts.append(int(src[chain[i % n]]))
            i += 1
        verts.append(int(src[chain[i % n]]))          # the run's last vertex: the next's first
        runs.append(Run(kind, np.array(verts, np.int64), False))
        if i % n == start:
            break
    return runs


def saddles(cut: LevelCut, band: Band, loops: list[np.ndarray],
            split: bool) -> list[tuple[list[int], list[int], int]]:
    """Where the time function's level sets join the cycles ``loops`` (cut mesh vertex ids,
    two or more): for a split (upper lines), joining the band's edges from the top down,
    Kruskal-wise, each time two groups of loops first meet, (the loops of one group, of the
    other, the joining edge's lower vertex: the saddle the level sets pass on their way up);
    for a merge (lower lines) the same with the time function reversed. len(loops) - 1 joins,
    in the order the level sets make them."""
    T = cut.T[band.triangles]
    e = np.unique(np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1),
                  axis=0)
    t = cut.t if split else -cut.t
    low_end = np.where(t[e[:, 0]] <= t[e[:, 1]], e[:, 0], e[:, 1])
    order = np.argsort(-t[low_end], kind="stable")
    parent: dict[int, int] = {}

    def find(x: int) -> int:
        root = x
        while parent.get(root, root) != root:
            root = parent[root]
        while parent.get(x, x) != root:          # path halving
            parent[x], x = root, parent[x]
        return root

    group: dict[int, list[int]] = {}             # root -> the loops in its piece
    for i, loop in enumerate(loops):             # each line is one piece from the start
        r0 = find(int(loop[0]))
        for v in loop[1:]:
            parent[find(int(v))] = r0
        group[find(r0)] = group.pop(find(r0), []) + [i]
    joins = []
    for k in order:
        u, v = int(e[k, 0]), int(e[k, 1])
        pu, pv = find(u), find(v)
        if pu == pv:
            continue
        parent[pu] = pv
        gu, gv = group.pop(pu, []), group.pop(pv, [])
        if gu and gv:
            joins.append((gu, gv, int(low_end[k])))
            if len(joins) == len(loops) - 1:
                return joins
        group[pv] = gu + gv
    raise ValueError("the lines are not joined through the band")


def saddle(cut: LevelCut, band: Band, a: np.ndarray, b: np.ndarray, split: bool) -> int:
    """The band's vertex where the level sets join the two cycles a and b (see saddles)."""
    return saddles(cut, band, [a, b], split)[0][2]
