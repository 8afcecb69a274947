"""KnitSpeak made into our pattern model (patterns/README.md, "KnitSpeak").

KnitSpeak lists a row's stitches in working order: a right-side (RS) row is worked right to
left as seen from the front, a wrong-side (WS) row left to right with each stitch's wrong-side
meaning. Our patterns list faces left to right as seen from the front, bottom row first. Each
stitch gets its face as seen from the side it is worked on (knitspeak_faces), the faces of a
row are laid out left to right from that side, and a WS row is then mirrored.

A pattern is one repeat wide: the rows are worked out over several repeats and one period is
cut out (``repeats = 0``), or the whole rows are kept with their edge stitches and ``repeats``
copies of each ``*...*`` (``repeats >= 1``). The export back to KnitSpeak is knitspeak_export.
"""

from __future__ import annotations

from dataclasses import replace

from stitchmesh.catalog import Catalog
from stitchmesh.stages.pattern.knitspeak import (Fill, Group, KnitSpeakError, Repeat, Row,
                                                 Stitch, fail_at, parse_knitspeak,
                                                 stitch_counts)
from stitchmesh.stages.pattern.knitspeak_faces import Face, join_made_loops, stitch_meaning
from stitchmesh.stages.pattern.textformat import MAX_ROW_STITCHES, Pattern, check_cables
from stitchmesh.stages.pattern.textformat import Stitch as PatternStitch

MAX_REPEATS = 64            # repeats = N: copies of each *...* kept with the edge stitches
MIN_PERIODS = 3             # a cut-out period has a copy on both sides (repeats = 0)
MAX_UNROLL = 16             # passes through the rows when a repeat drifts along
_SEARCH = 256               # row widths tried when sizing the rows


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
                fail_at(f"the repeat runs to {'the end' if not it.to_last else f'the last {wanted} sts'}"
                      f" but {after} stitch{'es' if after != 1 else ''} follow it", path,
                      it.line, it.column, "make 'to last N sts' agree with what follows")
            continue
        if isinstance(it, Group) and _has_variable(it.items):
            fail_at("a '*' repeat or Knit/Purl fill inside a bracket cannot be sized", path,
                  it.line, it.column, "take the repeat out of the bracket")
        a, b = _counts((it,))
        fixed_in, fixed_out = fixed_in + a, fixed_out + b
    if isinstance(variable, Repeat):
        if _has_variable(variable.items):
            fail_at("a repeat inside a '*' repeat cannot be sized", path, variable.line,
                  variable.column, "give the inner one a count")
        u_in, u_out = _counts(variable.items)
        if u_in == 0:
            fail_at("a '*' repeat that takes no stitches never ends", path, variable.line,
                  variable.column, "put a stitch that takes a loop in it")
    elif isinstance(variable, Fill):
        u_in = u_out = 1
    else:
        u_in = u_out = 0
    return variable, u_in, u_out, fixed_in, fixed_out


def _has_variable(items: tuple) -> bool:
    return any(isinstance(it, (Repeat, Fill)) or (isinstance(it, Group)
                                                   and _has_variable(it.items)) for it in items)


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
        fail_at(f"the row has more than {MAX_ROW_STITCHES} stitches", path, row.line, 1,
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
    working = join_made_loops(working, runs, path, side, catalog)
    seen = list(reversed(working))    # left to right seen from the side worked
    if side == "WS":
        seen = [f.mirrored() for f in reversed(seen)]
    return seen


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
                    fail_at("a round is worked on the right side", path, r.line, 1,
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
                fail_at(f"{r.kind} {n} is given twice (first on line {by_number[n].line})", path,
                      r.line, 1, "give each row once")
            by_number[n] = r
    if not by_number:
        raise KnitSpeakError("no pattern rows (only cast-on or bind-off)", path=path,
                             fix="write Row 1: ...")
    kinds = {r.kind for r in by_number.values()}
    if len(kinds) > 1:
        first = min(by_number.values(), key=lambda r: r.line)
        fail_at("rows and rounds are mixed", path, first.line, 1,
              "write all rows, or all rounds")
    numbers = sorted(by_number)
    for a, b in zip(numbers, numbers[1:]):
        if b != a + 1:
            fail_at(f"{by_number[b].kind} {a + 1} is not given", path, by_number[b].line, 1,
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
                fail_at(f"{row.kind} {n} takes {f_in} stitches, but the {row.kind} below gives "
                      f"{width}", path, row.line, 1, "make the stitch counts agree")
        else:
            rest = width - f_in
            if rest < 0 or rest % u_in:
                fail_at(f"{row.kind} {n}'s repeat of {u_in} stitches does not fit the {rest} "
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
    first_error, cut_tries, repeated = None, 0, 0
    for width in widths:
        try:
            faces, reps = _size(rows, units, width, sides, path, catalog)
        except KnitSpeakError as exc:
            first_error = first_error or exc
            repeated += str(exc) == str(first_error)
            if repeated == 3:          # the same refusal at every width: not a matter of size
                raise first_error from None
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
            fail_at(f"'{name.upper()}' inside a pattern row: a pattern has no cast-on or bind-off "
                  "(the garment's borders make them)", path, line, column,
                  "leave CO and BO rows out of the pattern, or write them as rows of their own")
        if stitch_meaning(name, side, 0) is None:
            fail_at(f"'{name}' on a {side} row has no stitch type in our catalog", path, line,
                  column, "use a stitch that patterns/README.md maps (k, p, yo, k2tog, ssk, "
                          "cdd, kfb, m1l, sl1, 2/2 RC, ...), or add the stitch type")


def _check_fixed_counts(rows: list[tuple[int, Row]], path: str) -> None:
    """Rows of fixed stitches: each takes what the one below gives, and the last gives what
    the first takes (so they stack on themselves)."""
    below = None
    for n, row in rows:
        taken, made = _counts(row.items)
        if below is not None and taken != below:
            fail_at(f"{row.kind} {n} takes {taken} stitches, but the {row.kind} below gives "
                  f"{below}", path, row.line, 1, "make the stitch counts agree")
        below = made
    first = _counts(rows[0][1].items)[0]
    if first != below:
        fail_at(f"the pattern starts with {first} stitches and ends with {below}, so it cannot be "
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
                fail_at(f"'{f.source}' and the loops made beside it give a face "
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
        fail_at(f"the pattern starts with {first} stitches and ends with {last}, so it cannot be "
              "stacked on itself", path, f.line, f.column,
              "balance the increases and decreases over the rows")
    return Pattern(name, out, "full", "from KnitSpeak", path, {})


