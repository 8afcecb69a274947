"""Rows, wale directions and the automatic flips that avoid mismatched wale directions (4.4).

Each face's two wale edges split its course edges into two chains; choosing which chain is the
bottom fixes the face's wale direction. Along a row (faces joined by wale edges) the choice must
agree, so a row has one free bit; rows are flipped as whole rows. A course edge between two rows
is matched when it is the top of one face and the bottom of the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree

from stitchmesh.errors import ConfigError, LabelError
from stitchmesh.formats.schema import EDGE_COURSE, EDGE_WALE
from stitchmesh.numerics.topology import (EdgeTopology, ParityConflict, corner_faces, edge_slots,
                                          face_components,
                                          solve_parity)

# reasons recorded in the failure .vtu (cell array "reason")
REASON_WALE_COUNT = 1
REASON_BOTH_SIDES = 2
REASON_ROW_TWIST = 3
REASON_UNREACHED = 4
REASON_UNLABELLED = 5
REASON_ROW_ENDS = 6


@dataclass
class Direction:
    """left_slot: (F,) int64 global slot of each face's left wale edge; face_row: (F,) int32;
    bottom_count: (F,) int32; auto_flipped / user_flipped: row ids that were flipped."""

    left_slot: np.ndarray
    face_row: np.ndarray
    bottom_count: np.ndarray
    auto_flipped: list[int]
    user_flipped: list[int]
    mismatch_before_auto: int


def _fail(message: str, faces, reason: int, fix: str) -> None:
    faces = np.asarray(faces, dtype=np.int64)
    shown = ", ".join(str(f) for f in faces[:20]) + (" ..." if len(faces) > 20 else "")
    err = LabelError(f"{message}: {len(faces)} face(s): {shown}", faces=faces.tolist(), fix=fix,
                     element=f"face {faces[0]}" if len(faces) else None)
    err.reason = reason  # code for every listed face
    raise err


def wale_slots(offsets: np.ndarray, topo: EdgeTopology, edge_label: np.ndarray) -> np.ndarray:
    """(F, 2) int64 global slots of the two wale edges of each face, in slot order."""
    slot_face = corner_faces(offsets)
    is_wale = edge_label[topo.face_edges] == EDGE_WALE
    count = np.bincount(slot_face[is_wale], minlength=len(offsets) - 1)
    bad = np.flatnonzero(count != 2)
    if bad.size:
        _fail("faces do not have exactly two wale edges (found "
              + ", ".join(f"{count[f]} on face {f}" for f in bad[:5]) + ")", bad,
              REASON_WALE_COUNT,
              "remodel the mesh there so that each face lies in one row, or give other seeds "
              "(see the -error.vtu file in ParaView: colour by 'offending')")
    return np.flatnonzero(is_wale).reshape(-1, 2)


def _chains(offsets: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(C,) int8 chain of each slot: 0 between the first and second wale slot, 1 after the
    second (cyclically), -1 on wale slots."""
    slot_face = corner_faces(offsets)
    idx = np.arange(int(offsets[-1]))
    w0 = w[slot_face, 0]
    w1 = w[slot_face, 1]
    chain = np.where((idx > w0) & (idx < w1), 0, 1).astype(np.int8)
    chain[w.ravel()] = -1
    return chain


@dataclass(frozen=True)
class _Rows:
    """Rows of faces joined by interior wale edges (F faces, R rows).

    slot_face: (C,) int64 face of each slot; w: (F, 2) int64 each face's two wale slots; chain:
    (C,) int64 0/1 which of the two course chains a slot is on (-1 on wale slots); row_of: (F,)
    int64 row of each face; n_rows: R; rel: (F,) int8 each face's bit relative to its row (x_f =
    rel_f ^ s_row; x_f = 0: the bottom is chain 0, the left wale the first wale slot).
    """

    slot_face: np.ndarray
    w: np.ndarray
    chain: np.ndarray
    row_of: np.ndarray
    n_rows: int
    rel: np.ndarray


@dataclass(frozen=True)
class _Course:
    """The interior course edges as parity constraints between rows: edge k is matched iff
    s[ra[k]] ^ s[rb[k]] == q[k]. ra, rb: (K,) int64 rows of its two faces; q: (K,) int8;
    between: (K,) bool ra != rb."""

    ra: np.ndarray
    rb: np.ndarray
    q: np.ndarray
    between: np.ndarray

    def cost(self, s: np.ndarray) -> int:
        """Mismatched course edges with row bits s (R,)."""
        same = int(np.count_nonzero(~self.between & (self.q != 0)))
        return same + int(np.count_nonzero(self.between & ((s[self.ra] ^ s[self.rb]) != self.q)))


