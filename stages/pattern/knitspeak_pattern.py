"""KnitSpeak made into our pattern model (patterns/README.md, "KnitSpeak").

KnitSpeak lists a row's stitches in working order: a right-side (RS) row is worked right to
left as seen from the front, a wrong-side (WS) row left to right with each stitch's wrong-side
meaning. Our patterns list faces left to right as seen from the front, bottom row first. Each
stitch gets its face as seen from the side it is worked on (knitspeak_faces), the faces of a
row are laid out left to right from that side, and a WS row is then mirrored.

A pattern is one repeat wide: the rows are worked out over several repeats and one period is
cut out (``repeats = 0``), or the whole rows are kept with their edge stitches and ``repeats``
copies of each ``*...*`` (``repeats >= 1``). The export back to KnitSpeak is knitspeak_export.

Sizes are bounded before anything is built: for each row width tried, every row's number of
repeats and its size expanded come from the stitch counts alone (``_plan``), a row past
MAX_ROW_STITCHES or a pattern past MAX_PATTERN_STITCHES is refused, and only then are faces
made. Every phase is linear in the expanded size, times bounded factors (the widths tried, the
places a repeat is cut, the passes of a drifting repeat), and checks for signals.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

from stitchmesh import interrupt
from stitchmesh.catalog import Catalog
from stitchmesh.stages.pattern.knitspeak import (Fill, Group, KnitSpeakError, Repeat, Row,
                                                 Stitch, expanded_size, fail_at,
                                                 parse_knitspeak, stitch_counts)
from stitchmesh.stages.pattern.knitspeak_faces import Face, join_made_loops, stitch_meaning
from stitchmesh.stages.pattern.textformat import MAX_ROW_STITCHES, Pattern, check_cables
from stitchmesh.stages.pattern.textformat import Stitch as PatternStitch

MAX_REPEATS = 64            # repeats = N: copies of each *...* kept with the edge stitches
MIN_PERIODS = 3             # a cut-out period has a copy on both sides (repeats = 0)
MAX_UNROLL = 16             # passes through the rows when a repeat drifts along
_SEARCH = 256               # row widths tried when sizing the rows; places a repeat is cut at
MAX_PATTERN_STITCHES = 1_000_000   # stitches of all rows together, repeats expanded
_MAX_BUILDS = 8             # row widths whose faces are made and refused before giving up
_LOG = logging.getLogger("stitchmesh.pattern.knitspeak")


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


def _tokens(items: tuple, reps: int, out: list, copies: list | None = None,
            copy: int = 0) -> None:
    """The single stitches of a row in working order: (name, line, column). Callers bound
    the row's expanded size first (expanded_size). ``copies`` gets, for each stitch, the
    copy of the row's ``*...*`` it belongs to (1, 2, ...; 0 outside it), so that a made loop
    can join a stitch of its own copy (knitspeak_faces.join_made_loops)."""
    copies = [] if copies is None else copies
    for it in items:
        if isinstance(it, Stitch):
            out.extend([(it.name, it.line, it.column)] * it.count)
            copies.extend([copy] * it.count)
        elif isinstance(it, Group):
            for _ in range(it.times):
                interrupt.check()
                _tokens(it.items, reps, out, copies, copy)
        elif isinstance(it, Repeat):
            for k in range(reps):
                interrupt.check()
                _tokens(it.items, reps, out, copies, k + 1)
        elif isinstance(it, Fill):
            out.extend([(it.name, it.line, it.column)] * reps)
            copies.extend([copy] * reps)


def _written(items: tuple, out: dict) -> dict:
    """The stitches of a row as written, (name, line, column) in order of first appearance,
    each once: a tree walk, nothing expanded (a Knit/Purl fill gives its k or p)."""
    for it in items:
        if isinstance(it, Stitch):
            out.setdefault((it.name, it.line, it.column))
        elif isinstance(it, (Group, Repeat)):
            _written(it.items, out)
        elif isinstance(it, Fill):
            out.setdefault((it.name, it.line, it.column))
    return out


def _variable_column(row: Row) -> int:
    """The column of a row's variable repeat or fill (1 where it has none)."""
    return next((it.column for it in row.items if isinstance(it, (Repeat, Fill))), 1)


def _too_big(row: Row, number: int, size: int, reps: int, path: str) -> None:
    """Refuse a row whose size expanded, ``reps`` repeats, passes MAX_ROW_STITCHES."""
    fail_at(f"{row.kind} {number} expands to {size} stitches with its repeat done {reps} times, "
            f"more than the limit of {MAX_ROW_STITCHES}", path, row.line, _variable_column(row),
            f"a row holds at most {MAX_ROW_STITCHES} stitches: check the stitch counts (a row "
            "that makes more than it takes widens the rows above it)")


