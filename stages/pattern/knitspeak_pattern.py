"""KnitSpeak to our pattern model, and our patterns back to KnitSpeak (patterns/README.md,
"KnitSpeak").

KnitSpeak lists a row's stitches in working order: a right-side (RS) row is worked right to
left as seen from the front, a wrong-side (WS) row left to right with each stitch's wrong-side
meaning (a knit worked from the back is a purl seen from the front). Our patterns list faces
left to right as seen from the front, bottom row first. So each stitch is first given its
face as seen from the side it is worked on (``Face``, "worked side"), the faces of a row are
laid out left to right from that side, and a WS row is then mirrored: faces in the other
order, knit and purl swapped, stacking orders and cable moves mirrored.

A stitch that makes a loop from nothing (yo, m1l, m1r: no loop below) has no face of its own
in a stitch mesh: it joins the stitch worked just before it (or, when that one cannot take it,
the one after), so ``k1, yo`` is one face with one loop below and two above (``yk`` seen from
the front). A pattern is one repeat wide: the rows are worked out over several repeats and
one period is cut out (``repeats = 0``), or the whole rows are kept with their edge stitches
and ``repeats`` copies of each ``*...*`` (``repeats >= 1``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace

from stitchmesh.catalog import Catalog
from stitchmesh.stages.pattern.knitspeak import (Fill, Group, KnitSpeakError, Repeat, Row,
                                                 Stitch, parse_knitspeak, stitch_counts)
from stitchmesh.stages.pattern.textformat import MAX_ROW_STITCHES, Pattern, check_cables
from stitchmesh.stages.pattern.textformat import Stitch as PatternStitch

MAX_REPEATS = 64            # repeats = N: copies of each *...* kept with the edge stitches
MIN_PERIODS = 3             # a cut-out period has a copy on both sides (repeats = 0)
MAX_UNROLL = 16             # passes through the rows when a repeat drifts along
_SEARCH = 256               # row widths tried when sizing the rows


@dataclass(frozen=True)
class Face:
    """One face as seen from the side it is worked on, left to right.

    bottom: loops taken from below; actions: one per loop made ("k", "p", "y", "k_1" for a
    twisted knit); stack: a decrease's stacking order of its loops below; shift, order: the
    cable mark on the course edge below (the loop moves shift stitches, in front if order is
    +1); special: a catalog name used as it is ("s"); group: the cable it belongs to (never cut
    by a repeat); line, column, source: where the KnitSpeak stitch was written, and its name."""

    bottom: int
    actions: tuple[str, ...] = ()
    stack: tuple[int, ...] = ()
    shift: int = 0
    order: int = 0
    special: str = ""
    group: int = 0
    line: int = 0
    column: int = 0
    source: str = ""

    @property
    def top(self) -> int:
        return 1 if self.stack or self.special else len(self.actions)   # (specials are 1-1)

    def type_name(self) -> str:
        """The catalog name of the face's stitch type."""
        if self.special:
            return self.special
        if self.stack:
            return "d" + "".join(map(str, self.stack)) + self.actions[0]
        return "".join(self.actions)

    def key(self) -> tuple:
        """What makes two faces the same stitch (where they were written aside)."""
        return (self.type_name(), self.bottom, self.shift, self.order)

    def takes_loop(self) -> bool:
        """Whether a made loop (yo, m1) can join this face."""
        return (self.bottom == 1 and not self.stack and not self.special and not self.shift
                and len(self.actions) < 3)

    def mirrored(self) -> "Face":
        """The same face seen from the other side (a wrong-side row seen from the front)."""
        return replace(self, actions=tuple(_other_side(a) for a in reversed(self.actions)),
                       stack=tuple(self.bottom + 1 - i for i in self.stack),
                       shift=-self.shift, order=-self.order)


def _other_side(action: str) -> str:
    """k <-> p. A twist keeps its sign: legs crossed left over right seen from the front are
    crossed left over right seen from the back too (the front leg moves right and behind)."""
    letter, _, twist = action.partition("_")
    letter = {"k": "p", "p": "k"}.get(letter, letter)
    return f"{letter}_{twist}" if twist else letter