@dataclass(frozen=True)
class _RowTree:
    """The row pairs that share course edges and a maximum spanning tree over them (weighted by
    how strongly their edges agree). u_lo, u_hi: (U,) int64 the pairs (lo < hi); want: (lo, hi)
    -> the parity most of their edges ask for; tree: (R, R) symmetric sparse tree; n_comp,
    comp_of_row: (R,) int64 its connected components."""

    u_lo: np.ndarray
    u_hi: np.ndarray
    want: dict[tuple[int, int], int]
    tree: sp.spmatrix
    n_comp: int
    comp_of_row: np.ndarray


def _rows(offsets: np.ndarray, topo: EdgeTopology, edge_label: np.ndarray) -> _Rows:
    """Rows and each face's wale direction relative to its row; refuses a row that twists."""
    n_faces = len(offsets) - 1
    slot_face = corner_faces(offsets)
    w = wale_slots(offsets, topo, edge_label)
    chain = _chains(offsets, w)
    ef = topo.edge_faces
    # rows: faces joined by interior wale edges
    inner_wale = np.flatnonzero((edge_label == EDGE_WALE) & (ef[:, 1] >= 0))
    fa, fb = ef[inner_wale, 0], ef[inner_wale, 1]
    g = sp.coo_matrix((np.ones(len(fa)), (fa, fb)), shape=(n_faces, n_faces))
    n_rows, row_of = connected_components(g, directed=False)
    # position of each interior wale edge in faces a and b (0: first wale slot, 1: second)
    pos = np.zeros((len(topo.edges), 2), dtype=np.int8)
    for k in (0, 1):
        e = topo.face_edges[w[:, k]]
        faces = np.arange(n_faces)
        col = (ef[e, 1] == faces).astype(np.int64)
        pos[e, col] = k
    # x_f = 0: bottom is chain 0 (left wale is the first wale slot); constraint x_a ^ x_b = 1^pa^pb
    parity = (1 ^ pos[inner_wale, 0] ^ pos[inner_wale, 1]).astype(np.int8)
    try:
        rel = solve_parity(n_faces, fa, fb, parity)
    except ParityConflict as conflict:
        _fail("a row cannot be given one wale direction (its faces twist like a Moebius band)",
              np.flatnonzero(row_of == row_of[conflict.node]), REASON_ROW_TWIST,
              "remodel the row so that its faces meet wale edge to wale edge consistently")
    return _Rows(slot_face, w, chain, row_of, n_rows, rel)


