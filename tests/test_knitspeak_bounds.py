"""KnitSpeak sizes bounded before anything is expanded (issue 27, item 10): a row's size is
counted from the syntax tree while it is read (counts times repeat counts) and refused at the
bracket or stitch that passes MAX_ROW_STITCHES; the pattern stage sizes every row from the
stitch counts before making faces; the repeat search does a bounded number of passes; a
SIGTERM stops a --check of the largest pattern the limits allow; a cable must move a stitch,
numbers are written with the digits 0-9, and a byte-order mark is accepted."""

from __future__ import annotations

import re
import signal
import subprocess

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import run_tool, shared_file, tool
from stitchmesh.catalog import load_catalog
from stitchmesh.stages.pattern import knitspeak, knitspeak_pattern as kp
from stitchmesh.stages.pattern.knitspeak import (KnitSpeakError, expanded_size, parse_knitspeak,
                                                 stitch_size)
from stitchmesh.stages.pattern.textformat import MAX_ROW_STITCHES, format_row

CATALOG = load_catalog()


def refusal(text: str, repeats: int = 0) -> str:
    with pytest.raises(KnitSpeakError) as err:
        kp.knitspeak_pattern(text, CATALOG, "t.ks", "t", repeats)
    return str(err.value)


@pytest.fixture
def no_expansion(monkeypatch):
    """Any expansion of a row into single stitches, or any row made into faces, fails the
    test."""
    def refuse(*args, **kwargs):
        raise AssertionError("a row was expanded")
    monkeypatch.setattr(kp, "_tokens", refuse)
    monkeypatch.setattr(kp, "row_faces", refuse)


# --- refused before expanding -------------------------------------------------------------
def test_ten_nested_brackets_of_ten_are_refused_at_the_bracket_that_passes_the_limit(
        no_expansion):
    text = "Row 1: " + "[" * 10 + "k1" + "] 10 times" * 10 + "."
    # the brackets open at columns 8..17; the innermost five make 10 ** 5 stitches
    assert refusal(text) == ("t.ks: line 1, column 13: [...] 10 times expands the row to "
                             "100000 stitches, more than the limit of 10000\n  fix: a row holds "
                             "at most 10000 stitches: write one repeat (a pattern region tiles "
                             "it across), or repeat fewer times")


def test_four_brackets_of_ten_thousand_are_refused_at_the_second(no_expansion):
    text = "Row 1: " + "[" * 4 + "k1" + "] 10000 times" * 4 + "."
    assert refusal(text).startswith("t.ks: line 1, column 10: [...] 10000 times expands the row "
                                    "to 100000000 stitches")


def test_a_row_of_200000_stitches_is_refused_at_the_one_past_the_limit(monkeypatch,
                                                                       no_expansion):
    """Reading stops at the 10,001st stitch: the other 189,999 are never looked at."""
    read = []
    stitch = knitspeak._Body.stitch
    monkeypatch.setattr(knitspeak._Body, "stitch",
                        lambda self, line, column: read.append(column) or stitch(self, line,
                                                                                  column))
    text = "Row 1: " + ", ".join(["k1"] * 200_000) + ".\nRow 2: Purl."
    message = refusal(text)
    column = len("Row 1: ") + 1 + 4 * MAX_ROW_STITCHES        # "k1, " is four characters
    assert message.startswith(f"t.ks: line 1, column {column}: the row expands to more than "
                              "10000 stitches here")
    assert len(read) == MAX_ROW_STITCHES + 1


def test_a_stitch_counted_past_the_limit_is_refused_where_it_is(no_expansion):
    """kfb makes two stitches: kfb5001 counts for 10002."""
    assert refusal("Row 1: k2, kfb5001.").startswith("t.ks: line 1, column 12: the row expands "
                                                     "to more than 10000 stitches here")


def test_rows_widened_by_the_rows_below_are_refused_before_any_face_is_made(no_expansion):
    """Every kfb row doubles the width: row 14 of a first row one stitch wide would take
    8192 stitches and make 16384; the counts alone refuse it."""
    text = "\n".join(f"Row {n}: *kfb; rep from *." for n in range(1, 16))
    assert refusal(text).startswith("t.ks: line 14, column 9: row 14 expands to 16384 stitches "
                                    "with its repeat done 8192 times, more than the limit")


def test_a_pattern_past_a_million_stitches_is_refused_before_any_face_is_made(no_expansion):
    message = refusal("Rows 1-101: k10000.", repeats=1)
    assert message.startswith("t.ks: line 1, column 1: the rows up to row 101 expand to 1010000 "
                              "stitches, more than the limit of 1000000 for a pattern")