# --- the meaning of each stitch ------------------------------------------------------------
# one-face stitches as seen from the side worked: bottom, actions (left to right), stack
_FACES: dict[str, tuple[int, tuple[str, ...], tuple[int, ...]]] = {
    "k": (1, ("k",), ()), "p": (1, ("p",), ()),
    "k1 tbl": (1, ("k_1",), ()), "k tbl": (1, ("k_1",), ()),
    "p1 tbl": (1, ("p_1",), ()), "p tbl": (1, ("p_1",), ()),
    "kfb": (1, ("p", "k"), ()),                 # the bar (purl-like) left of the knit
    "pfb": (1, ("k", "p"), ()),                 # our reading: the bar (knit-like) left of it
    "ctr dbl inc": (1, ("k", "k", "k"), ()),    # three knits from one stitch
    "1-to-3 inc": (1, ("k", "y", "k"), ()),     # (k1, yo, k1) in one stitch
    "k2tog": (2, ("k",), (1, 2)), "ssk": (2, ("k",), (2, 1)),
    "k3tog": (3, ("k",), (1, 2, 3)), "sssk": (3, ("k",), (3, 2, 1)),
    "sk2p": (3, ("k",), (3, 1, 2)), "sl1-k2tog-psso": (3, ("k",), (3, 1, 2)),
    "cdd": (3, ("k",), (2, 1, 3)), "s2kp": (3, ("k",), (2, 1, 3)),
    "sl2-k1-p2sso": (3, ("k",), (2, 1, 3)),
    "p2tog": (2, ("p",), (2, 1)), "ssp": (2, ("p",), (1, 2)),
    "p3tog": (3, ("p",), (3, 2, 1)), "sssp": (3, ("p",), (1, 2, 3)),
    "cddp": (3, ("p",), (2, 3, 1)),
}
# loops made from nothing, joined to a neighbouring face
_MADE = {"yo": "y", "m1l": "k_-1", "m1": "k_-1", "m1r": "k_1", "m1lp": "p_-1", "m1rp": "p_1",
         "incl": "k", "incr": "k", "inclp": "p", "incrp": "p"}
# slipped stitches: the catalog's s has the yarn behind it seen from the front, so it is a slip
# with the yarn at the back on a RS row and with the yarn in front on a WS row
_SLIPS = {"sl1": None, "sl 1": None, "sl1 wyib": "RS", "sl 1 wyib": "RS", "sl1 wyif": "WS",
          "sl 1 wyif": "WS"}
_CABLE = re.compile(r"(\d)/(\d) (RC|LC|RPC|LPC|RT|LT|RPT|LPT)")
CABLE_KINDS = ("RC", "LC", "RPC", "LPC")


def cable_faces(a: int, b: int, kind: str, group: int = 0) -> list[Face]:
    """The faces of an A/B cable, left to right seen from the side worked. A stitches are
    held (behind for a right cross, in front for a left one) while B are worked, then the A:
    the B loops (on the left) move A stitches right and the A loops move B stitches left. A
    purl cross purls the stitches that pass behind. Twists (RT, LT) are 1/1-style crosses and
    are modelled as the cables."""
    kind = {"RT": "RC", "LT": "LC", "RPT": "RPC", "LPT": "LPC"}.get(kind, kind)
    n, right = a + b, kind in ("RC", "RPC")
    out = []
    for x in range(n):
        moves_right = x < b                       # a loop of the B group
        in_front = moves_right == right
        if kind == "RPC":
            action = "p" if x < a else "k"        # the A group lands on the left, purled
        elif kind == "LPC":
            action = "p" if x >= a else "k"       # the B group lands on the right, purled
        else:
            action = "k"
        out.append(Face(1, (action,), shift=a if moves_right else -b, order=1 if in_front else -1,
                        group=group))
    return out


def stitch_meaning(name: str, side: str, group: int) -> list[Face] | str | None:
    """A stitch's faces seen from the side it is worked on (left to right), or the action of a
    loop it makes from nothing (yo: "y"), or None where our catalog has no face for it."""
    if name in _FACES:
        bottom, actions, stack = _FACES[name]
        return [Face(bottom, actions, stack)]
    if name in _MADE:
        return _MADE[name]
    if name in _SLIPS:
        wanted = _SLIPS[name]
        return [Face(1, special="s")] if wanted in (None, side) else None
    m = _CABLE.fullmatch(name.upper())
    if m:
        return cable_faces(int(m.group(1)), int(m.group(2)), m.group(3), group)
    return None


