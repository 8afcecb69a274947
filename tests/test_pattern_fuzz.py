"""Hostile pattern text: property-based tests (hypothesis) and a bounded, seeded fuzz run over
mutations of every library pattern. Every input either parses or is refused with ConfigError
naming its line and column, quickly; nothing else escapes, and sizes are bounded before they
are expanded."""

from __future__ import annotations

import os
import random
import re
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stitchmesh.catalog import load_catalog
from stitchmesh.errors import ConfigError
from stitchmesh.stages.pattern.library import PatternLibrary, read_text
from stitchmesh.stages.pattern.textformat import (MAX_REPEAT, MAX_ROW_STITCHES, format_pattern,
                                                  parse_pattern)

CATALOG = load_catalog()
LIBRARY = PatternLibrary(CATALOG)
WHERE = re.compile(r"line (\d+), column (\d+)")
ALPHABET = list("kpyd0123456789()@+-fb*_ \t\n#:") + ["k2tog", "name:", "tiling:", "\u00e9", "\x00"]


def refused_properly(text: str, err: ConfigError) -> None:
    """A refusal names the file and, for an error on a line, a line and column inside the text."""
    assert err.path == "fuzz.pattern" and err.fix
    if err.element and err.element.startswith("line"):
        line, column = (int(x) for x in WHERE.fullmatch(err.element).groups())
        lines = text.split("\n")
        assert 1 <= line <= len(lines) and 1 <= column <= len(lines[line - 1]) + 1


def parse_or_refuse(text: str) -> str:
    t0 = time.perf_counter()
    try:
        parse_pattern(text, CATALOG, "fuzz.pattern")
        outcome = "parsed"
    except ConfigError as err:
        refused_properly(text, err)
        outcome = "refused"
    assert time.perf_counter() - t0 < 2.0, "a pattern text took over 2 s to parse or refuse"
    return outcome


@settings(max_examples=300, deadline=2000, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.sampled_from(ALPHABET), max_size=80).map("".join))
def test_any_text_parses_or_is_refused_with_line_and_column(text):
    parse_or_refuse(text)


@settings(max_examples=200, deadline=2000)
@given(st.text(max_size=200))
def test_any_unicode_parses_or_is_refused_with_line_and_column(text):
    parse_or_refuse(text)


@settings(max_examples=100, deadline=2000)
@given(st.integers(min_value=0, max_value=10 ** 30), st.sampled_from(["k{}", "(k p){}", "k_1*{}"]))
def test_repeat_counts_are_bounded_before_expansion(count, form):
    text = form.format(count) + "\n"
    width = count * (2 if form.startswith("(") else 1)
    if 1 <= count <= MAX_REPEAT and width <= MAX_ROW_STITCHES:
        assert parse_pattern(text, CATALOG).width == width
    else:
        with pytest.raises(ConfigError, match="line 1"):
            parse_pattern(text, CATALOG)


ONE_ONE = [n for n in ("k", "p", "k_1", "p_-1") if n in CATALOG]


@settings(max_examples=100, deadline=2000)
@given(st.integers(1, 6), st.lists(st.lists(st.sampled_from(ONE_ONE), min_size=1, max_size=1),
                                   min_size=1, max_size=5))
def test_written_patterns_round_trip_through_their_text(width, rows):
    text = "".join(" ".join(row * width) + "\n" for row in rows)
    p = parse_pattern(text, CATALOG)
    again = parse_pattern(format_pattern(p), CATALOG)
    assert [[s.name for s in r] for r in again.rows] == [[s.name for s in r] for r in p.rows]


def mutations(text: str, rng: random.Random, n: int) -> list[bytes]:
    """n seeded mutations of a pattern text, as bytes (some not UTF-8)."""
    out = []
    pieces = ["999999999", "(", ")", "@+128f", "@+0f", "*0", "#", "\n", "\xff", "k" * 200,
              "tiling: half\n", ")99999999999999999999", "name:", "  ", "d213k", "\t"]
    for _ in range(n):
        data = bytearray(text.encode())
        for _ in range(rng.randint(1, 4)):
            kind = rng.randrange(5)
            pos = rng.randrange(len(data) + 1)
            if kind == 0 and data:
                del data[pos:pos + rng.randint(1, 8)]
            elif kind == 1:
                data[pos:pos] = rng.choice(pieces).encode("utf-8", "surrogateescape")
            elif kind == 2:
                data[pos:pos] = bytes([rng.randrange(256)])
            elif kind == 3 and data:
                lines = bytes(data).split(b"\n")
                k = rng.randrange(len(lines))
                lines.insert(k, lines[k])
                data = bytearray(b"\n".join(lines))
            else:
                data[pos:pos] = str(rng.randrange(10 ** rng.randint(1, 12))).encode()
        out.append(bytes(data))
    return out


def test_bounded_fuzz_run_over_the_library(tmp_path):
    rng = random.Random(20261216)
    counts = {"cases": 0, "parsed": 0, "refused": 0}
    path = tmp_path / "fuzz.pattern"
    for name, source in sorted(LIBRARY.names().items()):
        text = read_text(source)
        for data in mutations(text, rng, 150):
            path.write_bytes(data)
            counts["cases"] += 1
            t0 = time.perf_counter()
            try:
                parse_pattern(read_text(str(path)), CATALOG, "fuzz.pattern")
                counts["parsed"] += 1
            except ConfigError as err:
                err.path = "fuzz.pattern" if err.path == str(path) else err.path
                refused_properly(data.decode("utf-8", "replace"), err)
                counts["refused"] += 1
            assert time.perf_counter() - t0 < 2.0, (name, data[:80])
    print(f"pattern fuzz: {counts['cases']} cases, {counts['parsed']} parsed, "
          f"{counts['refused']} refused, 0 crashes")
    assert counts["cases"] >= 150 * len(LIBRARY.names()) and counts["refused"] > counts["cases"] / 4


@pytest.mark.parametrize("text, words", [
    ("()\n", "the row has no stitches"),
    ("(" * 40 + "k" + ")" * 40 + "\n", "nest more than 16 deep"),
    ("(k p)0000000000002\n", None),
    ("k@+00002f k@+00002f k@-00002b k@-00002b\n", None),
    ("\ufeffname: x\nk2 p2\n", None),
])
def test_edge_cases_of_the_text_format(text, words):
    if words is None:
        parse_pattern(text, CATALOG, "fuzz.pattern")
    else:
        with pytest.raises(ConfigError, match=words):
            parse_pattern(text, CATALOG, "fuzz.pattern")


def test_non_utf8_bytes_are_refused_at_their_line_and_column(tmp_path):
    path = tmp_path / "bad.pattern"
    path.write_bytes(b"k p\nk \xff p\n")
    with pytest.raises(ConfigError, match=r"line 2, column 3") as info:
        read_text(str(path))
    assert "0xff" in str(info.value) and str(path) in str(info.value)
    assert os.path.exists(path)