def test_a_statement_naming_many_rows_is_worked_on_once(monkeypatch, no_expansion):
    """Rows 1-10000 of 10,000 stitches each: refused as past a million stitches at row 101,
    its stitches checked once for each side and its sides worked out once, not once a row
    (which was 10,000 x 10,000 steps)."""
    checked, sided = [], []
    check, sides = kp._check_stitches, kp._sides
    monkeypatch.setattr(kp, "_check_stitches", lambda *a: checked.append(a[1]) or check(*a))
    monkeypatch.setattr(kp, "_sides", lambda rows, path: sided.extend(rows) or sides(rows, path))
    message = refusal("Rows 1-10000: " + ", ".join(["k1"] * 10_000) + ".")
    assert message.startswith("t.ks: line 1, column 1: the rows up to row 101 expand to "
                              "1010000 stitches")
    assert sorted(checked) == ["RS", "WS"] and len(sided) == 1     # once for each side


def test_the_stage_refuses_with_one_line_and_exit_2(tmp_path):
    path = tmp_path / "nested.ks"
    path.write_text("Row 1: " + "[" * 10 + "k1" + "] 10 times" * 10 + ".\n")
    res = run_tool("stitchmesh-pattern", "--check", str(path))
    assert res.returncode == 2, res.stderr
    assert "line 1, column 13: [...] 10 times expands the row" in res.stderr
    assert "Traceback" not in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["nested.ks"]


# --- the phases stay bounded --------------------------------------------------------------
def horseshoe_swapped() -> str:
    """The shared horseshoe lace with rows 5 and 6 swapped and a k3 worked twice in row 7:
    its row 7 takes 13 stitches, its other rows 10, so no repeat of 10 is cut out of it (the
    old search tried every cut of every width against every row: minutes)."""
    rows = [line for line in open(shared_file("knitspeak-hkleiros", "horseshoe-lace.ks"),
                                  encoding="utf-8").read().splitlines() if line.startswith("Row")]
    heads, bodies = zip(*(r.split(":", 1) for r in rows))
    bodies = list(bodies)
    bodies[4], bodies[5] = bodies[5], bodies[4]
    bodies[6] = bodies[6].replace("k3, repeat", "k3, k3, repeat")
    return "\n".join(f"{h}:{b}" for h, b in zip(heads, bodies)) + "\n"


def test_the_swapped_horseshoe_lace_ends_with_a_refusal_after_bounded_work(monkeypatch):
    built, passes = [], []
    row_faces, one_pass = kp.row_faces, kp._pass
    monkeypatch.setattr(kp, "row_faces", lambda *a, **k: built.append(a[1]) or row_faces(*a, **k))
    monkeypatch.setattr(kp, "_pass", lambda *a, **k: passes.append(a[2]) or one_pass(*a, **k))
    assert refusal(horseshoe_swapped()).startswith("t.ks: line 1: the rows do not repeat every "
                                                   "10 stitches in step")
    assert 0 < len(built) <= 8 * kp._MAX_BUILDS             # eight rows, at most 8 widths
    assert len(passes) <= 4 * kp._SEARCH                    # at most 4 widths are cut


def test_a_pass_is_worked_out_once_for_each_start_modulo_the_period(monkeypatch):
    """The shared horseshoe lace is cut out as before (10 x 8); no start of a pass through
    its rows is worked out twice."""
    passes = []
    one_pass = kp._pass
    monkeypatch.setattr(kp, "_pass", lambda *a, **k: passes.append(a[2]) or one_pass(*a, **k))
    text = open(shared_file("knitspeak-hkleiros", "horseshoe-lace.ks"), encoding="utf-8").read()
    p = kp.knitspeak_pattern(text, CATALOG, "t.ks", "t")
    assert (p.width, p.height) == (10, 8)
    assert passes and len(passes) == len(set(passes))


