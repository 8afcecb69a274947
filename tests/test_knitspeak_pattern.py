"""KnitSpeak made into our patterns and back (stages/pattern/knitspeak_pattern.py, issue 16):
each stitch's face seen from the front on right- and wrong-side rows, yarn-overs joined to a
neighbour, cables onto cable edges, one period cut out of a repeat, the refusals; stitch
counts against knotty-stitch.xml (written by others); parse, export, parse gives the same
pattern (hypothesis), and random text is only ever refused cleanly."""

from __future__ import annotations

import glob
import os
import xml.etree.ElementTree as ET

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import shared_file
from stitchmesh.catalog import load_catalog
from stitchmesh.errors import StitchMeshError
from stitchmesh.stages.pattern.knitspeak import (KnitSpeakError, Stitch, Group, Repeat,
                                                 parse_knitspeak, stitch_counts)
from stitchmesh.stages.pattern.knitspeak_export import format_knitspeak
from stitchmesh.stages.pattern.knitspeak_pattern import knitspeak_pattern, row_faces
from stitchmesh.stages.pattern.library import PatternLibrary
from stitchmesh.stages.pattern.textformat import format_row

CATALOG = load_catalog()


def pattern(text: str, repeats: int = 0):
    return knitspeak_pattern(text, CATALOG, "t.ks", "t", repeats)


def rows_text(text: str, repeats: int = 0) -> list[str]:
    return [format_row(r) for r in pattern(text, repeats).rows]


def faces(row: str, side: str) -> str:
    """A single row's faces seen from the front, as our pattern text."""
    (statement,) = parse_knitspeak(f"Row 1: {row}.")
    out = row_faces(statement, 1, side, "t.ks")
    return " ".join(f.type_name() + (f"@{f.shift:+d}{'f' if f.order > 0 else 'b'}"
                                     if f.shift else "") for f in out)


def test_right_side_rows_read_right_to_left_from_the_front():
    assert faces("k2, p2", "RS") == "p p k k"
    assert faces("k2, p2", "WS") == "p p k k"          # WS: left to right, k seen as p
    assert rows_text("Row 1 (RS): k4.\nRow 2 (WS): k4.") == ["k4", "p4"]      # garter
    assert rows_text("Row 1 (RS): k4.\nRow 2 (WS): p4.") == ["k4", "k4"]      # stockinette
    assert rows_text("Rows 1 and 3: Knit.\nRows 2 and 4: Purl.") == ["k"] * 4  # sides by parity


def test_decreases_lean_the_same_way_on_both_sides():
    """k2tog leans right (d12k) and ssk left (d21k); worked from the wrong side p2tog shows as
    k2tog and ssp as ssk, the usual chart equivalences; a WS k2tog is a purl decrease."""
    assert faces("k2tog", "RS") == "d12k" and faces("ssk", "RS") == "d21k"
    assert faces("p2tog", "WS") == "d12k" and faces("ssp", "WS") == "d21k"
    assert faces("k2tog", "WS") == faces("p2tog", "RS") == "d21p"
    assert faces("k3tog", "RS") == "d123k" and faces("sssk", "RS") == "d321k"
    assert faces("cdd", "RS") == "d213k" and faces("sk2p", "RS") == "d312k"


def test_made_loops_join_a_neighbour():
    assert faces("k1, yo", "RS") == "yk"               # the yo is worked after, on the left
    assert faces("yo, k1", "RS") == "ky"
    assert faces("k2tog, yo, k1", "RS") == "ky d12k"   # a decrease takes none: the next k does
    assert faces("k1, yo, k1", "RS") == "k yk"         # joins the stitch worked before it
    assert faces("yo, k1, yo, k2tog", "RS") == "d12ky ky"   # no face makes three loops
    assert faces("k1, m1l", "RS") == "k_-1k" and faces("k1, m1r", "RS") == "k_1k"
    assert faces("kfb", "RS") == "pk" and faces("kfb", "WS") == "pk"
    assert faces("1-to-3 inc", "RS") == "kyk" and faces("ctr dbl inc", "RS") == "kkk"
    assert faces("pfb", "RS") == "kp"
    assert faces("p1, yo", "WS") == "ky"               # WS: left to right, p seen as k