# --- sizing the rows ----------------------------------------------------------------------
def _counts(items: tuple) -> tuple[int, int]:
    """(in, out) of items without variable repeats."""
    taken = made = 0
    for it in items:
        if isinstance(it, Stitch):
            a, b = stitch_counts(it.name)
            taken, made = taken + a * it.count, made + b * it.count
        elif isinstance(it, Group):
            a, b = _counts(it.items)
            taken, made = taken + a * it.times, made + b * it.times
    return taken, made


def _unit(row: Row, path: str) -> tuple[object | None, int, int, int, int]:
    """(the variable repeat or fill of a row or None, its (in, out) per repeat, the (in, out)
    of the rest of the row). A variable repeat inside a bracket is refused."""
    variable, fixed_in, fixed_out = None, 0, 0
    for k, it in enumerate(row.items):
        if isinstance(it, (Repeat, Fill)):
            variable = it
            after = _counts(row.items[k + 1:])[0]
            wanted = it.to_last or 0
            if after != wanted:
                _fail(f"the repeat runs to {'the end' if not it.to_last else f'the last {wanted} sts'}"
                      f" but {after} stitch{'es' if after != 1 else ''} follow it", path,
                      it.line, it.column, "make 'to last N sts' agree with what follows")
            continue
        if isinstance(it, Group) and _has_variable(it.items):
            _fail("a '*' repeat or Knit/Purl fill inside a bracket cannot be sized", path,
                  it.line, it.column, "take the repeat out of the bracket")
        a, b = _counts((it,))
        fixed_in, fixed_out = fixed_in + a, fixed_out + b
    if isinstance(variable, Repeat):
        if _has_variable(variable.items):
            _fail("a repeat inside a '*' repeat cannot be sized", path, variable.line,
                  variable.column, "give the inner one a count")
        u_in, u_out = _counts(variable.items)
        if u_in == 0:
            _fail("a '*' repeat that takes no stitches never ends", path, variable.line,
                  variable.column, "put a stitch that takes a loop in it")
    elif isinstance(variable, Fill):
        u_in = u_out = 1
    else:
        u_in = u_out = 0
    return variable, u_in, u_out, fixed_in, fixed_out


def _has_variable(items: tuple) -> bool:
    return any(isinstance(it, (Repeat, Fill)) or (isinstance(it, Group)
                                                   and _has_variable(it.items)) for it in items)


def _fail(message: str, path: str, line: int, column: int, fix: str) -> None:
    raise KnitSpeakError(message, path=path, element=f"line {line}, column {column}", fix=fix)


def _tokens(items: tuple, reps: int, out: list) -> None:
    """The single stitches of a row in working order: (name, line, column)."""
    for it in items:
        if isinstance(it, Stitch):
            out.extend([(it.name, it.line, it.column)] * it.count)
        elif isinstance(it, Group):
            for _ in range(it.times):
                _tokens(it.items, reps, out)
        elif isinstance(it, Repeat):
            for _ in range(reps):
                _tokens(it.items, reps, out)
        elif isinstance(it, Fill):
            out.extend([(it.name, it.line, it.column)] * reps)


# --- rows of faces ------------------------------------------------------------------------
def row_faces(row: Row, reps: int, side: str, path: str,
              catalog: Catalog | None = None) -> list[Face]:
    """The faces of one row seen from the front, left to right (a yo joined to its
    neighbour), with the row's variable repeat done ``reps`` times; with a catalog, a made
    loop joins only where the face it makes is a stitch type of the catalog."""
    tokens: list = []
    _tokens(row.items, reps, tokens)
    if len(tokens) > MAX_ROW_STITCHES:
        _fail(f"the row has more than {MAX_ROW_STITCHES} stitches", path, row.line, 1,
              "write fewer repeats")
    working: list[Face] = []          # faces in working order
    runs: list[list] = [[]]           # runs[i]: the loops made from nothing just before face i
    group = 0
    for name, line, column in tokens:
        group += 1
        meaning = stitch_meaning(name, side, group)
        if meaning is None or name in ("co", "bo", "bindoff"):
            _check_stitches(row, side, path)          # refuses it, naming the stitch
        if isinstance(meaning, str):
            runs[-1].append((meaning, name, line, column))
            continue
        faces = [replace(f, line=line, column=column, source=name) for f in meaning]
        for f in reversed(faces):     # working order: the rightmost (seen from that side) first
            working.append(f)
            runs.append([])
    working = _join_made_loops(working, runs, path, side, catalog)
    seen = list(reversed(working))    # left to right seen from the side worked
    if side == "WS":
        seen = [f.mirrored() for f in reversed(seen)]
    return seen