def test_sigterm_stops_a_check_of_the_largest_pattern_the_limits_allow(tmp_path):
    """100 rows of 10,000 stitches (a million, the limit), whose eyelet moves along: SIGTERM
    sent once its faces are being made stops it with 143."""
    path = tmp_path / "largest.ks"
    path.write_text("".join(f"Row {n}: *k{n + 1}, yo, k2tog, k{1996 - n}; rep from *.\n"
                            for n in range(1, 101)))
    proc = subprocess.Popen([tool("stitchmesh-pattern"), "-v", "--check", str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if "making the faces of 100 rows, 1000000 stitches in all" in line:
            break
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=300)
    err = "".join(seen) + err
    assert proc.returncode == 143, err
    assert "interrupted by SIGTERM" in err and "Traceback" not in err
    assert out == ""


# --- cables, digits, byte-order mark ------------------------------------------------------
@pytest.mark.parametrize("stitch", ["0/2 RC", "2/0 LC", "0/1 LPC", "0/1 left thread thru"])
def test_a_cable_must_move_a_stitch(stitch):
    message = refusal(f"Round 1: {stitch}, k2.")
    assert message.startswith(f"t.ks: line 1, column 10: '{stitch}' crosses no stitches over "
                              "others: a cable must move a stitch")


def test_a_cable_that_moves_stitches_is_still_read():
    (row,) = parse_knitspeak("Round 1: 1/2 RC, k2.")
    assert [(s.name, s.count) for s in row.items] == [("1/2 RC", 1), ("k", 2)]


@pytest.mark.parametrize("text, column, digit", [
    ("Row 1: k\u0661\u0662.", 9, "\u0661"),          # Arabic-Indic 1 2
    ("Row 1: k\uff12.", 9, "\uff12"),                # fullwidth 2
    ("Row \u0967: k2.", 5, "\u0967"),                # Devanagari 1 in the row number
    ("Row 1: [k1] \u0663 times.", 13, "\u0663"),
])
def test_digits_of_other_scripts_are_refused_where_they_are(text, column, digit):
    with pytest.raises(KnitSpeakError) as err:
        parse_knitspeak(text, "t.ks")
    assert str(err.value).startswith(f"t.ks: line 1, column {column}: {digit!r} is not one of "
                                     "the digits 0-9")


def test_other_digits_in_a_comment_are_left_alone():
    (row,) = parse_knitspeak("Row 1: k2 (\u0661\u0662 in Arabic).")
    assert [(s.name, s.count) for s in row.items] == [("k", 2)]


def test_a_byte_order_mark_at_the_start_is_accepted(tmp_path):
    text = "Row 1 (RS): *k2, p2; rep from *.\nRow 2 (WS): *k2, p2; rep from *.\n"
    with_mark = kp.knitspeak_pattern("\ufeff" + text, CATALOG, "t.ks", "t")
    assert [format_row(r) for r in with_mark.rows] == [
        format_row(r) for r in kp.knitspeak_pattern(text, CATALOG, "t.ks", "t").rows]
    path = tmp_path / "rib.ks"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    res = run_tool("stitchmesh-pattern", "--check", str(path))
    assert res.returncode == 0, res.stderr
    assert res.stdout == f"{path}: 4 stitches x 2 rows, ok\n"


# --- any accepted row is within the limit ---------------------------------------------------
NAMES = ["k", "p", "yo", "kfb", "k2tog", "ctr dbl inc", "2/2 RC", "sk2p"]


def trees(depth: int):
    """(KnitSpeak items text, its size expanded by the test's own count)."""
    stitch = st.tuples(st.sampled_from(NAMES), st.integers(1, 10_000)).map(
        lambda t: (t[0] + (str(t[1]) if t[0] in ("k", "p") else ""),
                   stitch_size(t[0]) * (t[1] if t[0] in ("k", "p") else 1)))
    if depth == 0:
        return stitch
    bracket = st.tuples(st.lists(trees(depth - 1), min_size=1, max_size=3),
                        st.sampled_from([1, 2, 3, 10, 99, 100, 1000, 5000, 10_000])).map(
        lambda t: (f"[{', '.join(x for x, _ in t[0])}] {t[1]} times",
                   sum(n for _, n in t[0]) * t[1]))
    return st.one_of(stitch, bracket)


@settings(max_examples=300, deadline=None)
@given(st.lists(trees(3), min_size=1, max_size=4))
def test_a_row_is_accepted_exactly_when_its_expanded_size_is_within_the_limit(items):
    size = sum(n for _, n in items)
    text = "Round 1: " + ", ".join(x for x, _ in items) + "."
    try:
        (row,) = parse_knitspeak(text, "t.ks")
    except KnitSpeakError as exc:
        assert size > MAX_ROW_STITCHES, str(exc)
        assert "a row holds at most 10000 stitches" in str(exc)
        return
    assert size <= MAX_ROW_STITCHES
    assert expanded_size(row.items) == size
    tokens: list = []
    kp._tokens(row.items, 1, tokens)
    assert sum(stitch_size(name) for name, _, _ in tokens) == size <= MAX_ROW_STITCHES


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 4), st.integers(1, 3000), st.integers(1, 60), st.integers(1, 60),
       st.sampled_from([1, 2, 5, 50, 100, 200]), st.integers(1, 64))
def test_whole_rows_are_made_exactly_when_they_are_within_the_limit(height, edge, knits, purls,
                                                                    times, repeats):
    """Rows kept whole with ``repeats`` copies of their *...*: made when every row's size
    expanded (edges and repeats) is within 10000, each row then that wide; else refused by
    line and column, before any face is made."""
    text = (f"Rows 1-{height}: k{edge}, *[k{knits}, p{purls}] {times} times; rep from * to last "
            f"{edge} sts, k{edge}.")
    unit = times * (knits + purls)
    once, size = 2 * edge + unit, 2 * edge + repeats * unit
    try:
        p = kp.knitspeak_pattern(text, CATALOG, "t.ks", "t", repeats)
    except KnitSpeakError as exc:
        assert size > MAX_ROW_STITCHES, str(exc)
        star = len(f"Rows 1-{height}: k{edge}, ") + 1
        if once <= MAX_ROW_STITCHES:        # read: refused once its repeats are counted, at '*'
            assert str(exc).startswith(f"t.ks: line 1, column {star}: row 1 expands to {size} "
                                       f"stitches with its repeat done {repeats} times"), str(exc)
        else:                               # refused while it is read, by line and column
            assert re.match(r"t\.ks: line 1, column [0-9]+: ", str(exc)), str(exc)
            assert "a row holds at most 10000 stitches" in str(exc)
        return
    assert size <= MAX_ROW_STITCHES
    assert [sum(s.bottom for s in row) for row in p.rows] == [size] * height