def test_a_decrease_takes_a_yarn_over_only_where_no_plain_stitch_can():
    """The eyelet row: each k2tog and its yo are one 2-2 face; worked from the wrong side as
    p2tog, yo it shows as k2tog with the yarn-over on its right. Beside a plain stitch the
    yarn-over joins that one instead."""
    assert rows_text("Round 1: *k2tog, yo; rep from *.") == ["d12yk"]
    assert rows_text("Row 1 (RS): *k2tog, yo; rep from *.\nRow 2 (WS): *p2tog, yo; rep from *."
                     ) == ["d12yk", "d12ky"]
    assert faces("k2tog, yo, k1", "RS") == "ky d12k"
    assert faces("k3tog, yo, ssk, yo, k1", "RS") == "ky d21k d123yk"


def test_twisted_and_slipped_stitches():
    assert faces("k1 tbl", "RS") == "k_1" and faces("k1 tbl", "WS") == "p_1"
    assert faces("sl1 wyib", "RS") == "s" and faces("sl1 wyif", "WS") == "s"
    with pytest.raises(KnitSpeakError, match="sl1 wyif' on a RS row"):
        faces("sl1 wyif", "RS")


def test_cables_become_cable_edges():
    """A right cross carries the left loops right in front; a left cross behind. A purl cross
    purls the stitches that pass behind. From the wrong side the same crossing shows purled."""
    assert faces("2/2 RC", "RS") == "k@+2f k@+2f k@-2b k@-2b"
    assert faces("2/2 LC", "RS") == "k@+2b k@+2b k@-2f k@-2f"
    assert faces("2/2 RPC", "RS") == "p@+2f p@+2f k@-2b k@-2b"
    assert faces("2/2 LPC", "RS") == "k@+2b k@+2b p@-2f p@-2f"
    # A/B: the A stitches cross in front (knotty-stitch.xml, rc-1/2: "slip next 2 stitches onto
    # cable needle and hold at back, knit next stitch, knit 2 stitches from cable needle")
    assert faces("1/2 RC", "RS") == "k@+2f k@-1b k@-1b"      # 2 held behind, 1 crosses over them
    assert faces("2/1 RC", "RS") == "k@+1f k@+1f k@-2b"      # 1 held behind, 2 cross over it
    assert faces("2/2 RC", "WS") == "p@+2f p@+2f p@-2b p@-2b"
    p = pattern("Round 1: *p2, 2/2 RC, p2; rep from *.\nRound 2: *p2, k4, p2; rep from *.")
    assert p.has_cables and format_row(p.rows[0]) == "p2 k@+2f*2 k@-2b*2 p2"


def test_one_period_cut_out_or_whole_rows_kept():
    text = ("Row 1 (RS): *k2, p2; rep from * to last 2 sts, k2.\n"
            "Row 2 (WS): *p2, k2; rep from * to last 2 sts, p2.")
    assert rows_text(text) == ["p2 k2", "p2 k2"]                      # the 4-stitch rib
    assert rows_text(text, repeats=2) == ["k2 p2 k2 p2 k2"] * 2       # 2 repeats and the edge
    p = pattern("Round 1: *k1, yo, k2tog, k3; rep from *.\nRound 2: Knit.")
    assert (p.width, p.height) == (6, 2) and p.changes_topology


def test_horseshoe_lace_from_the_shared_folder():
    """Multiple of 10 plus 1: the edge stitch is left out, the k3tog of every right-side row
    stays in one column (the lace's spine) and every row takes what the one below gives."""
    path = shared_file("knitspeak-hkleiros", "horseshoe-lace.ks")
    p = knitspeak_pattern(open(path).read(), CATALOG, path, "horseshoe")
    assert (p.width, p.height) == (10, 8)
    columns = []
    for row in p.rows[::2]:
        x = 0
        for s in row:
            if s.name == "d123k":
                columns.append(x)
            x += s.bottom
    assert columns == [3, 3, 3, 3]
    assert all(format_row(r) == "k10" for r in p.rows[1::2])
    whole = knitspeak_pattern(open(path).read(), CATALOG, path, "horseshoe", repeats=3)
    assert whole.width == 31


