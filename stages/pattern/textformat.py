"""The text pattern format (patterns/README.md): parse, validate against the catalog, format.

A pattern is a small stitch mesh on a quad with equal stitch counts at its bottom and top (paper
5.3): one line per stitch row, bottom row first, listing the stitch types of the row from left to
right as seen from the front. ``k2 p2`` repeats, ``(k p)3`` repeats a group, ``k_1*2`` repeats a
name that ends in a digit, ``k@+2f`` marks the course edge below a stitch as a cable edge that
moves its loop two stitches to the right, crossing in front (``b``: behind). ``#`` starts a
comment. Header lines ``name:``, ``tiling: full|partial`` and ``description:`` come first.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from stitchmesh.catalog import Catalog
from stitchmesh.errors import ConfigError
from stitchmesh.formats import schema

HEADER_KEYS = ("name", "tiling", "description")
TILINGS = ("full", "partial")
# limits, checked before anything is expanded (patterns/README.md)
MAX_REPEAT = 10_000          # one count: k10000, (k p)10000
MAX_ROW_STITCHES = 10_000    # stitches on one row, repeats expanded
MAX_ROWS = 10_000            # rows of one pattern
MAX_TOKEN = 64               # characters of one stitch token
MAX_CABLE_SHIFT = schema.MAX_CABLE_SHIFT   # stitches a cable moves a loop
MAX_TEXT = 1_000_000         # characters of one pattern file
MAX_NESTING = 16             # groups inside groups
_TOKEN = re.compile(r"\(|\)(?:\*?(\d+))?|[^\s()]+")
_STITCH = re.compile(r"(?P<name>[A-Za-z][A-Za-z0-9_+\-]*?)(?:@(?P<shift>[+-]?\d+)(?P<order>[fb]))?"
                     r"(?:\*(?P<star>\d+)|(?P<count>(?<![0-9_\-])\d+))?")


@dataclass
class Stitch:
    """One face of a pattern row: its type, counts, and the cable edge below it (shift 0: none).
    line, column: where it was written (1-based)."""

    name: str
    bottom: int
    top: int
    cable_shift: int = 0
    cable_order: int = 0
    line: int = 0
    column: int = 0


@dataclass
class Pattern:
    """rows: bottom row first, each left to right. width: stitches at the bottom (= at the top);
    height: rows. changes_topology: some stitch is not 1-1 (increases, decreases)."""

    name: str
    rows: list[list[Stitch]]
    tiling: str = "full"
    description: str = ""
    path: str = ""
    header_lines: dict = field(default_factory=dict)

    @property
    def width(self) -> int:
        return sum(s.bottom for s in self.rows[0])

    @property
    def height(self) -> int:
        return len(self.rows)

    @property
    def changes_topology(self) -> bool:
        return any(s.bottom != 1 or s.top != 1 for row in self.rows for s in row)

    @property
    def has_cables(self) -> bool:
        return any(s.cable_shift for row in self.rows for s in row)


def _error(message: str, path: str, line: int, column: int, fix: str) -> None:
    raise ConfigError(message, path=path, element=f"line {line}, column {column}", fix=fix)


def _count(digits: str | None, path: str, line: int, col: int, what: str) -> int:
    """A repeat count, bounded before it is used."""
    if not digits:
        return 1
    digits = digits.lstrip("0") or "0"
    if len(digits) > 6 or int(digits) > MAX_REPEAT:
        _error(f"{what} repeats {digits} times, more than the limit of {MAX_REPEAT}", path, line,
               col, f"use a count from 1 to {MAX_REPEAT} (a region tiles the pattern across the "
                    "garment; the pattern itself is one repeat)")
    if int(digits) < 1:
        _error(f"{what} repeats zero times", path, line, col, "use a count of 1 or more")
    return int(digits)


def _expand(text: str, line: int, offset: int, path: str) -> list[tuple[str, int, int, int]]:
    """(name, shift, order, column) of every stitch on a row line, repeats expanded; the
    expanded length is checked against MAX_ROW_STITCHES before any list grows past it."""
    stack: list[list] = [[]]
    opened: list[int] = []
    pos = 0
    while pos < len(text):
        if text[pos].isspace():
            pos += 1
            continue
        col = offset + pos + 1
        m = _TOKEN.match(text, pos)
        tok = m.group(0)
        pos = m.end()
        if tok == "(":
            if len(stack) > MAX_NESTING:
                _error(f"groups nest more than {MAX_NESTING} deep", path, line, col,
                       "write the repeat with fewer nested groups")
            stack.append([])
            opened.append(col)
            continue
        if tok.startswith(")"):
            if len(stack) == 1:
                _error("')' without a matching '('", path, line, col, "remove it or add the '('")
            group = stack.pop()
            opened.pop()
            times = _count(m.group(1), path, line, col, "a group")
            _grow(stack[-1], group, times, path, line, col)
            continue
        if len(tok) > MAX_TOKEN:
            _error(f"a token of {len(tok)} characters is no stitch (at most {MAX_TOKEN})", path,
                   line, col, "separate stitches with spaces")
        s = _STITCH.fullmatch(tok)
        if not s:
            _error(f"cannot read {tok!r} as a stitch", path, line, col,
                   "write a stitch name, optionally with a count (k2), *count (k_1*2) or a cable "
                   "mark (k@+2f)")
        times = _count(s.group("star") or s.group("count"), path, line, col, repr(tok))
        shift_text = s.group("shift")
        magnitude = shift_text.lstrip("+-").lstrip("0") if shift_text else ""
        shift = int(shift_text) if shift_text and len(magnitude) <= 4 else (
            MAX_CABLE_SHIFT + 1 if shift_text else 0)
        if shift_text and shift == 0:
            _error(f"{tok!r} marks a cable that moves its loop by zero stitches", path, line, col,
                   "give a shift such as k@+2f, or drop the mark")
        if abs(shift) > MAX_CABLE_SHIFT:
            _error(f"{tok!r} moves a loop by more than {MAX_CABLE_SHIFT} stitches", path, line,
                   col, f"cables move loops by 1 to {MAX_CABLE_SHIFT} stitches")
        order = {"f": 1, "b": -1, None: 0}[s.group("order")]
        _grow(stack[-1], [(s.group("name"), shift, order, col)], times, path, line, col)
    if len(stack) > 1:
        _error("'(' is never closed", path, line, opened[-1], "add the ')'")
    return stack[0]


def _grow(row: list, items: list, times: int, path: str, line: int, col: int) -> None:
    if len(row) + len(items) * times > MAX_ROW_STITCHES:
        _error(f"the row expands to more than {MAX_ROW_STITCHES} stitches", path, line, col,
               f"a pattern row holds at most {MAX_ROW_STITCHES} stitches: write one repeat and "
               "let the region tile it")
    row.extend(items * times)


def parse_pattern(text: str, catalog: Catalog, path: str = "<pattern>", name: str = "") -> Pattern:
    """Parse and validate a pattern; ConfigError names the line and column of any problem."""
    if len(text) > MAX_TEXT:
        raise ConfigError(f"the pattern text has {len(text)} characters, more than the limit of "
                          f"{MAX_TEXT}", path=path, fix="a pattern is one repeat: write it once")
    text = text[1:] if text.startswith("\ufeff") else text     # a byte-order mark, as editors save
    header: dict[str, str] = {}
    rows: list[list[Stitch]] = []
    row_lines: list[int] = []
    # lines end at "\n" (and "\r\n") only, as editors count them: other separators that
    # str.splitlines knows (form feeds, \x1c..\x1e, \u2028) are characters of a line
    for number, raw in enumerate(text.split("\n"), start=1):
        raw = raw[:-1] if raw.endswith("\r") else raw
        body = raw.split("#", 1)[0]
        if not body.strip():
            continue
        lead = len(body) - len(body.lstrip())
        head = re.fullmatch(r"\s*([A-Za-z_]+)\s*:(.*)", body)
        if head and not rows and head.group(1) in HEADER_KEYS:
            header[head.group(1)] = head.group(2).strip()
            continue
        if head:
            key = head.group(1)
            _error(f"{key!r} is not a header key here" if rows else f"unknown header key {key!r}",
                   path, number, lead + 1,
                   f"header lines ({', '.join(HEADER_KEYS)}) come before the first row")
        row = []
        expanded = _expand(body, number, 0, path)
        if not expanded:
            _error("the row has no stitches", path, number, lead + 1,
                   "list the row's stitches, or remove the line")
        for st_name, shift, order, col in expanded:
            st = catalog.find(st_name)
            if st is None:
                near = catalog.nearest(st_name)
                _error(f"unknown stitch type {st_name!r}", path, number, col,
                       f"nearest known: {', '.join(near) or 'none'}")
            if st.kind != "face" or len(st.shapes) != 1:
                _error(f"{st_name!r} is a border or cable stitch and cannot be part of a pattern",
                       path, number, col, "use the stitch types of Table 1 and their variants")
            b, t = st.shapes[0]
            if shift and b != 1:
                _error(f"a cable mark needs a stitch with one loop below; {st_name} has {b}",
                       path, number, col, "put the cable mark on a 1-1 or increase stitch")
            row.append(Stitch(st_name, b, t, shift, order, number, col))
        if len(rows) == MAX_ROWS:
            _error(f"the pattern has more than {MAX_ROWS} rows", path, number, 1,
                   "a pattern is one repeat: write it once and let the region tile it")
        rows.append(row)
        row_lines.append(number)
    if not rows:
        raise ConfigError("the pattern has no rows", path=path, fix="add one line per stitch row")
    tiling = header.get("tiling", "full")
    if tiling not in TILINGS:
        raise ConfigError(f"tiling {tiling!r} is not one of {', '.join(TILINGS)}", path=path,
                          element="header tiling", fix="write tiling: full")
    for i in range(1, len(rows)):
        below = sum(s.top for s in rows[i - 1])
        here = sum(s.bottom for s in rows[i])
        if below != here:
            _error(f"row {i + 1} takes {here} stitches from below, but row {i} (line "
                   f"{row_lines[i - 1]}) gives {below}", path, row_lines[i], 1,
                   "make each row's bottom count equal the row below's top count")
    first, last = sum(s.bottom for s in rows[0]), sum(s.top for s in rows[-1])
    if first != last:
        _error(f"the pattern starts with {first} stitches and ends with {last}, so it cannot be "
               "stacked on itself", path, row_lines[-1], 1,
               "a pattern is a quad with equal counts at bottom and top: balance its increases "
               "and decreases")
    for row in rows:
        check_cables(row, path)
    return Pattern(header.get("name", name), rows, tiling, header.get("description", ""), path,
                   header)


def check_cables(row: list[Stitch], path: str) -> None:
    """Each run of cable stitches must move its loops to a permutation of their positions."""
    i = 0
    while i < len(row):
        if not row[i].cable_shift:
            i += 1
            continue
        j = i
        while j < len(row) and row[j].cable_shift:
            j += 1
        targets = [k + row[k].cable_shift for k in range(i, j)]
        if sorted(targets) != list(range(i, j)):
            _error(f"the cable over stitches {i + 1}..{j} moves loops to positions "
                   f"{[t + 1 for t in targets]}, which is not a rearrangement of {i + 1}..{j}",
                   path, row[i].line, row[i].column,
                   "give shifts that swap groups, e.g. k@+2f k@+2f k@-2b k@-2b")
        if any(row[k].cable_order == row[k + 1].cable_order == 0 for k in range(i, j - 1)):
            _error("cable stitches need an order (f or b)", path, row[i].line, row[i].column,
                   "write k@+2f or k@-2b")
        i = j


def _token(s: Stitch) -> str:
    if s.cable_shift:
        return f"{s.name}@{s.cable_shift:+d}{'f' if s.cable_order > 0 else 'b'}"
    return s.name


def format_row(row: list[Stitch]) -> str:
    out: list[str] = []
    i = 0
    while i < len(row):
        j = i
        while j < len(row) and _token(row[j]) == _token(row[i]):
            j += 1
        tok, n = _token(row[i]), j - i
        if n == 1:
            out.append(tok)
        elif tok[-1].isdigit() or "@" in tok:
            out.append(f"{tok}*{n}")
        else:
            out.append(f"{tok}{n}")
        i = j
    return " ".join(out)


def format_pattern(p: Pattern) -> str:
    """Canonical text: header, then one row per line (runs compressed), bottom row first."""
    lines = [f"name: {p.name}", f"tiling: {p.tiling}"]
    if p.description:
        lines.append(f"description: {p.description}")
    lines += [format_row(row) for row in p.rows]
    return "\n".join(lines) + "\n"


def row_rules(p: Pattern) -> list[tuple[list[int], list[int]]]:
    """(bottom counts, top counts) of every row's faces."""
    return [([s.bottom for s in row], [s.top for s in row]) for row in p.rows]