def _room(face: Face) -> int:
    """How many made loops a face can still take (a face has at most three loops above)."""
    return 3 - len(face.actions) if face.takes_loop() else 0


def _cost(loops: int) -> int:
    """How much a face making ``loops`` loops is avoided: one loop 0, two 1, three 4."""
    return (loops - 1) ** 2


def _join_made_loops(working: list[Face], runs: list[list], path: str, side: str = "RS",
                     catalog: Catalog | None = None) -> list[Face]:
    """Each loop made from nothing (yo, m1l) joins one of the two faces worked beside it.

    working: faces in working order; runs[i]: the made loops between face i - 1 and face i
    (runs[0] before the first, runs[-1] after the last). The loops of a run go, in order, the
    first ones to the face before and the rest to the face after; over the row the split
    makes as few faces with three loops (then two) as it can, and on a tie more loops join
    the stitch worked before them. Dynamic programming along the row, exact; a run no split
    can place is refused with its first loop's line and column."""
    n = len(working)
    if not any(runs):
        return working
    if n == 0:
        _, name, line, column = runs[0][0]
        _fail(f"'{name}' has no stitch beside it to join", path, line, column,
              "put a k or p beside it")
    rooms = [_room(f) for f in working]
    base = [len(f.actions) for f in working]
    m = [len(r) for r in runs]
    known: dict[str, bool] = {}

    def joined(i: int, s_in: int, x: int) -> Face:
        """Face i with the last s_in loops of the run before it and the first x after it."""
        f = working[i]
        after, before = runs[i + 1][:x], runs[i][len(runs[i]) - s_in:]
        return replace(f, actions=(*(a[0] for a in reversed(after)), *f.actions,
                                   *(b[0] for b in reversed(before))))

    def allowed(i: int, s_in: int, x: int) -> bool:
        if catalog is None or not (s_in or x):
            return True
        face = joined(i, s_in, x)
        name = (face.mirrored() if side == "WS" else face).type_name()
        if name not in known:
            known[name] = catalog.find(name) is not None
        return known[name]
    inf = (1 << 60, 0)
    # best[i][s]: (cost, loops joined forward) of faces before i, with s loops of run i given
    # to face i; choice[i][s]: the x (loops of run i given to face i - 1) that reached it
    best: list[dict[int, tuple[int, int]]] = [{m[0]: (0, m[0])}] if m[0] <= rooms[0] else [{}]
    choice: list[dict[int, int]] = [{}]
    for i in range(n):
        nxt: dict[int, tuple[int, int]] = {}
        how: dict[int, int] = {}
        last = i == n - 1
        for s_in, (cost, forward) in best[i].items():
            for x in ([m[i + 1]] if last else range(m[i + 1], -1, -1)):
                if s_in + x > rooms[i] or not allowed(i, s_in, x):
                    continue
                given = 0 if last else m[i + 1] - x
                if not last and given > rooms[i + 1]:
                    continue
                c = (cost + _cost(base[i] + s_in + x), forward + given)
                if c < nxt.get(given, inf):
                    nxt[given], how[given] = c, (s_in, x)
        best.append(nxt)
        choice.append(how)
        if not nxt:
            run = next((r for r in runs[:i + 2][::-1] if r), runs[i + 1] or runs[i])
            _, name, line, column = run[0]
            _fail(f"'{name}' cannot join a stitch beside it (a face needs a loop below): its "
                  "neighbours are decreases or cables, already make three loops, or would make "
                  "a face our catalog has no stitch type for", path, line, column,
                  "put a k or p beside it")
    # walk back: face i gets s_i loops before it and x_{i+1} after it
    given = min(best[n], key=best[n].get)
    out = list(working)
    for i in range(n - 1, -1, -1):
        s_in, x = choice[i + 1][given]
        # made after face i in working order: on its left (the last made leftmost); made
        # before it: on its right
        out[i] = joined(i, s_in, x)
        given = s_in
    return out