# --- rows of faces ------------------------------------------------------------------------
def row_faces(row: Row, reps: int, side: str, path: str,
              catalog: Catalog | None = None) -> list[Face]:
    """The faces of one row seen from the front, left to right (a yo joined to its
    neighbour), with the row's variable repeat done ``reps`` times; with a catalog, a made
    loop joins only where the face it makes is a stitch type of the catalog."""
    size = expanded_size(row.items, reps)
    if size > MAX_ROW_STITCHES:
        _too_big(row, row.numbers[0], size, reps, path)
    tokens: list = []
    copies: list[int] = []
    _tokens(row.items, reps, tokens, copies)
    working: list[Face] = []          # faces in working order
    working_copy: list[int] = []      # the copy of the *...* each face belongs to (0: none)
    runs: list[list] = [[]]           # runs[i]: the loops made from nothing just before face i
    group = 0
    written: dict[tuple, list[Face] | str] = {}   # a stitch as written -> its meaning (faces
    for token, copy in zip(tokens, copies):       # are never changed, so they are shared)
        name, line, column = token
        group += 1
        if group % 1024 == 0:
            interrupt.check()
        meaning = written.get(token)
        if meaning is None:
            meaning = stitch_meaning(name, side, group)
            if meaning is None or name in ("co", "bo", "bindoff"):
                _check_stitches(row, side, path)          # refuses it, naming the stitch
            if not isinstance(meaning, str):
                meaning = [replace(f, line=line, column=column, source=name) for f in meaning]
                if not any(f.group for f in meaning):     # a cable's faces are its own
                    written[token] = meaning
            else:
                written[token] = meaning
        if isinstance(meaning, str):
            runs[-1].append((meaning, name, line, column, copy))
            continue
        faces = meaning
        for f in reversed(faces):     # working order: the rightmost (seen from that side) first
            working.append(f)
            working_copy.append(copy)
            runs.append([])
    working = join_made_loops(working, runs, path, side, catalog, working_copy)
    seen = list(reversed(working))    # left to right seen from the side worked
    if side == "WS":
        mirrored: dict[int, Face] = {}            # by identity: shared faces mirrored once
        seen = [mirrored.get(id(f)) or mirrored.setdefault(id(f), f.mirrored())
                for f in reversed(seen)]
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
    """A row of cast-on or bind-off stitches only (``CO 18 sts``, ``BO all sts``): made by the
    garment's borders, not by the pattern. The stitch mesh has them already: tessellate gives
    the faces of the first row the type ``cast-on`` and those whose top edges lie on the
    border ``bind-off`` (stitch_types/special.toml, paper 4.3), and a pattern region leaves
    those border faces alone (tiling.BORDER_TYPES)."""
    names = _written(row.items, {})
    return bool(names) and all(t[0] in ("co", "bo", "bindoff") for t in names)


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


def _each_statement(rows: list[tuple[int, Row]], work) -> list:
    """work(statement) for each row, worked out once for each statement ("Rows 2-400: Purl"
    names 399 rows), so that the work stays linear in the text, not in rows times text."""
    done: dict[int, object] = {}
    out = []
    for _, r in rows:
        if id(r) not in done:
            interrupt.check()
            done[id(r)] = work(r)
        out.append(done[id(r)])
    return out


def _row_sizes(row: Row, unit) -> tuple[int, int]:
    """(the size expanded of a row's fixed part, that of one of its repeats): a row's size is
    fixed + repeats * per repeat (a Knit/Purl fill counts one stitch a repeat)."""
    variable = unit[0]
    fixed = expanded_size(tuple(it for it in row.items if it is not variable))
    if isinstance(variable, Repeat):
        return fixed, expanded_size(variable.items)
    return fixed, 1 if isinstance(variable, Fill) else 0


def _plan(rows: list[tuple[int, Row]], units: list, sizes: list, first_width: int,
          path: str) -> tuple[list[int], int]:
    """(the repeats of each row's variable part, the pattern's size expanded) for a first row
    ``first_width`` stitches wide, from the stitch counts alone: nothing is expanded or built.
    KnitSpeakError where a row does not take what the row below gives, or a row or the whole
    pattern expands past its limit (MAX_ROW_STITCHES, MAX_PATTERN_STITCHES)."""
    width, plan, total = first_width, [], 0
    for (n, row), (variable, u_in, u_out, f_in, f_out), (fixed, each) in zip(rows, units, sizes):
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
        size = fixed + reps * each
        if size > MAX_ROW_STITCHES:
            _too_big(row, n, size, reps, path)
        total += size
        if total > MAX_PATTERN_STITCHES:
            fail_at(f"the rows up to {row.kind} {n} expand to {total} stitches, more than the "
                    f"limit of {MAX_PATTERN_STITCHES} for a pattern", path, row.line, 1,
                    "a pattern is one repeat: write fewer or narrower rows")
        plan.append(reps)
        width = f_out + reps * u_out
    return plan, total