def _hint_votes(rows: _Rows, bottom_hint: np.ndarray,
                n_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """(votes (R,) int64 hinted faces per row, state (R,) int8 the bit most of them ask for,
    -1 where none); refuses faces hinted on both chains."""
    chain, slot_face, row_of, rel, n_rows = (rows.chain, rows.slot_face, rows.row_of, rows.rel,
                                             rows.n_rows)
    # preferred x per face from the hints
    hint_chain = chain[bottom_hint & (chain >= 0)]
    hint_face = slot_face[bottom_hint & (chain >= 0)]
    has0 = np.bincount(hint_face[hint_chain == 0], minlength=n_faces) > 0
    has1 = np.bincount(hint_face[hint_chain == 1], minlength=n_faces) > 0
    both = np.flatnonzero(has0 & has1)
    if both.size:
        _fail("faces touch the row below on both sides of their wale edges", both,
              REASON_BOTH_SIDES, "remodel the mesh there or seed from another border")
    pref = np.where(has0, 0, np.where(has1, 1, -1))
    hinted = pref >= 0
    votes1 = np.bincount(row_of[hinted], weights=(pref[hinted] ^ rel[hinted]) == 1, minlength=n_rows)
    votes = np.bincount(row_of[hinted], minlength=n_rows)
    state = np.where(votes > 0, (2 * votes1 > votes).astype(np.int8), -1).astype(np.int8)
    return votes, state


def _course_constraints(topo: EdgeTopology, edge_label: np.ndarray, rows: _Rows) -> _Course:
    """Course edges between faces: matched iff s_R ^ s_S == q."""
    slot_face, chain, rel, row_of = rows.slot_face, rows.chain, rows.rel, rows.row_of
    inner_course = np.flatnonzero((edge_label == EDGE_COURSE) & (topo.edge_faces[:, 1] >= 0))
    slot_of_edge = edge_slots(topo)
    sa, sb = slot_of_edge[inner_course, 0], slot_of_edge[inner_course, 1]
    ra, rb = row_of[slot_face[sa]], row_of[slot_face[sb]]
    q = (1 ^ chain[sa] ^ rel[slot_face[sa]] ^ chain[sb] ^ rel[slot_face[sb]]).astype(np.int8)
    return _Course(ra, rb, q, ra != rb)


def _row_tree(course: _Course, n_rows: int) -> _RowTree:
    """Row pairs with their wanted parity and the spanning tree that propagates it."""
    # aggregate row pairs: weight of "want parity 1" minus "want parity 0"
    between = course.between
    pr, ps, pq = course.ra[between], course.rb[between], course.q[between]
    lo, hi = np.minimum(pr, ps), np.maximum(pr, ps)
    key = lo * n_rows + hi
    uk, inv = np.unique(key, return_inverse=True)
    signed = np.bincount(inv, weights=np.where(pq == 1, 1.0, -1.0), minlength=len(uk))
    u_lo, u_hi = uk // n_rows, uk % n_rows
    weight = np.abs(signed) + 1e-3  # keep zero-balance pairs in the tree
    tree = minimum_spanning_tree(sp.coo_matrix((-weight, (u_lo, u_hi)), shape=(n_rows, n_rows)))
    tree = tree + tree.T
    want = {(int(a), int(b)): int(s > 0) for a, b, s in zip(u_lo, u_hi, signed)}
    n_comp, comp_of_row = connected_components(tree, directed=False)
    return _RowTree(u_lo, u_hi, want, tree, n_comp, comp_of_row)


def _propagate(rt: _RowTree, s: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """(R,) int8 row bits: s where fixed (R,) bool, the others from their tree parent and the
    pair's wanted parity (a component with no fixed row starts from its first row at 0 unless
    it has a bit)."""
    s = s.copy()
    for c in range(rt.n_comp):
        rows = np.flatnonzero(rt.comp_of_row == c)
        anchors = rows[fixed[rows]]
        root = int(anchors[0]) if anchors.size else int(rows[0])
        if s[root] < 0:
            s[root] = 0
        visit, pred = breadth_first_order(rt.tree, root, directed=False, return_predecessors=True)
        for r in visit[1:]:
            if fixed[r]:
                continue
            p = pred[r]
            s[r] = s[p] ^ rt.want[(min(p, r), max(p, r))]
    return s


def _auto_flips(course: _Course, rt: _RowTree, initial: np.ndarray, first_level: np.ndarray,
                n_rows: int) -> tuple[np.ndarray, list[int]]:
    """(row bits (R,), rows flipped) after re-propagating from one anchor row per component
    (the earliest labelled) and greedy single-row flips, kept only if fewer course edges are
    mismatched than with ``initial`` (R,)."""
    # anchor one row per component (the earliest labelled), let every other row move
    anchor = np.zeros(n_rows, dtype=bool)
    for c in range(rt.n_comp):
        rows = np.flatnonzero(rt.comp_of_row == c)
        anchor[rows[np.argmin(first_level[rows])]] = True
    candidate = _propagate(rt, np.where(anchor, initial, -1).astype(np.int8), anchor)
    between = course.between
    candidate = _greedy_flips(candidate, course.ra[between], course.rb[between],
                              course.q[between], anchor)
    if course.cost(candidate) < course.cost(initial):
        return candidate, np.flatnonzero(candidate != initial).tolist()
    return initial, []


def _graph_levels(rt: _RowTree, votes: np.ndarray, n_rows: int) -> np.ndarray:
    """(R,) int64 breadth-first distance over the row graph from the hinted rows (from row 0
    if none is hinted); rows not reached come last."""
    fixed_first = votes > 0
    level = np.full(n_rows, -1, dtype=np.int64)
    adj = sp.coo_matrix((np.ones(len(rt.u_lo)), (rt.u_lo, rt.u_hi)),
                        shape=(n_rows, n_rows)).tocsr()
    adj = adj + adj.T
    frontier = np.flatnonzero(fixed_first) if fixed_first.any() else np.array([0])
    level[frontier] = 0
    d = 0
    while frontier.size:
        nxt = np.unique(adj[frontier].indices)
        nxt = nxt[level[nxt] < 0]
        d += 1
        level[nxt] = d
        frontier = nxt
    level[level < 0] = d + 1
    return level


def _row_numbers(topo: EdgeTopology, row_of: np.ndarray, first_level: np.ndarray,
                 n_faces: int, n_rows: int) -> tuple[np.ndarray, np.ndarray]:
    """(rank (R,) int64 old row id of each new one, new_id (R,) int64 new id of each old row)."""
    first_face = np.array([np.flatnonzero(row_of == r)[0] for r in range(n_rows)])
    # rows are numbered piece by piece (pieces in the order of their first face), each piece's
    # rows in knitting order, so a piece's rows are consecutive
    piece = face_components(topo, n_faces)
    piece_first = np.full(piece.max() + 1 if n_faces else 0, n_faces, dtype=np.int64)
    np.minimum.at(piece_first, piece, np.arange(n_faces))
    rank = np.lexsort((first_face, first_level, piece_first[piece[first_face]]))
    new_id = np.empty(n_rows, dtype=np.int64)
    new_id[rank] = np.arange(n_rows)
    return rank, new_id


def _user_flips(final: np.ndarray, flip_rows: list[int], rank: np.ndarray,
                n_rows: int) -> tuple[np.ndarray, list[int]]:
    """(row bits (R,) with the rows of flip_rows (new ids) flipped, those rows sorted);
    refuses a row id out of range."""
    user = sorted(set(flip_rows))
    bad = [r for r in user if r >= n_rows]
    if bad:
        raise ConfigError(f"flip_rows names row {bad[0]} but the mesh has {n_rows} rows",
                          element="key label.flip_rows", fix=f"use row ids 0..{n_rows - 1}")
    final = final.copy()
    old_of_new = rank
    for r in user:
        final[old_of_new[r]] ^= 1
    return final, user


def _left_slots(offsets: np.ndarray, rows: _Rows,
                final: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(left wale slot (F,) int64, bottom course edges (F,) int32) of every face with row bits
    final (R,)."""
    n_faces = len(offsets) - 1
    w = rows.w
    x = (rows.rel ^ final[rows.row_of]).astype(np.int64)
    faces = np.arange(n_faces)
    left_slot = w[faces, x]
    local_left = left_slot - offsets[:-1]
    sizes = np.diff(offsets)
    right_local = w[faces, 1 - x] - offsets[:-1]
    bottom_count = ((right_local - local_left - 1) % sizes).astype(np.int32)
    return left_slot, bottom_count


def orient_rows(offsets: np.ndarray, topo: EdgeTopology, edge_label: np.ndarray,
                bottom_hint: np.ndarray, face_level: np.ndarray | None, auto_flip: bool,
                flip_rows: list[int]) -> Direction:
    """Rows, per-face left wale slots and row flips.

    bottom_hint: (C,) bool slots known to be bottom edges (the front that reached the face, or
    the seed edges); face_level: (F,) labelling order used to number rows (None: row-graph
    order from hinted rows).
    """
    n_faces = len(offsets) - 1
    rows = _rows(offsets, topo, edge_label)
    n_rows, row_of = rows.n_rows, rows.row_of
    votes, state = _hint_votes(rows, bottom_hint, n_faces)
    course = _course_constraints(topo, edge_label, rows)
    rt = _row_tree(course, n_rows)
    # rows that no hint reached take their bit from the tree (file-given labels)
    first_level = (np.full(n_rows, np.iinfo(np.int64).max) if face_level is None else
                   np.array([face_level[row_of == r].min() for r in range(n_rows)]))
    initial = _propagate(rt, state, state >= 0)
    mismatch_initial = course.cost(initial)
    final, auto_flipped = initial, []
    if auto_flip and mismatch_initial > 0:
        final, auto_flipped = _auto_flips(course, rt, initial, first_level, n_rows)
    # number rows: by labelling level, or breadth-first over the row graph from hinted rows
    if face_level is None:
        first_level = _graph_levels(rt, votes, n_rows)
    rank, new_id = _row_numbers(topo, row_of, first_level, n_faces, n_rows)
    auto_flipped = sorted(int(new_id[r]) for r in auto_flipped)
    final, user = _user_flips(final, flip_rows, rank, n_rows)
    left_slot, bottom_count = _left_slots(offsets, rows, final)
    return Direction(left_slot, new_id[row_of].astype(np.int32), bottom_count, auto_flipped, user,
                     mismatch_initial)


def _greedy_flips(s: np.ndarray, ra: np.ndarray, rb: np.ndarray, q: np.ndarray,
                  anchor: np.ndarray, max_rounds: int = 100) -> np.ndarray:
    """Flip single rows while that lowers the number of mismatched course edges."""
    s = s.copy()
    n = len(s)
    for _ in range(max_rounds):
        bad = (s[ra] ^ s[rb]) != q
        gain = (np.bincount(ra, weights=np.where(bad, 1, -1), minlength=n)
                + np.bincount(rb, weights=np.where(bad, 1, -1), minlength=n))
        gain[anchor] = 0
        best = int(np.argmax(gain))
        if gain[best] <= 0:
            break
        s[best] ^= 1
    return s