def _sides(rows: list[Row], path: str) -> dict[int, str]:
    """Row number -> "RS" or "WS": as stated, rounds RS, else alternating from a stated row
    (odd rows RS when none is stated)."""
    stated = [(n, r.side) for r in rows for n in r.numbers if r.side and r.kind == "row"]
    odd_rs = True
    if stated:
        n, side = stated[0]
        odd_rs = (n % 2 == 1) == (side == "RS")
    out = {}
    for r in rows:
        for n in r.numbers:
            if r.kind == "round":
                if r.side == "WS":
                    _fail("a round is worked on the right side", path, r.line, 1,
                          "drop (WS), or write it as a row")
                out[n] = "RS"
            else:
                out[n] = r.side or ("RS" if (n % 2 == 1) == odd_rs else "WS")
    return out


def _is_border(row: Row) -> bool:
    """A row of cast-on or bind-off stitches only (made by the garment's borders)."""
    tokens: list = []
    _tokens(row.items, 1, tokens)
    return bool(tokens) and all(t[0] in ("co", "bo", "bindoff") for t in tokens)


def ordered_rows(statements: list[Row], path: str) -> list[tuple[int, Row]]:
    """(number, statement) of every pattern row, in order; a row given twice, a gap in the
    numbers, or rows mixed with rounds are refused."""
    by_number: dict[int, Row] = {}
    for r in statements:
        if _is_border(r):
            continue
        for n in r.numbers:
            if n in by_number:
                _fail(f"{r.kind} {n} is given twice (first on line {by_number[n].line})", path,
                      r.line, 1, "give each row once")
            by_number[n] = r
    if not by_number:
        raise KnitSpeakError("no pattern rows (only cast-on or bind-off)", path=path,
                             fix="write Row 1: ...")
    kinds = {r.kind for r in by_number.values()}
    if len(kinds) > 1:
        first = min(by_number.values(), key=lambda r: r.line)
        _fail("rows and rounds are mixed", path, first.line, 1,
              "write all rows, or all rounds")
    numbers = sorted(by_number)
    for a, b in zip(numbers, numbers[1:]):
        if b != a + 1:
            _fail(f"{by_number[b].kind} {a + 1} is not given", path, by_number[b].line, 1,
                  f"write {by_number[b].kind} {a + 1}")
    return [(n, by_number[n]) for n in numbers]


def _size(rows: list[tuple[int, Row]], units: list, first_width: int, sides: dict, path: str,
          catalog: Catalog | None = None):
    """The rows' faces (front view) for a first row ``first_width`` stitches wide, and the
    repeats of each row's variable part; KnitSpeakError when they do not fit."""
    width, out, reps_used = first_width, [], []
    for (n, row), (variable, u_in, _, f_in, _) in zip(rows, units):
        if variable is None:
            reps = 0
            if f_in != width:
                _fail(f"{row.kind} {n} takes {f_in} stitches, but the {row.kind} below gives "
                      f"{width}", path, row.line, 1, "make the stitch counts agree")
        else:
            rest = width - f_in
            if rest < 0 or rest % u_in:
                _fail(f"{row.kind} {n}'s repeat of {u_in} stitches does not fit the {rest} "
                      f"stitches left of the {width} the {row.kind} below gives", path,
                      variable.line, variable.column, "make the stitch counts agree")
            reps = rest // u_in
        faces = row_faces(row, reps, sides[n], path, catalog)
        out.append(faces)
        reps_used.append(reps if isinstance(variable, Repeat) else None)
        width = sum(f.top for f in faces)
    return out, reps_used


def _boundaries(faces: list[Face]) -> tuple[list[int], set[int]]:
    """(the bottom position where each face starts, the positions a repeat may be cut at)."""
    starts, cuts, pos = [], set(), 0
    for i, f in enumerate(faces):
        starts.append(pos)
        if not (f.group and i and faces[i - 1].group == f.group):
            cuts.add(pos)
        pos += f.bottom
    cuts.add(pos)
    return starts, cuts


def _period(faces: list[Face], start: int, width: int) -> list[Face] | None:
    """The faces of a row whose bottoms lie in [start, start + width), if the row is periodic
    there (the same faces one period on each side) and may be cut at both ends."""
    starts, cuts = _boundaries(faces)
    total = starts[-1] + faces[-1].bottom if faces else 0
    if start - width < 0 or start + 2 * width > total or start not in cuts:
        return None

    def window(a: int) -> list[Face] | None:
        if a not in cuts or a + width not in cuts:
            return None
        return [f for s, f in zip(starts, faces) if a <= s < a + width]

    here, before, after = window(start), window(start - width), window(start + width)
    if here is None or before is None or after is None:
        return None
    keys = [f.key() for f in here]
    if [f.key() for f in before] != keys or [f.key() for f in after] != keys:
        return None
    return here