def test_baby_cable_from_the_shared_folder():
    path = shared_file("knitspeak-hkleiros", "baby-cable-hoodie.ks")
    p = knitspeak_pattern(open(path).read(), CATALOG, path, "baby cable")
    assert (p.width, p.height) == (24, 4) and p.has_cables
    assert format_row(p.rows[1]) == "p2 k4 p4 k4 p4 k4 p2"     # Rows 2 and 4 (WS) seen from RS
    assert format_row(p.rows[2]).count("k@+2f*2 k@-2b*2") == 3


@pytest.mark.parametrize("text, where, words", [
    ("Row 1: k1 below, k1.", "line 1, column 8", "'k1 below' on a RS row has no stitch type"),
    ("Row 1: k4.\nRow 1: k4.", "line 2", "row 1 is given twice"),
    ("Row 1: k4.\nRow 3: k4.", "line 2", "row 2 is not given"),
    ("Row 1: k4.\nRow 2: k5.", "line 2", "row 2 takes 5 stitches, but the row below gives 4"),
    ("Round 1: 2/2 RC, yo, 2/2 LC, k2tog.", "line 1, column 18", "'yo' cannot join a stitch"),
    ("Round 1: k4tog, 1-to-4 inc.", "line 1, column 10", "'k4tog' on a RS row has no stitch type"),
    ("Round 1: 2/2 RC, yo, yo, k1, k3tog.", "line 1, column 18",
     "would make a face our catalog has no"),
    ("Round 1: k1, yo, k1.", "line 1", "starts with 2 stitches and ends with 3"),
    ("Round 1: k1, yo, k1.\nRound 2: k3.", "line 2", "starts with 2 stitches and ends with 3"),
    ("Round 1: *k1, yo, k1; rep from *.", "line 1", "do not repeat every 2 stitches"),
    ("Round 1: 2/1/2 RC.", "line 1, column 10", "'2/1/2 RC' on a RS row"),
    ("Round 1: k2, BO 2.", "line 1, column 14", "'BO' inside a pattern row"),
    ("Round 1: *k2; rep from * to last 2 sts, k1.", "line 1, column 10",
     "the repeat runs to the last 2 sts but 1 stitch follow"),
    ("Row 1: k2.\nRound 2: k2.", "line 1", "rows and rounds are mixed"),
])
def test_refusals_name_the_line_and_column(text, where, words):
    with pytest.raises(KnitSpeakError) as err:
        pattern(text)
    assert where in str(err.value) and words in str(err.value), str(err.value)


def test_rows_shaped_at_their_edges_need_whole_rows():
    """No *...* repeat and decreases beside a fill: no period to cut out, so it is refused
    saying so; with repeats = N the fill is N stitches wide and the row is kept whole."""
    text = "Row 1 (RS): ssk, Knit to last st, M1R, k1."
    with pytest.raises(KnitSpeakError, match="no repeat to cut out"):
        pattern(text)
    assert rows_text(text, repeats=4) == ["k k_1k k3 d21k"]   # M1R joins the k before it


def test_repeats_are_bounded():
    with pytest.raises(KnitSpeakError, match="repeats = 65"):
        pattern("Round 1: k1.", repeats=65)


def test_every_shared_file_makes_a_pattern_or_names_the_place():
    """Each parsed file of knitspeak-hkleiros is made into a pattern, or refused with its
    line (a stitch our catalog cannot represent, a row given twice, counts that do not
    agree). No other exception."""
    folder = os.path.dirname(shared_file("knitspeak-hkleiros", "horseshoe-lace.ks"))
    made = 0
    for path in sorted(glob.glob(os.path.join(folder, "**", "*.ks"), recursive=True)):
        text = open(path, encoding="utf-8").read()
        try:
            parse_knitspeak(text, path)
        except KnitSpeakError:
            continue                         # malformed: test_knitspeak checks these
        try:
            p = knitspeak_pattern(text, CATALOG, path, "x")
            made += 1
            assert p.width >= 1 and p.height >= 1
        except KnitSpeakError as exc:
            assert "line " in str(exc), str(exc)
    assert made >= 10


# --- stitch counts against knotty-stitch.xml ------------------------------------------------
def knotty_counts() -> dict[str, tuple[int, int]]:
    root = ET.parse(shared_file("knotty-stitch-table", "knotty-stitch.xml")).getroot()
    return {s.findtext("rs-symbol"): (int(s.findtext("stitches-in")),
                                      int(s.findtext("stitches-out"))) for s in root}