def _size(rows: list[tuple[int, Row]], units: list, plan: list[int], sides: dict, path: str,
          catalog: Catalog | None = None, made: dict | None = None) -> list[list[Face]]:
    """The rows' faces (front view) with the repeats of ``plan`` (from _plan); KnitSpeakError
    when they do not fit. ``made`` keeps the faces of a statement at a number of repeats, so
    that the rows of one statement ("Rows 2-40: Purl") and later widths tried reuse them."""
    made = {} if made is None else made
    width, out = None, []
    for (n, row), (variable, u_in, _, f_in, _), reps in zip(rows, units, plan):
        interrupt.check()
        if width is not None and (f_in + reps * u_in if variable is not None else f_in) != width:
            fail_at(f"{row.kind} {n} takes {f_in + reps * u_in} stitches, but the {row.kind} "
                    f"below gives {width}", path, row.line, 1, "make the stitch counts agree")
        key = (id(row), reps, sides[n])
        if key not in made:
            faces = row_faces(row, reps, sides[n], path, catalog)
            made[key] = faces, sum(f.top for f in faces)
        faces, width = made[key]
        out.append(faces)
    return out


@dataclass(frozen=True)
class _Layout:
    """A row's faces indexed for cutting: index maps each place a repeat may be cut at (along
    the row below; not inside a cable) to the face that starts there (the row's end to the
    number of faces); tops[i]: the loops made by the faces before face i; keys: each face's
    key; total: the stitches the row takes."""

    index: dict[int, int]
    tops: list[int]
    keys: list[tuple]
    total: int


def _layout(faces: list[Face]) -> _Layout:
    index, tops, pos = {}, [0], 0
    for i, f in enumerate(faces):
        if not (f.group and i and faces[i - 1].group == f.group):
            index[pos] = i
        pos += f.bottom
        tops.append(tops[-1] + f.top)
    index[pos] = len(faces)
    return _Layout(index, tops, [f.key() for f in faces], pos)


def _period(row: _Layout, start: int, width: int) -> tuple[int, int] | None:
    """(first, end) indices of the faces whose bottoms lie in [start, start + width), if the
    row is periodic there (the same faces one period on each side) and may be cut at both
    ends; else None. Time linear in the period."""
    if start - width < 0 or start + 2 * width > row.total:
        return None
    try:
        a, b, c, d = (row.index[start + k * width] for k in (-1, 0, 1, 2))
    except KeyError:
        return None
    here = row.keys[b:c]
    if row.keys[a:b] != here or row.keys[c:d] != here:
        return None
    return b, c


