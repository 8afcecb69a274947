"""The KnitSpeak reader (stages/pattern/knitspeak.py, the first part of issue 16): each
construct of the stitch-maps.com style gives its syntax tree; the shared files written by
others parse or are refused with line and column (the three known to be malformed are
refused); sizes a user types are bounded before they are used; random text only ever gives a
clean refusal."""

from __future__ import annotations

import glob
import os

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import shared_file
from stitchmesh.stages.pattern.knitspeak import (MAX_DEPTH, Fill, Group, KnitSpeakError, Repeat,
                                                 Stitch, parse_knitspeak, stitch_counts)


def one(text: str):
    (row,) = parse_knitspeak(text)
    return row


def flat(items):
    """(name, count) of the stitches, brackets and repeats shown by kind."""
    out = []
    for it in items:
        if isinstance(it, Stitch):
            out.append((it.name, it.count))
        elif isinstance(it, Group):
            out.append(("[", it.times, flat(it.items)))
        elif isinstance(it, Repeat):
            out.append(("*", it.to_last, flat(it.items)))
        elif isinstance(it, Fill):
            out.append(("fill", it.name, it.to_last))
    return out


def test_row_numbers_sides_and_kinds():
    assert one("Rows 2, 4 and 6: Purl.").numbers == (2, 4, 6)
    assert one("Round 9-14: Knit.").numbers == tuple(range(9, 15))
    assert one("Rows 3, 5, and 9 (WS): k1.").side == "WS"
    assert one("Row 1,2 [RS]: k2.").numbers == (1, 2)
    r = one("Round 0: CO 5.")                         # a cast-on round
    assert r.kind == "round" and r.numbers == (0,) and flat(r.items) == [("co", 5)]


def test_stitches_counts_brackets_and_repeats():
    r = one("Row 1 (RS): k 10, p1, k2tog, [k2, [yo, ssk] 3 times] twice, 2/2 RC, k1 tbl.")
    assert flat(r.items) == [("k", 10), ("p", 1), ("k2tog", 1),
                             ("[", 2, [("k", 2), ("[", 3, [("yo", 1), ("ssk", 1)])]),
                             ("2/2 RC", 1), ("k1 tbl", 1)]
    r = one("Row 3: *k2, p2; rep from * to last 2 sts, k2.")
    assert flat(r.items) == [("*", 2, [("k", 2), ("p", 2)]), ("k", 2)]
    r = one("Round 2: *K1, ctr dbl inc, k6, repeat from *.")
    assert flat(r.items) == [("*", None, [("k", 1), ("ctr dbl inc", 1), ("k", 6)])]
    r = one("Row 3 : ssk, Knit to last 2 sts,  k2tog  . ")
    assert flat(r.items) == [("ssk", 1), ("fill", "k", 2), ("k2tog", 1)]


def test_comments_are_left_out_wherever_they_are():
    rows = parse_knitspeak("(A title)\nRow 1 (RS) : k 10, (a comment) p1 .\n(a comment\n"
                           "over two lines)\nRow 2: Purl.")
    assert [flat(r.items) for r in rows] == [[("k", 10), ("p", 1)], [("fill", "p", None)]]
    assert rows[0].side == "RS" and rows[1].line == 5


def test_each_stitch_takes_and_makes_what_stitch_maps_says():
    for name, counts in {"k": (1, 1), "yo": (0, 1), "k2tog": (2, 1), "ssk": (2, 1),
                         "k3tog": (3, 1), "sk2p": (3, 1), "cdd": (3, 1), "kfb": (1, 2),
                         "m1l": (0, 1), "m1r": (0, 1), "p2tog": (2, 1), "ssp": (2, 1),
                         "k1 tbl": (1, 1), "p1 tbl": (1, 1), "sl1": (1, 1),
                         "2/2 RC": (4, 4), "3/3 LC": (6, 6), "1/1/1 LPC": (3, 3),
                         "1-to-4 inc": (1, 4), "5-to-3 gather": (5, 3)}.items():
        assert stitch_counts(name) == counts, name