KNOTTY_NAMES = {"k1 tbl": "ktbl", "k tbl": "ktbl", "p1 tbl": "ptbl", "p tbl": "ptbl",
                "sl1 wyib": "slwyib", "sl 1 wyib": "slwyib", "sl1 wyif": "slwyif",
                "sl 1 wyif": "slwyif", "m1l": "ml", "m1r": "mr", "m1lp": "mlp", "m1rp": "mrp",
                "m1": "m", "cdd twisted": "cdd-twisted", "cddp twisted": "cddp-twisted",
                "bunny ears dec": "bed", "bunny ears back dec": "bebd", "bunny ears yo": "beyo",
                "bunny ears back yo": "bebyo", "drop st": "drop-st", "ctr dbl inc": "cdi",
                "1-to-3 inc": "kyk", "1-to-4 inc": "inc4k", "1-to-5 inc": "inc5k"}


def knotty_name(name: str) -> str:
    """Our parsed stitch name as knotty-stitch.xml spells it."""
    if name in KNOTTY_NAMES:
        return KNOTTY_NAMES[name]
    parts = name.split()
    if len(parts) == 2 and "/" in parts[0]:                       # 2/2 RC -> rc-2/2
        return f"{parts[1].lower()}-{parts[0]}"
    return name.replace(" twisted", "-twisted").replace(" ", "-")


def names_in(items, out: set) -> set:
    for it in items:
        if isinstance(it, Stitch):
            out.add(it.name)
        elif isinstance(it, (Group, Repeat)):
            names_in(it.items, out)
    return out


def test_stitch_counts_agree_with_knotty_for_every_stitch_both_know():
    """Every stitch name in the shared KnitSpeak files that knotty-stitch.xml also has takes
    and makes the same number of stitches in both (so every row's count agrees too)."""
    knotty = knotty_counts()
    folder = os.path.dirname(shared_file("knitspeak-hkleiros", "horseshoe-lace.ks"))
    names: set = set()
    for path in glob.glob(os.path.join(folder, "**", "*.ks"), recursive=True):
        try:
            for row in parse_knitspeak(open(path, encoding="utf-8").read(), path):
                names_in(row.items, names)
        except KnitSpeakError:
            continue
    both = {n for n in names if knotty_name(n) in knotty}
    assert len(both) >= 120, sorted(names - both)
    wrong = {n: (stitch_counts(n), knotty[knotty_name(n)]) for n in both
             if stitch_counts(n) != knotty[knotty_name(n)]}
    assert not wrong


def row_totals(items, counts) -> tuple[int, int]:
    taken = made = 0
    for it in items:
        if isinstance(it, Stitch):
            a, b = counts(it.name)
            taken, made = taken + a * it.count, made + b * it.count
        elif isinstance(it, Group):
            a, b = row_totals(it.items, counts)
            taken, made = taken + a * it.times, made + b * it.times
        elif isinstance(it, Repeat):
            a, b = row_totals(it.items, counts)
            taken, made = taken + a, made + b
    return taken, made


def test_row_counts_of_the_shared_patterns_agree_with_knotty():
    """The stitches each row takes and makes (one time round each repeat), counted with our
    table and with knotty's (ours where knotty lacks a stitch), are the same."""
    knotty = knotty_counts()

    def theirs(name):
        return knotty.get(knotty_name(name), stitch_counts(name))

    checked = 0
    for name in ("horseshoe-lace.ks", "baby-cable-hoodie.ks", "spikes.ks", "pentapus.ks",
                 "frog.ks", "symmetry-test.ks", "k.ks"):
        path = shared_file("knitspeak-hkleiros", name)
        for row in parse_knitspeak(open(path, encoding="utf-8").read(), path):
            assert row_totals(row.items, stitch_counts) == row_totals(row.items, theirs)
            checked += 1
    assert checked >= 50


# --- both ways ------------------------------------------------------------------------------
def same(a, b) -> bool:
    key = [[(s.name, s.bottom, s.top, s.cable_shift, s.cable_order) for s in r] for r in a.rows]
    return key == [[(s.name, s.bottom, s.top, s.cable_shift, s.cable_order) for s in r]
                   for r in b.rows]


