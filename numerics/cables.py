"""Cable edges (paper 4.5): the runs of consecutive cable edges along a course, and whether
each run rearranges its own loops (the schema's rule), for the reader, pattern and yarn-gen."""

from __future__ import annotations

import numpy as np

SIDE_TOP = 2


def cable_runs(mesh, cable: np.ndarray) -> list[list[tuple[int, int, int]]]:
    """Runs of consecutive cable edges along the course, left to right seen from the row
    below: lists of (edge, face below, its top slot holding the edge).

    mesh: the schema's mesh arrays (formats.mesh.KnitMesh); cable: (E,) bool. A run follows the
    top edges of one row's faces from left to right, across wale edges into the next face."""
    off, fe = mesh.face_offsets, mesh.face_edges
    sides = mesh.slot_sides()
    faces = mesh.slot_faces()
    top_slot = {}
    for s in np.flatnonzero((sides == SIDE_TOP) & cable[fe]):
        top_slot[int(fe[s])] = int(s)
    b_all, sizes = mesh.face_bottom_count, np.diff(off)

    def right_of(slot: int) -> int | None:
        f = int(faces[slot])
        if slot > off[f] + b_all[f] + 1:
            return slot - 1
        wale_e = fe[off[f] + b_all[f]]
        other = [g for g in mesh.edge_faces[wale_e] if g >= 0 and g != f]
        if not other:
            return None
        g = int(other[0])
        t_g = sizes[g] - 2 - b_all[g]
        return int(off[g] + sizes[g] - 2) if t_g > 0 else None

    nxt = {}
    for e, s in top_slot.items():
        r = right_of(s)
        if r is not None and int(fe[r]) in top_slot:
            nxt[e] = int(fe[r])
    has_left = set(nxt.values())
    runs = []
    for e in sorted(top_slot):
        if e in has_left:
            continue
        run, cur, seen = [], e, set()
        while cur is not None and cur not in seen:
            seen.add(cur)
            run.append((cur, int(faces[top_slot[cur]]), top_slot[cur]))
            cur = nxt.get(cur)
        runs.append(run)
    return runs


def broken_runs(mesh, cable: np.ndarray, shift: np.ndarray) -> list[tuple[list[int], int]]:
    """(edges of the run, the first edge at fault) for every cable run whose shifts do not
    rearrange its own loops: loop i goes to i + shift[e_i], which must stay in the run and reach
    every place once."""
    out = []
    for run in cable_runs(mesh, cable):
        edges = [e for e, _, _ in run]
        dest = [i + int(shift[e]) for i, e in enumerate(edges)]
        bad = [e for e, d in zip(edges, dest) if not 0 <= d < len(edges)]
        if not bad and sorted(dest) != list(range(len(edges))):
            seen, bad = set(), []
            for e, d in zip(edges, dest):
                if d in seen:
                    bad.append(e)
                seen.add(d)
        if bad:
            out.append((edges, bad[0]))
    return out