@pytest.mark.parametrize("text, where, words", [
    ("Row 1 : [k5] 0 times .", "column 9", "0 times"),
    ("Row 1 : Knit to last 10 sts, Purl to last st, k .", "column", "two repeats"),
    ("Row 1 (WS) : K2tog, K1, *slip 3 wyib, K2, repeat from * .", "column 26", "slip 3 wyib"),
    ("Row 1: [k2, p2.", "line 1", "not closed"),
    ("Row 1: [] twice.", "column", "empty bracket"),
    ("Row 1: k2 p2.", "column 11", "expected ','"),
    ("Row 1: .", "column 7", "no instructions"),
    ("k2, p2.", "line 1, column 1", "Row N:"),
    ("Row 5-3: k.", "line 1", "backwards"),
    ("Row 1: k99999999999999999999.", "line 1", "too large"),
    ("Row 1: (an open comment\nRow 2: k.", "line 1, column 8", "never closed"),
    ("Row 1: *k2, *p2, rep from *.", "column", "inside another"),
])
def test_bad_text_is_refused_with_line_and_column(text, where, words):
    with pytest.raises(KnitSpeakError) as info:
        parse_knitspeak(text, "x.ks")
    assert "x.ks" in str(info.value) and where in str(info.value) and words in str(info.value)
    assert info.value.fix


def test_brackets_nest_only_so_deep():
    deep = "Row 1: " + "[" * (MAX_DEPTH + 2) + "k" + "] twice" * (MAX_DEPTH + 2) + "."
    with pytest.raises(KnitSpeakError, match="nest more than"):
        parse_knitspeak(deep)


def test_the_shared_files_parse_or_are_refused_with_line_and_column():
    """Every file in knitspeak-hkleiros (written by others): parsed, or refused naming its
    line and column; the three known to be malformed are refused; the two the issue puts on
    garments parse."""
    folder = os.path.dirname(shared_file("knitspeak-hkleiros", "horseshoe-lace.ks"))
    paths = sorted(glob.glob(os.path.join(folder, "*.ks"))
                   + glob.glob(os.path.join(folder, "rep", "*.ks")))
    assert len(paths) >= 30
    refused = {}
    for path in paths:
        name = os.path.relpath(path, folder)
        try:
            parse_knitspeak(open(path, encoding="utf-8").read(), name)
        except KnitSpeakError as err:
            assert f"{name}: line " in str(err) and ", column " in str(err)
            refused[name] = str(err)
    for name in ("loop-example.ks", "quilt-pillow.ks", os.path.join("rep", "zero-times-test.ks")):
        assert name in refused, name
    for name in ("horseshoe-lace.ks", "baby-cable-hoodie.ks"):
        assert name not in refused, refused.get(name)
    rows = parse_knitspeak(open(os.path.join(folder, "horseshoe-lace.ks")).read())
    assert [r.numbers for r in rows] == [(k,) for k in range(1, 9)]
    assert [r.side for r in rows] == ["RS", "WS"] * 4


ALPHABET = st.sampled_from(list("RowRundKPkp0123456789 ,;.:*[]()-/ \n") + ["Row 1: ", "rep from *",
                            " times", "twice", "to last ", " sts", "k2tog", "2/2 RC", "(RS)",
                            "p0", "k0", "BO ", "BO all sts", "bind off all", "1/1 LSC", "2/1 RPC"])


@settings(max_examples=300, deadline=None)
@given(st.lists(ALPHABET, max_size=60).map("".join))
def test_random_text_is_parsed_or_cleanly_refused(text):
    try:
        rows = parse_knitspeak(text)
    except KnitSpeakError as err:
        assert ": line " in str(err) and ", column " in str(err)   # (60 tokens: never too long)
        return
    for r in rows:
        assert all(0 <= n <= 10_000 for n in r.numbers)


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=200))
def test_any_text_at_all_is_parsed_or_cleanly_refused(text):
    try:
        parse_knitspeak(text)
    except KnitSpeakError:
        pass