def test_the_library_goes_to_knitspeak_and_back_unchanged():
    lib = PatternLibrary(CATALOG)
    for name in lib.names():
        p = lib(name)
        for flat in (False, True):
            text = format_knitspeak(p, CATALOG, flat=flat)
            assert same(knitspeak_pattern(text, CATALOG, "x.ks", name), p), (name, flat, text)


# count-neutral blocks of KnitSpeak (as written in working order)
BLOCKS = ["k1", "p1", "k1 tbl", "p1 tbl", "k2tog, yo, k1", "k1, yo, ssk", "yo, k1, yo, sk2p",
          "k1, yo, k2tog", "ssk, yo, k1", "2/2 RC", "2/2 LC", "2/1 RPC", "1/1 LPC",
          "k3tog, yo, k1, yo", "kfb, p2tog", "k1, m1l, k2tog", "p2tog, m1rp, p1", "sl1",
          "cdd, yo, k1, yo", "p1, yo, p2tog", "1/1 LSC", "1/1 RSC", "1/2 RC", "2/1 LC",
          "2/1 LPC", "1/2 RPC", "k2, p0", "k0, k1", "yo, ssk"]
block_rows = st.lists(st.sampled_from(BLOCKS), min_size=1, max_size=5)


def width(blocks: list[str]) -> int:
    (row,) = parse_knitspeak("Round 1: " + ", ".join(blocks) + ".")
    return row_totals(row.items, stitch_counts)[0]


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(block_rows, min_size=1, max_size=4), st.booleans(), st.booleans())
def test_parse_export_parse_gives_the_same_pattern(rows, flat, star):
    """Generated patterns (rounds, or flat rows with wrong-side rows; with or without a
    *...* repeat): parse, export to KnitSpeak, parse again: the same pattern."""
    target = width(rows[0])
    rows = [r for r in rows if width(r) == target] or rows[:1]
    lines = []
    for n, blocks in enumerate(rows, start=1):
        body = ", ".join(blocks)
        if star:
            body = f"*{body}; rep from *"
        side = (" (WS)" if n % 2 == 0 else " (RS)") if flat else ""
        lines.append(f"{'Row' if flat else 'Round'} {n}{side}: {body}.")
    text = "\n".join(lines)
    try:
        first = knitspeak_pattern(text, CATALOG, "gen.ks", "gen")
    except KnitSpeakError as exc:
        # decreases and yarn-overs can make the columns drift along (a bias lace) so far that
        # no rectangle of faces repeats: refused as such, with the line
        assert "do not repeat every" in str(exc) and "line 1" in str(exc), (text, str(exc))
        return
    assert first.height % len(rows) == 0 and first.width == target
    again = knitspeak_pattern(format_knitspeak(first, CATALOG, flat=flat), CATALOG,
                              "again.ks", "gen")
    assert same(first, again), (text, format_knitspeak(first, CATALOG, flat=flat))
    try:                    # the other way of working: some stitches have no name on a WS row
        other = format_knitspeak(first, CATALOG, flat=not flat)
    except KnitSpeakError as exc:
        assert "has no KnitSpeak name" in str(exc), str(exc)
        return
    # worked the other way, a yarn-over between two plain stitches may join the other one:
    # the same stitches row by row, the same counts
    try:
        back = knitspeak_pattern(other, CATALOG, "other.ks", "gen")
    except KnitSpeakError as exc:
        # worked the other way, yarn-overs may join the other neighbour, and the faces may then
        # leave no place to cut a repeat beside a cable: refused as such
        assert "do not repeat every" in str(exc), (text, other, str(exc))
        return

    def loops(p):      # per row: its faces' loops below and cable marks (the period may be
        # cut at another place), and the loops made
        return [(sorted((s.bottom, s.cable_shift, s.cable_order) for s in r),
                 sum(s.top for s in r)) for r in p.rows]

    assert loops(back) == loops(first), (text, other)


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet="Row Round 0123456789:*,.;[]()-/ kpyotgsbRCLPTWS", max_size=120))
def test_random_text_is_only_ever_refused_cleanly(text):
    try:
        knitspeak_pattern(text, CATALOG, "fuzz.ks", "fuzz")
    except StitchMeshError as exc:
        assert str(exc)