def _pass(layouts: list[_Layout], rows_faces: list[list[Face]], residue: int,
          period: int) -> tuple[list[list[Face]], int] | None:
    """One pass through the rows from a cut at ``residue`` (modulo the period) of the first
    row: (one period of every row, where the pass ends modulo the period), or None where a row
    cannot be cut there or the pass ends with a width other than the period."""
    start, width, out = residue, period, []
    for row, faces in zip(layouts, rows_faces):
        interrupt.check()
        # the rows of a later pass lie at the same places (every row is periodic)
        start = start % width + width * ((row.total // width) // 2)
        cut = _period(row, start, width)
        if cut is None:
            return None
        out.append(faces[cut[0]:cut[1]])
        start, width = row.tops[cut[0]], row.tops[cut[1]] - row.tops[cut[0]]
    return (out, start % period) if width == period else None


def _cut_period(rows_faces: list[list[Face]], period: int, phase: int) -> list[list[Face]] | None:
    """One period of every row, starting from a cut of the first row (those at ``phase``
    modulo the period first, nearest the middle first), or None. Where a pass through the
    rows ends shifted along (the columns of a lace drift by a stitch each time its rows are
    worked), the rows are worked again until the shift comes round to a whole period (at most
    MAX_UNROLL times): the pattern is then that many times as tall.

    A pass depends only on where it starts modulo the period, so each start is worked out
    once (at most _SEARCH of them), and cuts of the first row a period apart are one try."""
    laid: dict[int, _Layout] = {}             # rows of one statement share their faces
    layouts = [laid[id(f)] if id(f) in laid else laid.setdefault(id(f), _layout(f))
               for f in rows_faces]
    middle = layouts[0].total // 2 - period // 2
    order = sorted(layouts[0].index, key=lambda c: ((c - phase) % period != 0, abs(c - middle)))
    passes: dict[int, tuple | None] = {}
    for first in dict.fromkeys(c % period for c in order):
        residue, out = first, []
        for _ in range(MAX_UNROLL):
            if residue not in passes:
                if len(passes) == _SEARCH:
                    return None
                passes[residue] = _pass(layouts, rows_faces, residue, period)
            if passes[residue] is None:
                break
            pieces, residue = passes[residue]
            out += pieces
            if residue == first:
                return out
    return None


def knitspeak_pattern(text: str, catalog: Catalog, path: str = "<knitspeak>", name: str = "",
                      repeats: int = 0) -> Pattern:
    """The pattern a KnitSpeak text describes: one period of its repeat (``repeats = 0``) or
    its whole rows with ``repeats`` copies of each ``*...*`` and the edge stitches. Raises
    KnitSpeakError naming the line and column of what cannot be made into faces, and refuses
    a row or pattern that would expand past its limit before expanding it."""
    if not 0 <= repeats <= MAX_REPEATS:
        raise KnitSpeakError(f"repeats = {repeats} is not 0 to {MAX_REPEATS}", path=path,
                             fix="use 0 (one period) or 1 to 64")
    statements = parse_knitspeak(text, path)
    rows = ordered_rows(statements, path)
    sides = _sides(list({id(r): r for _, r in rows}.values()), path)   # each statement once
    checked: set[tuple[int, str]] = set()
    for n, r in rows:
        interrupt.check()
        if (id(r), sides[n]) not in checked:
            checked.add((id(r), sides[n]))
            _check_stitches(r, sides[n], path)
    if not repeats and not any(_each_statement(rows, lambda r: _has_variable(r.items))):
        _check_fixed_counts(rows, path)
        # rows of fixed stitches are tiled across the region, so a row's last stitch sits
        # beside the next repeat's first, as in a *...* repeat: read them as one
        wrapped = _each_statement(rows, lambda r: replace(r, items=(Repeat(r.items, None,
                                                                           r.line, 1),)))
        rows = [(n, w) for (n, _), w in zip(rows, wrapped)]
    units = _each_statement(rows, lambda r: _unit(r, path))
    sizes = _each_statement(rows, lambda r: _row_sizes(r, _unit(r, path)))
    v0, u_in0, _, f_in0, _ = units[0]
    periods = [u[1] for u in units if isinstance(u[0], Repeat)]
    if v0 is None:
        widths = [f_in0]
    elif repeats and isinstance(v0, Repeat):     # its first *...* done ``repeats`` times
        widths = [f_in0 + repeats * u_in0]
    else:
        widths = [f_in0 + k * u_in0 for k in range(_SEARCH)]
    widths = [w for w in widths if w > 0]        # one too wide is refused by _plan, named
    first_error, cut_tries, repeated, builds, made = None, 0, 0, 0, {}
    for width in widths:
        interrupt.check()
        try:
            plan, total = _plan(rows, units, sizes, width, path)
            star = [r for r, u in zip(plan, units) if isinstance(u[0], Repeat)]
            if _skipped(star, repeats, periods, v0, width - f_in0):
                continue
            builds += 1
            _LOG.debug("%s: making the faces of %d rows, %d stitches in all, for a first row "
                       "%d stitches wide", path, len(rows), total, width)
            faces = _size(rows, units, plan, sides, path, catalog, made)
        except KnitSpeakError as exc:
            first_error = first_error or exc
            repeated += str(exc) == str(first_error)
            if repeated == 3 or builds >= _MAX_BUILDS:   # the same refusal at every width:
                raise first_error from None                  # not a matter of size
            continue
        if repeats or (v0 is None and not periods):
            return _to_pattern(faces, catalog, path, name)        # whole rows kept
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


def _skipped(star: list[int], repeats: int, periods: list, v0, fill: int) -> bool:
    """Whether a row width is passed over before any face is made: with ``repeats``, the first
    *...* is not done that many times (or, with no *...*, the first row's fill is not that
    wide); when cutting a period out, some *...* is done too few times to have a copy on both
    sides of the one cut out."""
    if repeats:
        if star and star[0] != repeats:
            return True
        return not periods and isinstance(v0, Fill) and fill != repeats
    return bool(star) and min(star) < MIN_PERIODS + 2


def _check_stitches(row: Row, side: str, path: str) -> None:
    """Every stitch of a row has a face in our catalog (refused by name, line and column)."""
    for name, line, column in _written(row.items, {}):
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
    for (n, row), (taken, made) in zip(rows, _each_statement(rows, lambda r: _counts(r.items))):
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


