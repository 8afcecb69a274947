"""KnitSpeak (the stitch-maps.com way of writing knitting patterns in words) read into a syntax
tree: rows and rounds, their numbers and side, and their instructions (stitches with counts,
``[...] N times``, ``*...; rep from * [to end | to last N sts]``, ``Knit.`` / ``Purl to last
N sts``), with the line and column of everything, so that what cannot be read is refused
where it is. knitspeak_pattern.py turns the tree into a pattern (wrong-side rows, the mapping
to our stitch types, one repeat cut out).

    Row 1 (RS): *k2, p2; rep from * to last 2 sts, k2.
    Rows 2 and 4: Purl.
    Rounds 5-9: [k2tog, yo] 4 times, k1 tbl.

Comments are parenthesised text anywhere (``(a comment)``) except a row's side, ``(RS)`` or
``[WS]``. Sizes a user types are bounded before anything is built: row numbers and counts at
most MAX_NUMBER, at most MAX_ROWS numbers per statement, brackets nested at most MAX_DEPTH, and
a row at most MAX_ROW_STITCHES stitches once its brackets are expanded (counted from the tree
while it is read, counts times repeat counts, so nothing is ever expanded to find out; a
``*...*`` repeat counts once here, and the pattern stage counts it again once its number of
repeats is known). Numbers are written with the digits 0-9 (others, such as ``١٢``, are
refused); a byte-order mark at the start of the text is dropped. ``k0`` and ``p0`` (a size of
a multi-size pattern that has none of them) are read as nothing; any other stitch written 0
times is refused at the 0. ``BO 17 sts``, ``BO all sts`` (``BO rem sts``, ``Bind off all
sts``) and ``BO`` are the bind-off (a ``bo`` stitch with its count, or a ``bo`` fill across
the row); a row of only cast-on or bind-off is the garment's border, not a pattern row
(knitspeak_pattern.ordered_rows).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from stitchmesh import interrupt
from stitchmesh.errors import StitchMeshError
from stitchmesh.stages.pattern.textformat import MAX_ROW_STITCHES

MAX_NUMBER = 10_000
MAX_ROWS = 10_000
MAX_DEPTH = 16
MAX_TEXT = 1_000_000

# stitch names -> (stitches taken from the row below, stitches made), as stitch-maps counts
# them; names are matched longest first, without regard to case
STITCHES: dict[str, tuple[int, int]] = {
    "k": (1, 1), "p": (1, 1), "k1 tbl": (1, 1), "p1 tbl": (1, 1), "k tbl": (1, 1),
    "p tbl": (1, 1), "sl1": (1, 1), "sl 1": (1, 1), "sl1 wyif": (1, 1), "sl1 wyib": (1, 1),
    "sl 1 wyif": (1, 1), "sl 1 wyib": (1, 1), "sl 1 wyif tbl": (1, 1), "sl1 wb": (1, 1),
    "yo": (0, 1), "m1": (0, 1), "m1l": (0, 1), "m1r": (0, 1), "m1lp": (0, 1), "m1rp": (0, 1),
    "incl": (0, 1), "incr": (0, 1), "inclp": (0, 1), "incrp": (0, 1),
    "kfb": (1, 2), "pfb": (1, 2), "ctr dbl inc": (1, 3),
    "ssk": (2, 1), "sssk": (3, 1), "ssp": (2, 1), "sssp": (3, 1), "sk2p": (3, 1),
    "cdd": (3, 1), "cddp": (3, 1), "sl1-k2tog-psso": (3, 1), "sl2-k1-p2sso": (3, 1),
    "s2kp": (3, 1), "cdd twisted": (3, 1),
    "cddp twisted": (3, 1), "k1 below": (1, 1), "p1 below": (1, 1), "mb": (1, 1),
    "co": (0, 1), "bo": (1, 0),
}
STITCHES.update({"bindoff": (1, 0), "sl1 wyif tbl": (1, 1), "sl1 wyib tbl": (1, 1)})
# the rest of the stitch-maps vocabulary (test-all-knames.ks): bunny ears, beads, brioche, drops,
# short rows; counts as knotty-stitch.xml gives them where it has the stitch (bed, bebd, beyo,
# bebyo, brsl, drop-st, w&t, mb), else as stitch-maps defines it
STITCHES.update({
    "bunny ears dec": (3, 2), "bunny ears back dec": (3, 2), "bunny ears yo": (3, 3),
    "bunny ears back yo": (3, 3), "kbl": (1, 1), "kbr": (1, 1), "pb": (1, 1), "pbk": (1, 1),
    "pbp": (1, 1), "pbsl": (1, 1), "sb": (0, 0), "brsl": (1, 1), "dip st": (1, 1),
    "drop st": (1, 0), "mk": (1, 1), "w&t": (0, 0),
})
# the pieces of a combined operation ("sl1-k2-psso", "yo-k2-pyo", "p3so-k1-yo-ssk"): what each
# takes and makes; "pNso" passes the Nth stitch on the left needle over the ones before it (it
# takes that stitch and makes none), "psso" / "p2sso" / "pyo" pass made stitches over (-1, -2)
_D = "([0-9])"
_PIECES = [(re.compile(rf"sl{_D}"), lambda n: (n, n)), (re.compile(rf"[kp]{_D}"), lambda n: (n, n)),
           (re.compile(rf"[kp]{_D}tog"), lambda n: (n, 1)), (re.compile(r"ssk"), lambda n: (2, 1)),
           (re.compile(r"yo"), lambda n: (0, 1)), (re.compile(r"psso|pyo"), lambda n: (0, -1)),
           (re.compile(rf"p{_D}sso"), lambda n: (0, -n)),
           (re.compile(rf"p{_D}so"), lambda n: (1, 0))]
_PIECE = r"(?:sl[0-9]|[kp][0-9]tog|[kp][0-9]|ssk|yo|psso|pyo|p[0-9]sso|p[0-9]so)"


def combined_counts(name: str) -> tuple[int, int]:
    """(in, out) of a combined operation, summed over its pieces."""
    taken = made = 0
    for piece in name.lower().split("-"):
        for pattern, counts in _PIECES:
            m = pattern.fullmatch(piece)
            if m:
                a, b = counts(int(m.group(1)) if m.groups() else 0)
                taken, made = taken + a, made + b
                break
    return taken, made
# families, matched before the names above: (pattern, name, (in, out) from the match)
FAMILIES: list[tuple[re.Pattern, callable]] = [
    # cables and twists, A/B or A/B/C stitches crossing (as many in as out)
    (re.compile(r"([0-9])/([0-9])(?:/([0-9]))?\s+(LC|RC|LPC|RPC|LT|RT|LPT|RPT|LSC|RSC|LSAC|"
                r"RSAC|LCC|RCC)\b", re.IGNORECASE),
     lambda m: (m.group(0).upper(), *[sum(int(g) for g in m.groups()[:3] if g)] * 2)),
    (re.compile(r"([0-9])/([0-9]) (purled )?(left|right) thread thru\b", re.IGNORECASE),
     lambda m: (m.group(0).lower(), int(m.group(1)) + int(m.group(2)),
                int(m.group(1)) + int(m.group(2)))),
    (re.compile(r"1-to-([0-9]) inc\b", re.IGNORECASE),
     lambda m: (m.group(0).lower(), 1, int(m.group(1)))),
    (re.compile(r"([0-9])-to-([0-9]) gather\b", re.IGNORECASE),
     lambda m: (m.group(0).lower(), int(m.group(1)), int(m.group(2)))),
    (re.compile(r"([kp])([2-9])tog( twisted)?(?![a-z])", re.IGNORECASE),
     lambda m: (m.group(0).lower(), int(m.group(2)), 1)),
    (re.compile(r"wrap ([2-9]) sts\b", re.IGNORECASE),
     lambda m: (m.group(0).lower(), int(m.group(1)), int(m.group(1)))),
    # combined operations with a pass-over in them (list-of-combined-operations)
    (re.compile(rf"(?=[a-z0-9-]*(?:psso|pyo|p[0-9]so))(?:{_PIECE}(?:-{_PIECE})+)(?![a-z0-9-])",
                re.IGNORECASE),
     lambda m: (m.group(0).lower(), *combined_counts(m.group(0)))),
]
FILLS = {"knit": "k", "purl": "p"}
# the names above as one expression, longest first, matched where the parser stands (ASCII case
# folding only; a letter right after a name makes it some other word)
_NAMES = re.compile("(?a:" + "|".join(re.escape(n) for n in sorted(STITCHES, key=len, reverse=True))
                    + r")(?![^\W\d_])", re.IGNORECASE)
_FOREIGN_DIGIT = re.compile(r"(?![0-9])\d")     # a decimal digit of another script (١, ５)
_ZERO = re.compile(r"(?<![0-9])0")
HEADER = re.compile(r"\s*(?P<word>rows?|rounds?)\s+(?P<numbers>[0-9][0-9\s,\-]*(?:and\s+[0-9]"
                    r"[0-9\s,\-]*)*)\s*(?:[(\[]\s*(?P<side>rs|ws)\s*[)\]])?\s*:", re.IGNORECASE)


class KnitSpeakError(StitchMeshError):
    """KnitSpeak text that cannot be read (its line and column named)."""


@dataclass(frozen=True)
class Stitch:
    name: str           # as in STITCHES, lower case; or "A/B LC" for a cable
    count: int          # in a row: k10 is k ten times
    line: int
    column: int


@dataclass(frozen=True)
class Group:
    items: tuple        # [ ... ] times times
    times: int
    line: int
    column: int


@dataclass(frozen=True)
class Repeat:
    items: tuple        # *...; rep from * (to_last: None to end of the row, else that many sts
    to_last: int | None  # are left after the last repeat)
    line: int
    column: int


@dataclass(frozen=True)
class Fill:
    name: str           # "k" or "p": knit or purl across (to_last stitches are left)
    to_last: int | None
    line: int
    column: int


@dataclass(frozen=True)
class Row:
    kind: str           # "row" or "round"
    numbers: tuple[int, ...]
    side: str | None    # "RS", "WS", or not said
    items: tuple
    line: int


def stitch_counts(name: str) -> tuple[int, int]:
    """(stitches taken from the row below, stitches made) of a stitch name as parsed."""
    if name in STITCHES:
        return STITCHES[name]
    for pattern, counts in FAMILIES:
        m = pattern.fullmatch(name)
        if m:
            return counts(m)[1:]
    raise KeyError(name)


def stitch_size(name: str) -> int:
    """How many stitches one stitch of this name counts for in a row's size: the most it takes
    or makes, at least one (so a row's size bounds both its work and its width)."""
    return max(1, *stitch_counts(name))


def expanded_size(items: tuple, reps: int = 1) -> int:
    """A row's size with its brackets expanded, from the tree (counts times repeat counts):
    a ``*...*`` repeat or a Knit/Purl fill is done ``reps`` times."""
    size = 0
    for it in items:
        if isinstance(it, Stitch):
            size += stitch_size(it.name) * it.count
        elif isinstance(it, Group):
            size += expanded_size(it.items, reps) * it.times
        elif isinstance(it, Repeat):
            size += expanded_size(it.items, reps) * reps
        elif isinstance(it, Fill):
            size += reps
    return size


def fail_at(message: str, path: str, line: int, column: int, fix: str) -> None:
    """Raise KnitSpeakError naming the line and column."""
    raise KnitSpeakError(message, path=path, element=f"line {line}, column {column}", fix=fix)


def strip_comments(text: str, path: str, line: int, depth: int = 0) -> tuple[str, int, int]:
    """(the line with every parenthesised comment blanked, columns kept, a row's side
    ((RS), (WS)) left in place; the comment depth at its end, for a comment that goes on to
    the next line; the column where the open comment began)."""
    out, start = list(text), 0
    for i, ch in enumerate(text):
        if depth:
            out[i] = " "
        if ch == "(":
            if depth == 0:
                start = i
            depth += 1
            out[i] = " "
        elif ch == ")":
            if depth == 0:
                fail_at("a ')' closes no comment", path, line, i + 1, "remove it")
            depth -= 1
            if depth == 0 and re.fullmatch(r"\(\s*(rs|ws)\s*\)", text[start:i + 1],
                                           re.IGNORECASE):
                out[start:i + 1] = list(text[start:i + 1])
    return "".join(out), depth, start + 1


def _number(text: str, path: str, line: int, column: int, low: int = 1) -> int:
    if len(text) > 6:                                  # bounded before int() of a long text
        fail_at(f"{text[:12]}... is too large", path, line, column, f"use at most {MAX_NUMBER}")
    value = int(text)
    if not low <= value <= MAX_NUMBER:
        fail_at(f"{value} is not a number from {low} to {MAX_NUMBER}", path, line, column,
              f"use {low} to {MAX_NUMBER}")
    return value


def row_numbers(text: str, path: str, line: int, column: int) -> tuple[int, ...]:
    """'2, 4 and 6' / '9-14' / '1,2' -> the row numbers (a range's ends included)."""
    out: list[int] = []
    starts = [0] + [sep.end() for sep in re.finditer(r",|\band\b", text)]
    for start, part in zip(starts, re.split(r",|\band\b", text)):  # each with its column
        at = column + start + len(part) - len(part.lstrip())
        part = part.strip()
        if not part:
            continue
        m = re.fullmatch(r"([0-9]+)\s*(?:-\s*([0-9]+))?", part)
        if not m:
            fail_at(f"{part!r} is not a row number or range", path, line, at,
                  "write e.g. Rows 3, 5 and 9 or Rows 3-9")
        lo = _number(m.group(1), path, line, at, low=0)     # (round 0: a cast-on)
        hi = _number(m.group(2), path, line, at + m.start(2), low=0) if m.group(2) else lo
        if hi < lo:
            fail_at(f"the range {lo}-{hi} runs backwards", path, line, column,
                  f"write {hi}-{lo}")
        if len(out) + hi - lo + 1 > MAX_ROWS:
            fail_at(f"more than {MAX_ROWS} rows in one statement", path, line, column,
                  "write fewer rows")
        out += range(lo, hi + 1)
    if len(set(out)) != len(out):
        fail_at("a row is named twice in one statement", path, line, column, "name each once")
    return tuple(out)


class _Body:
    """Recursive descent over one statement's instructions."""

    def __init__(self, text: str, path: str, line: int, offset: int):
        self.text, self.path, self.line, self.offset = text, path, line, offset
        self.i = 0

    def col(self) -> int:
        return self.offset + self.i + 1

    def skip(self) -> None:
        while self.i < len(self.text) and self.text[self.i].isspace():
            self.i += 1

    def peek(self, pattern: str) -> re.Match | None:
        self.skip()
        return re.compile(pattern, re.IGNORECASE).match(self.text, self.i)

    def take(self, pattern: str) -> re.Match | None:
        m = self.peek(pattern)
        if m:
            self.i = m.end()
        return m

    def fail(self, message: str, fix: str) -> None:
        fail_at(message, self.path, self.line, self.col(), fix)

    def items(self, depth: int, closer: str | None, in_star: bool) -> tuple[tuple, int]:
        """(the instructions up to the closer, their size expanded: expanded_size). The size
        is bounded as each instruction is read: the one that takes the row past
        MAX_ROW_STITCHES is refused where it is written."""
        if depth > MAX_DEPTH:
            self.fail(f"brackets nest more than {MAX_DEPTH} deep", "nest less")
        out: list = []
        size = 0
        while True:
            interrupt.check()
            if in_star and self.peek(r"(rep|repeat)\b"):
                return tuple(out), size
            node, grown = self.item(depth, in_star)
            if not _is_nothing(node):             # k0, p0 (and a bracket of them) are read
                out.append(node)                  # as nothing
            size += grown
            if size > MAX_ROW_STITCHES:
                fail_at(f"the row expands to more than {MAX_ROW_STITCHES} stitches here",
                        self.path, node.line, node.column, _FEWER)
            if self.take(r"[,;]"):
                continue
            if closer and self.peek(re.escape(closer)):
                return tuple(out), size
            if closer and self.i >= len(self.text):
                self.fail(f"a '{'[' if closer == ']' else closer}' is not closed",
                          f"close it with '{closer}'")
            if not closer and not in_star:
                self.skip()
                if self.i == len(self.text):
                    return tuple(out), size
            if in_star and self.peek(r"(rep|repeat)\b"):
                return tuple(out), size
            self.fail(f"expected ',' here, found {self.text[self.i:self.i + 12]!r}",
                      "separate instructions with commas")

    def _to_last(self) -> int | None:
        if self.take(r"to\s+end\b"):
            return None
        m = self.take(r"to\s+last\s+([0-9]+\s+)?(sts?)\b")
        if m:
            return (_number(m.group(1).strip(), self.path, self.line, self.offset + m.start(1) + 1)
                    if m.group(1) else 1)
        return None

    def item(self, depth: int, in_star: bool) -> tuple[object, int]:
        """(one instruction, its size expanded)."""
        self.skip()
        line, column = self.line, self.col()
        if self.take(r"\["):
            if self.peek(r"\]"):
                self.fail("an empty bracket '[]'", "put stitches in it, or leave it out")
            items, inner = self.items(depth + 1, "]", False)
            if not self.take(r"\]"):
                self.fail("a '[' is not closed", "close it with ']'")
            if self.take(r"twice\b"):
                times = 2
            else:
                m = self.take(r"([0-9]+)\s+times?\b")
                if not m:
                    self.fail("a bracket must say how many times: [k2, p2] 3 times",
                              "add N times after the ']'")
                if len(m.group(1)) > 6 or not 1 <= int(m.group(1)) <= MAX_NUMBER:
                    fail_at(f"[...] {m.group(1)} times: a repeat is done 1 to {MAX_NUMBER} "
                          "times", self.path, line, column,
                          "repeat it at least once, or leave it out")
                times = int(m.group(1))
            if inner * times > MAX_ROW_STITCHES:
                fail_at(f"[...] {times} times expands the row to {inner * times} stitches, more "
                        f"than the limit of {MAX_ROW_STITCHES}", self.path, line, column, _FEWER)
            return Group(items, times, line, column), inner * times
        if self.take(r"\*"):
            if in_star:
                self.fail("a '*' repeat inside another", "close the first one first")
            items, inner = self.items(depth + 1, None, True)
            if not self.take(r"(rep|repeat)\s+from\s+\*"):
                self.fail("a '*' repeat must end with 'rep from *'", "add 'rep from *'")
            return Repeat(items, self._to_last(), line, column), inner
        m = self.take(r"(knit|purl)\b")
        if m:
            return Fill(FILLS[m.group(1).lower()], self._to_last(), line, column), 1
        if self.take(_BIND_OFF_ALL.pattern):                          # BO all sts: the whole row
            return Fill("bo", None, line, column), 1
        st = self.stitch(line, column)
        return st, stitch_size(st.name) * st.count

    def stitch(self, line: int, column: int) -> Stitch:
        """One stitch where the parser stands (matched in place: the rest of the text is never
        copied, so a long row is read in time linear in its length)."""
        for k, (pattern, counts) in enumerate(FAMILIES):
            m = pattern.match(self.text, self.i)
            if m:
                name = counts(m)[0]
                if _ZERO.search(name):
                    self._zero(name, k, line, column)
                self.i = m.end()
                return Stitch(name, 1, line, column)
        m = _NAMES.match(self.text, self.i)
        if m:
            self.i = m.end()
            name, count = m.group(0).lower(), 1
            c = self.take(r"([0-9]+)(?!\s*(?:/|-to-))")
            if c:
                at = self.offset + c.start(1) + 1          # the number's own column
                if name not in ("k", "p") and c.group(1).strip("0") == "":
                    fail_at(f"'{m.group(0)}{c.group(1)}': only k0 and p0 are read as nothing",
                            self.path, line, at, f"leave '{m.group(0)}{c.group(1)}' out, or "
                                                 f"give it a count from 1 to {MAX_NUMBER}")
                count = _number(c.group(1), self.path, line, at, low=0 if name in ("k", "p") else 1)
                if name in ("bo", "bindoff", "co"):
                    self.take(r"(sts?|stitches)\b")       # BO 17 sts
            elif name in ("bo", "bindoff") and self.take(r"(sts?|stitches)\b"):
                fail_at(f"'{m.group(0)} sts' does not say how many", self.path, line, column,
                        "write BO N sts or BO all sts")
            return Stitch(name, count, line, column)
        rest = self.text[self.i:self.i + 200]
        word = re.match(r"[^,;\[\]*.]*", rest).group(0).strip() or rest[:1]
        fail_at(f"unknown stitch {word!r}", self.path, line, column,
              "use a stitch-maps.com name (k, p, yo, k2tog, ssk, 2/2 RC, ...)")
        raise AssertionError  # unreachable

    def _zero(self, name: str, family: int, line: int, column: int) -> None:
        """Refuse a stitch whose numbers include a 0 (0/2 RC would move no stitch)."""
        if family < 2:
            fail_at(f"'{name}' crosses no stitches over others: a cable must move a stitch",
                    self.path, line, column, "write A/B with A and B from 1 to 9 (e.g. 1/2 RC), "
                                             "or k or p for stitches that do not cross")
        fail_at(f"'{name}' takes or makes no stitch where it names 0", self.path, line, column,
                "use the numbers 1 to 9 in it")


_BIND_OFF_ALL = re.compile(r"(?:bo|bind\s*off)\s+(?:all|rem(?:aining)?)(?:\s+(?:sts?|stitches))?"
                           r"\b", re.IGNORECASE)


def _is_nothing(node: object) -> bool:
    """A stitch written with the count 0 (``k0``, ``p0``: a size of a pattern that has none),
    or a bracket of nothing else."""
    if isinstance(node, Stitch):
        return node.count == 0
    return isinstance(node, Group) and not node.items


_FEWER = (f"a row holds at most {MAX_ROW_STITCHES} stitches: write one repeat (a pattern region "
          "tiles it across), or repeat fewer times")


def parse_knitspeak(text: str, path: str = "<knitspeak>") -> list[Row]:
    """The statements of a KnitSpeak text, in order. Raises KnitSpeakError naming the line and
    column of anything it cannot read (an unknown stitch, a bracket without its count, two
    repeats 'to the end' in one row, a row named twice)."""
    if len(text) > MAX_TEXT:
        raise KnitSpeakError(f"more than {MAX_TEXT} characters", path=path,
                             fix="split the pattern")
    if text.startswith("\ufeff"):                            # a byte-order mark: not text
        text = text[1:]
    rows: list[Row] = []
    depth, opened, lines = 0, (0, 0), []
    for n, raw in enumerate(text.splitlines(), start=1):      # comments first: they may span
        was_open = depth                                      # lines
        interrupt.check()
        line, depth, column = strip_comments(raw, path, n, depth)
        if depth and not was_open:
            opened = (n, column)
        lines.append(line)
    if depth:
        fail_at("a comment '(' is never closed", path, opened[0], opened[1], "close it with ')'")
    for n, line in enumerate(lines, start=1):
        interrupt.check()
        if not line.strip() or re.match(r"\s*chart\b", line, re.IGNORECASE):
            continue
        digit = _FOREIGN_DIGIT.search(line)      # int() would read them: k١٢ is no k12
        if digit:
            fail_at(f"{digit.group(0)!r} is not one of the digits 0-9", path, n, digit.start() + 1,
                    "write numbers with the digits 0 to 9")
        m = HEADER.match(line)
        if not m:
            fail_at("expected 'Row N:' or 'Round N:' at the start of the line", path, n,
                  len(line) - len(line.lstrip()) + 1, "start each statement with Row or Round")
        kind = "round" if m.group("word").lower().startswith("round") else "row"
        numbers = row_numbers(m.group("numbers"), path, n, m.start("numbers") + 1)
        body = line[m.end():].rstrip()
        if body.endswith("."):
            body = body[:-1]
        if not body.strip():
            fail_at(f"no instructions after '{line[:m.end()].strip()}'", path, n, m.end() + 1,
                  "write the row's stitches, or Knit. / Purl.")
        parser = _Body(body, path, n, m.end())
        items, _ = parser.items(0, None, False)
        if not items:
            fail_at(f"'{line[:m.end()].strip()}' has only stitches written 0 times (k0, p0)",
                    path, n, m.end() + 1, "write the row's stitches, or leave the row out")
        variable = _variable_repeats(items)
        if len(variable) > 1:
            fail_at("two repeats in one row run to the end of it (or to its last stitches): "
                  "how far each goes is not known", path, n, variable[1].column,
                  "give all but one a count ([...] N times)")
        side = m.group("side").upper() if m.group("side") else None
        rows.append(Row(kind, numbers, side, items, n))
    return rows


def _variable_repeats(items: tuple) -> list:
    """The repeats and fills of a row that run as far as the row allows."""
    out = []
    for it in items:
        if isinstance(it, (Repeat, Fill)):
            out.append(it)
        elif isinstance(it, Group):
            out += _variable_repeats(it.items)
    return out