def _cut_period(rows_faces: list[list[Face]], period: int, phase: int) -> list[list[Face]] | None:
    """One period of every row, starting from a cut of the first row (those at ``phase``
    modulo the period first, nearest the middle first), or None. Where a pass through the
    rows ends shifted along (the columns of a lace drift by a stitch each time its rows are
    worked), the rows are worked again until the shift comes round to a whole period (at most
    MAX_UNROLL times): the pattern is then that many times as tall."""
    starts, cuts = _boundaries(rows_faces[0])
    total = sum(f.bottom for f in rows_faces[0])
    middle = total // 2 - period // 2
    order = sorted(cuts, key=lambda c: ((c - phase) % period != 0, abs(c - middle)))
    for first in order:
        start, width, out = first, period, []
        for _ in range(MAX_UNROLL):
            for faces in rows_faces:
                # the rows of a later pass lie at the same places (every row is periodic)
                start = start % width + width * ((sum(f.bottom for f in faces) // width) // 2)
                piece = _period(faces, start, width)
                if piece is None:
                    break
                out.append(piece)
                i = next(k for k, f in enumerate(faces) if f is piece[0])
                start = sum(f.top for f in faces[:i])
                width = sum(f.top for f in piece)
            else:
                if width != period:
                    break
                if (start - first) % period == 0:
                    return out
                continue
            break
    return None


def knitspeak_pattern(text: str, catalog: Catalog, path: str = "<knitspeak>", name: str = "",
                      repeats: int = 0) -> Pattern:
    """The pattern a KnitSpeak text describes: one period of its repeat (``repeats = 0``) or
    its whole rows with ``repeats`` copies of each ``*...*`` and the edge stitches. Raises
    KnitSpeakError naming the line and column of what cannot be made into faces."""
    if not 0 <= repeats <= MAX_REPEATS:
        raise KnitSpeakError(f"repeats = {repeats} is not 0 to {MAX_REPEATS}", path=path,
                             fix="use 0 (one period) or 1 to 64")
    statements = parse_knitspeak(text, path)
    rows = ordered_rows(statements, path)
    sides = _sides([r for _, r in rows], path)
    for n, r in rows:
        _check_stitches(r, sides[n], path)
    if not repeats and not any(_has_variable(r.items) for _, r in rows):
        _check_fixed_counts(rows, path)
        # rows of fixed stitches are tiled across the region, so a row's last stitch sits
        # beside the next repeat's first, as in a *...* repeat: read them as one
        rows = [(n, replace(r, items=(Repeat(r.items, None, r.line, 1),))) for n, r in rows]
    units = [_unit(r, path) for _, r in rows]
    v0, u_in0, _, f_in0, _ = units[0]
    periods = [u[1] for u in units if isinstance(u[0], Repeat)]
    widths = [f_in0] if v0 is None else [f_in0 + k * u_in0 for k in range(_SEARCH)]
    widths = [w for w in widths if 0 < w <= MAX_ROW_STITCHES]
    first_error, cut_tries = None, 0
    for width in widths:
        try:
            faces, reps = _size(rows, units, width, sides, path, catalog)
        except KnitSpeakError as exc:
            first_error = first_error or exc
            continue
        star = [r for r in reps if r is not None]
        if repeats:
            if star and star[0] != repeats:
                continue
            if not periods and isinstance(v0, Fill) and width - f_in0 != repeats:
                continue                # no *...*: the first row's Knit/Purl fill is N wide
            return _to_pattern(faces, catalog, path, name)
        if v0 is None and not periods:
            return _to_pattern(faces, catalog, path, name)        # fixed rows: kept whole
        if star and min(star) < MIN_PERIODS + 2:
            continue
        period = periods[0] if periods else 1
        phase = _phase(rows[0][1], faces[0], units[0], sides[rows[0][0]]) if periods else 0
        chosen = _cut_period(faces, period, phase)
        if chosen is not None:
            return _to_pattern(chosen, catalog, path, name)
        cut_tries += 1
        if not periods and cut_tries == 4:
            raise KnitSpeakError(
                "the rows have no *...* repeat, and their stitches beside a Knit or Purl fill "
                "(shaping at the edges) do not repeat along the row: there is no repeat to cut "
                "out", path=path, element=f"line {rows[0][1].line}",
                fix="set repeats = N to keep whole rows with their fills N stitches wide")
        if cut_tries == 4:
            raise KnitSpeakError(
                f"the rows do not repeat every {period} stitches in step (a decrease or cable "
                "crosses every place the repeat could be cut, or the repeat moves along from "
                "one row to the next)", path=path, element=f"line {rows[0][1].line}",
                fix="set repeats = N to keep whole rows with N repeats")
    if first_error is not None:
        raise first_error
    raise KnitSpeakError("no row width fits every row's repeats", path=path,
                         element=f"line {rows[0][1].line}", fix="check the stitch counts")


def _check_stitches(row: Row, side: str, path: str) -> None:
    """Every stitch of a row has a face in our catalog (refused by name, line and column)."""
    tokens: list = []
    _tokens(row.items, 1, tokens)
    for name, line, column in dict.fromkeys(tokens):
        if name in ("co", "bo", "bindoff"):
            _fail(f"'{name.upper()}' inside a pattern row: a pattern has no cast-on or bind-off "
                  "(the garment's borders make them)", path, line, column,
                  "leave CO and BO rows out of the pattern, or write them as rows of their own")
        if stitch_meaning(name, side, 0) is None:
            _fail(f"'{name}' on a {side} row has no stitch type in our catalog", path, line,
                  column, "use a stitch that patterns/README.md maps (k, p, yo, k2tog, ssk, "
                          "cdd, kfb, m1l, sl1, 2/2 RC, ...), or add the stitch type")


def _check_fixed_counts(rows: list[tuple[int, Row]], path: str) -> None:
    """Rows of fixed stitches: each takes what the one below gives, and the last gives what
    the first takes (so they stack on themselves)."""
    below = None
    for n, row in rows:
        taken, made = _counts(row.items)
        if below is not None and taken != below:
            _fail(f"{row.kind} {n} takes {taken} stitches, but the {row.kind} below gives "
                  f"{below}", path, row.line, 1, "make the stitch counts agree")
        below = made
    first = _counts(rows[0][1].items)[0]
    if first != below:
        _fail(f"the pattern starts with {first} stitches and ends with {below}, so it cannot be "
              "stacked on itself", path, rows[-1][1].line, 1,
              "balance the increases and decreases over the rows")


def _phase(row: Row, faces: list[Face], unit, side: str) -> int:
    """Where the first row's repeats start seen from the front, modulo the period."""
    variable, u_in, _, f_in, _ = unit
    if not isinstance(variable, Repeat):
        return 0
    before = _counts(row.items[:row.items.index(variable)])[0]
    total = sum(f.bottom for f in faces)
    return (total - before) % u_in if side == "RS" else before % u_in


def _to_pattern(rows: list[list[Face]], catalog: Catalog, path: str, name: str) -> Pattern:
    out = []
    for faces in rows:
        row = []
        for f in faces:
            type_name = f.type_name()
            st = catalog.find(type_name)
            if st is None or st.kind != "face":
                _fail(f"'{f.source}' and the loops made beside it give a face "
                      f"{f.bottom}-{f.top} '{type_name}' that our catalog has no stitch type for",
                      path, f.line, f.column, "write the yarn-overs beside plain k or p stitches, "
                      "or add the stitch type to stitch_types/")
            row.append(PatternStitch(type_name, f.bottom, f.top, f.shift, f.order, f.line,
                                     f.column))
        check_cables(row, path)
        out.append(row)
    first, last = sum(s.bottom for s in out[0]), sum(s.top for s in out[-1])
    if first != last:
        f = rows[-1][0]
        _fail(f"the pattern starts with {first} stitches and ends with {last}, so it cannot be "
              "stacked on itself", path, f.line, f.column,
              "balance the increases and decreases over the rows")
    return Pattern(name, out, "full", "from KnitSpeak", path, {})


# --- export -------------------------------------------------------------------------------
def _inverse() -> dict[tuple, list[str]]:
    """(face as seen from the side worked, without marks) -> the KnitSpeak stitches that make
    it, in working order; built by running the meanings forward, the first one found kept."""
    out: dict[tuple, list[str]] = {}
    made = ["yo", "m1l", "m1r", "m1lp", "m1rp"]
    singles = [n for n in _FACES if n not in ("k tbl", "p tbl", "sl1-k2tog-psso", "s2kp",
                                              "sl2-k1-p2sso")] + ["sl1"]
    for main in singles:
        (face,) = stitch_meaning(main, "RS", 0)
        out.setdefault(_plain(face), [main])
        if not face.takes_loop():
            continue
        for before in [[], *[[m] for m in made], *[[m, n] for m in made for n in made]]:
            for after in [[], *[[m] for m in made], *[[m, n] for m in made for n in made]]:
                if len(face.actions) + len(before) + len(after) > 3 or not (before or after):
                    continue
                actions = (*[_MADE[m] for m in reversed(after)], *face.actions,
                           *[_MADE[m] for m in reversed(before)])
                out.setdefault(_plain(replace(face, actions=actions)), [*before, main, *after])
    return out


def _plain(face: Face) -> tuple:
    return (face.bottom, face.actions, face.stack, face.special)


_INVERSE: dict[tuple, list[str]] | None = None


def _face_of(st: PatternStitch, catalog: Catalog) -> Face:
    t = catalog.find(st.name)
    if t is None:
        raise KnitSpeakError(f"unknown stitch type {st.name!r}", fix="check the pattern")
    special = st.name if st.name == "s" else ""
    actions = tuple(a + (f"_{w}" if w else "") for a, w in
                    zip(t.actions, t.twists or (0,) * len(t.actions))) if not special else ()
    stack = tuple(t.stack) if st.bottom > 1 else ()
    if stack:
        actions = actions[:1]
    return Face(st.bottom, actions, stack, st.cable_shift, st.cable_order, special)


def _row_tokens(faces: list[Face], number: int, path: str) -> list[str]:
    """KnitSpeak stitches of one row (faces seen from the side worked) in working order."""
    global _INVERSE
    if _INVERSE is None:
        _INVERSE = _inverse()
    out: list[str] = []
    i = len(faces) - 1                   # working order: right to left seen from that side
    while i >= 0:
        f = faces[i]
        if f.shift:
            name = next((c for n in range(2, min(i + 1, 64) + 1)
                         if (c := _cable_name(faces[i - n + 1:i + 1]))), None)
            if not name:
                raise KnitSpeakError(f"the cable mark on stitch {i + 1} (from the left) of row "
                                     f"{number} is part of no A/B RC, LC, RPC or LPC", path=path,
                                     fix="export patterns whose cables KnitSpeak names")
            out.append(name)
            i -= int(name.split()[0].split("/")[0]) + int(name.split()[0].split("/")[1])
            continue
        tokens = _INVERSE.get(_plain(f))
        if tokens is None:
            raise KnitSpeakError(f"stitch type {Face.type_name(f)!r} (row {number}, stitch "
                                 f"{i + 1} from the left) has no KnitSpeak name", path=path,
                                 fix="export patterns made of the stitches patterns/README.md "
                                     "maps")
        out.extend(tokens)
        i -= 1
    return out


def _cable_name(run: list[Face]) -> str | None:
    n = len(run)
    for kind in CABLE_KINDS:
        for a in range(1, n):
            if [g.key() for g in cable_faces(a, n - a, kind)] == [g.key() for g in run]:
                return f"{a}/{n - a} {kind}"
    return None


def _compress(tokens: list[str]) -> str:
    out, i = [], 0
    while i < len(tokens):
        j = i
        while j < len(tokens) and tokens[j] == tokens[i]:
            j += 1
        tok, n = tokens[i], j - i
        if re.fullmatch(r"[kp]", tok):
            out.append(f"{tok}{n}")
        else:
            out.extend([tok] * n)
        i = j
    return ", ".join(out)


def format_knitspeak(p: Pattern, catalog: Catalog, flat: bool = False, path: str = "") -> str:
    """KnitSpeak for a pattern: one ``*...; rep from *`` statement per row, as rounds, or as
    flat rows whose even ones are worked from the wrong side (``flat``). Raises KnitSpeakError
    for a stitch type that has no KnitSpeak name."""
    lines = [f"({p.name or 'pattern'}: a multiple of {p.width} stitches)"]
    for number, row in enumerate(p.rows, start=1):
        faces = [_face_of(st, catalog) for st in row]
        side = "WS" if flat and number % 2 == 0 else "RS"
        if side == "WS":
            faces = [f.mirrored() for f in reversed(faces)]
        body = _compress(_row_tokens(faces, number, path or p.path))
        head = f"Row {number} ({side})" if flat else f"Round {number}"
        lines.append(f"{head}: *{body}; rep from *.")
    return "\n".join(lines) + "\n"
