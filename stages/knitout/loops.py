"""The loops of a stitch mesh, as a knitting machine must make them: one loop per course edge
that a face makes (its top edges), each pulled through the loops of its face's bottom edges,
knit or purl by the face's stitch type; rows ordered left to right seen from the front with the
wale direction up (formats/SCHEMA.md, canonical face order). L loops, F faces, R rows."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stitchmesh.errors import FacesError
from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.formats.schema import EDGE_COURSE, FLAG_CABLE, FLAG_MISMATCH

KNIT, PURL, NO_PULL = 1, -1, 0     # pull direction seen from the fabric's front side

# stitch type -> plan: one letter per top loop, left to right ('k' knitted through the loops
# below, 'p' purled, 'y' a yarn-over pulled through none), or a border plan; (bottom, top)
# course edges the plan is for. A type missing here has no machine plan: refused naming the face
PLANS = {"k": "k", "p": "p", "cast-on": "cast-on", "bind-off": "bind-off",
         "d12k": "k", "d21k": "k", "d12p": "p", "d21p": "p", "yk": "yk", "ky": "ky"}
SHAPES = {"d12k": (2, 1), "d21k": (2, 1), "d12p": (2, 1), "d21p": (2, 1), "yk": (1, 2),
          "ky": (1, 2)}
STACKS = {"d12k": (0, 1), "d21k": (1, 0), "d12p": (0, 1), "d21p": (1, 0)}
for _stack, _order in (("12", (0, 1)), ("21", (1, 0))):     # a decrease and a yarn-over in one
    for _actions in ("yk", "ky", "yp", "py"):                # face (decreases-with-yo.toml)
        PLANS[f"d{_stack}{_actions}"] = _actions
        SHAPES[f"d{_stack}{_actions}"] = (2, 2)
        STACKS[f"d{_stack}{_actions}"] = _order


class KnitoutError(FacesError):
    """A stitch mesh has faces, rows or a shape this stage has no machine plan for; ``faces``:
    the faces at fault. A message that starts by naming its element does not repeat it."""

    def __str__(self) -> str:
        element = None if self.element and self.message.startswith(self.element) else self.element
        where = ": ".join(str(p) for p in (self.path, element) if p)
        text = f"{where}: {self.message}" if where else self.message
        return text + (f"\n  fix: {self.fix}" if self.fix else "")


@dataclass
class LoopModel:
    """Our knit graph of a stitch mesh.

    rows: R arrays of face ids, each ordered left to right (a tube's ring from any face);
    row_closed: (R,) bool, True for a ring; row_plan: R plan names ('cast-on', 'knit',
    'bind-off'); loop_face: (L,) int64 the face that makes the loop; loop_edge: (L,) int64 its
    course edge (-1: the bind-off loop of a face without top edges, a crown's triangle);
    loop_row: (L,) int32; row_loops: R arrays of the loops each row makes, left to
    right; row_heads: R arrays of the loops each row works (its faces' bottom edges), left to
    right; loop_parents: L lists of the loops it is pulled through, the front of the stack first
    (the catalog's stacking order: the first lies in front, seen from the side the new loop is
    pulled to);
    loop_pull: (L,) int8 KNIT, PURL or NO_PULL (cast-on loops, yarn-overs), seen from the
    fabric's front.
    """

    rows: list[np.ndarray]
    row_closed: np.ndarray
    row_plan: list[str]
    loop_face: np.ndarray
    loop_edge: np.ndarray
    loop_row: np.ndarray
    row_loops: list[np.ndarray]
    row_heads: list[np.ndarray]
    loop_parents: list[list[int]] = field(default_factory=list)
    loop_pull: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))

    @property
    def n_loops(self) -> int:
        return len(self.loop_face)


def face_type(mesh: KnitMesh, f: int) -> str:
    """The stitch type name of face ``f``."""
    return str(mesh.stitch_type_names[int(mesh.face_stitch_type[f])])


def _refuse_types(mesh: KnitMesh) -> None:
    """KnitoutError naming the first face whose stitch type has no machine plan."""
    names = [str(n) for n in mesh.stitch_type_names]
    for f in range(mesh.n_faces):
        name = names[int(mesh.face_stitch_type[f])]
        if name not in PLANS:
            raise KnitoutError(f"face {f} has stitch type '{name}', which has no machine plan "
                               f"(planned: {', '.join(sorted(PLANS))})", element=f"face {f}",
                               faces=[f], fix="change the face's stitch type in the pattern "
                                              "stage to one with a plan")
    b, t = mesh.face_bottom_count, mesh.face_top_count()
    for f in range(mesh.n_faces):
        name = names[int(mesh.face_stitch_type[f])]
        want = SHAPES.get(name, (1, 1))
        if name == "cast-on":
            ok = t[f] >= 1
        elif name == "bind-off":             # a row-end triangle (a crown) binds off too
            ok = (b[f], t[f]) in ((1, 1), (1, 0))
        else:
            ok = (b[f], t[f]) == want
        if not ok:
            raise KnitoutError(f"face {f} of stitch type '{name}' has {b[f]} bottom and {t[f]} "
                               "top course edges, a shape with no machine plan",
                               element=f"face {f}", faces=[f])


def _row_order(mesh: KnitMesh, faces: np.ndarray, row: int) -> tuple[np.ndarray, bool]:
    """The faces of one row left to right and whether they close into a ring; a row in
    several pieces is refused."""
    off, b = mesh.face_offsets, mesh.face_bottom_count
    right = {}
    has_left = set()
    for f in faces:
        e = mesh.face_edges[off[f] + b[f]]
        g = mesh.edge_faces[e, 1] if mesh.edge_faces[e, 0] == f else mesh.edge_faces[e, 0]
        if g >= 0:
            right[int(f)] = int(g)
            has_left.add(int(g))
    starts = [int(f) for f in faces if int(f) not in has_left]
    closed = not starts
    start = int(faces.min()) if closed else starts[0]
    order, f = [start], right.get(start)
    while f is not None and f != start and len(order) <= len(faces):
        order.append(f)
        f = right.get(f)
    if len(starts) > 1 or len(order) != len(faces):
        raise KnitoutError(f"row {row} is in {max(len(starts), 2)} separate pieces: splits "
                           "(sleeves, fingers) are not scheduled yet", element=f"row {row}",
                           faces=[int(x) for x in faces])
    return np.asarray(order, dtype=np.int64), closed


def _course_slots(mesh: KnitMesh, f: int) -> tuple[list[int], list[int]]:
    """(bottom edges left to right, top edges left to right) of face ``f``."""
    o, b = int(mesh.face_offsets[f]), int(mesh.face_bottom_count[f])
    n = int(mesh.face_offsets[f + 1]) - o
    bottom = [int(e) for e in mesh.face_edges[o:o + b]]
    top = [int(e) for e in mesh.face_edges[o + b + 1:o + n - 1]][::-1]
    return bottom, top


def _refuse_mismatch(mesh: KnitMesh) -> None:
    """KnitoutError naming the faces of the first course edge where wale directions meet."""
    bad = np.flatnonzero((mesh.edge_flags & FLAG_MISMATCH) & (mesh.edge_label == EDGE_COURSE))
    if len(bad):
        e = int(bad[0])
        faces = [int(x) for x in mesh.edge_faces[e] if x >= 0]
        raise KnitoutError(f"course edge {e} is where two wale directions meet (faces "
                           f"{faces[0]} and {faces[-1]}): rows knitted towards each other have "
                           "no machine plan", element=f"edge {e}", faces=faces)


def _refuse_cables(mesh: KnitMesh) -> None:
    """KnitoutError naming the faces of the first cable edge (cables have no plan yet)."""
    bad = np.flatnonzero(mesh.edge_flags & FLAG_CABLE)
    if len(bad):
        e = int(bad[0])
        faces = [int(x) for x in mesh.edge_faces[e] if x >= 0]
        raise KnitoutError(f"course edge {e} is a cable edge (faces {faces}): cables have no "
                           "machine plan yet", element=f"edge {e}", faces=faces)


def _row_plans(mesh: KnitMesh, rows: list[np.ndarray]) -> list[str]:
    """'cast-on' for row 0, 'bind-off' for the last row, 'knit' between; a border type
    elsewhere, or a first (last) row not all cast-on (bind-off), is refused naming the row."""
    plans = []
    for r, faces in enumerate(rows):
        kinds = {PLANS[face_type(mesh, f)] for f in faces}
        kinds = {k if k in ("cast-on", "bind-off") else "knit" for k in kinds}
        want = "cast-on" if r == 0 else "bind-off" if r == len(rows) - 1 else None
        if want is not None and kinds != {want}:
            raise KnitoutError(f"row {r} mixes {sorted(kinds)}: only a first row all cast-on "
                               "and a last row all bind-off are scheduled", element=f"row {r}",
                               faces=[int(f) for f in faces])
        if want is None and kinds & {"cast-on", "bind-off"}:
            raise KnitoutError(f"row {r} holds cast-on or bind-off faces inside the piece (a "
                               "split or a shaped edge): not scheduled yet", element=f"row {r}",
                               faces=[int(f) for f in faces])
        plans.append(want or "knit")
    return plans


def loop_model(mesh: KnitMesh) -> LoopModel:
    """Our knit graph of ``mesh`` (a stitch mesh of a flat piece or a tube): its loops, which
    loops each is pulled through and which way. Refuses (KnitoutError) a face type or shape
    with no plan, cable edges, mismatched wale directions, a row in pieces, rows mixing flat and closed, and
    rows that work loops of rows other than the one below them (short rows)."""
    if not mesh.is_stitch_mesh:
        raise KnitoutError("not a stitch mesh (no face_stitch_type)", element="/mesh")
    _refuse_types(mesh)
    _refuse_mismatch(mesh)
    _refuse_cables(mesh)
    rows, closed = [], []
    for r in range(mesh.n_rows()):
        order, ring = _row_order(mesh, np.flatnonzero(mesh.face_row == r), r)
        rows.append(order)
        closed.append(ring)
    if len(set(closed)) > 1:
        r = closed.index(not closed[0])
        raise KnitoutError(f"row {r} is {'a ring' if closed[r] else 'open'} and row 0 is not: "
                           "pieces that are partly flat and partly tubes are not scheduled",
                           element=f"row {r}", faces=[int(f) for f in rows[r]])
    if len(rows) < 2:
        raise KnitoutError("a piece needs a cast-on row and a bind-off row", element="/mesh")
    plans = _row_plans(mesh, rows)
    return _loops(mesh, rows, np.asarray(closed, dtype=bool), plans)


def _loops(mesh: KnitMesh, rows: list[np.ndarray], closed: np.ndarray,
           plans: list[str]) -> LoopModel:
    """Number the loops row by row, left to right, and link each to the loops below it."""
    loop_of_edge: dict[int, int] = {}
    faces_out, edges_out, rows_out, row_loops, row_heads = [], [], [], [], []
    parents: list[list[int]] = []
    pulls: list[int] = []
    for r, faces in enumerate(rows):
        made, heads = [], []
        for f in faces:
            bottom, top = _course_slots(mesh, int(f))
            name = face_type(mesh, int(f))
            below = [] if plans[r] == "cast-on" else _heads(mesh, int(f), r, bottom,
                                                            loop_of_edge, rows_out)
            heads += below
            stack = STACKS.get(name, tuple(range(len(below))))
            plan = PLANS[name]
            for j, e in enumerate(top or ([-1] if plan == "bind-off" else [])):
                letter = plan[j] if plan not in ("cast-on", "bind-off") else plan
                if e >= 0:
                    loop_of_edge[e] = len(faces_out)
                made.append(len(faces_out))
                faces_out.append(int(f))
                edges_out.append(e)
                rows_out.append(r)
                parents.append([] if letter == "y" else [below[k] for k in stack])
                pulls.append(PURL if letter == "p" else NO_PULL if letter in ("cast-on", "y")
                             else KNIT)
        row_loops.append(np.asarray(made, dtype=np.int64))
        row_heads.append(np.asarray(heads, dtype=np.int64))
        if r and sorted(heads) != sorted(row_loops[r - 1].tolist()):
            raise KnitoutError(f"row {r} does not work each loop of row {r - 1} once (a split "
                               "or a short row): not scheduled yet", element=f"row {r}",
                               faces=[int(x) for x in faces])
    return LoopModel(rows, closed, plans, np.asarray(faces_out, np.int64),
                     np.asarray(edges_out, np.int64), np.asarray(rows_out, np.int32),
                     row_loops, row_heads, parents, np.asarray(pulls, np.int8))


def _heads(mesh: KnitMesh, f: int, r: int, bottom: list[int], loop_of_edge: dict[int, int],
           loop_row: list[int]) -> list[int]:
    """The loops face ``f`` of row ``r`` works: those of its bottom edges, made by row r-1."""
    out = []
    for e in bottom:
        if e not in loop_of_edge:
            raise KnitoutError(f"face {f} ({face_type(mesh, f)}) of row {r} works course edge "
                               f"{e}, which no earlier row makes (a border or a short row)",
                               element=f"face {f}", faces=[f])
        loop = loop_of_edge[e]
        if loop_row[loop] != r - 1:
            raise KnitoutError(f"face {f} of row {r} works a loop of row {loop_row[loop]}: "
                               "short rows are not scheduled yet", element=f"row {r}",
                               faces=[f])
        out.append(loop)
    return out
