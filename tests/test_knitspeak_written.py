"""Written patterns users brought (issue 29, "Written patterns"): a lace whose repeat starts
with "yo, ssk" (its yarn-overs join a stitch of their own repeat, so the repeat is cut out
where it is written), k0 and p0 read as nothing, "BO 17 sts" and "BO all sts" read as the
bind-off row, slipped crosses (1/1 LSC, RSC) and the 1/2 and 2/1 crosses, each onto faces of
catalog types with cable edges, and yarn-gen's cable pieces for them in front-over-back
order."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import label_and_tessellate, run_tool, shared_file
from stitchmesh.catalog import load_catalog
from stitchmesh.formats.hdf5 import read_stage_file
from stitchmesh.formats.schema import FLAG_CABLE, POINT_ROLE_NAMES
from stitchmesh.stages.pattern.knitspeak import (Fill, KnitSpeakError, Stitch,
                                                 parse_knitspeak)
from stitchmesh.stages.pattern.knitspeak_export import format_knitspeak
from stitchmesh.stages.pattern.knitspeak_faces import cable_faces
from stitchmesh.stages.pattern.knitspeak_pattern import knitspeak_pattern, row_faces
from stitchmesh.stages.pattern.library import PatternLibrary
from stitchmesh.stages.pattern.textformat import check_cables, format_row
from yarn_checks import crossings_2d

CATALOG = load_catalog()


def pattern(text: str, repeats: int = 0):
    return knitspeak_pattern(text, CATALOG, "t.ks", "t", repeats)


def rows_text(text: str, repeats: int = 0) -> list[str]:
    return [format_row(r) for r in pattern(text, repeats).rows]


def names(row) -> list[tuple]:
    """A pattern row's faces as (type, bottom, top, shift, order)."""
    return [(s.name, s.bottom, s.top, s.cable_shift, s.cable_order) for s in row]


# ---- 1. yarn-overs join a stitch of their own repeat ------------------------------------

LACE = ("Row 1 (RS): k1, *yo, ssk, k4; rep from * to last st, k1.\n"
        "Row 2 (WS): Purl.\n"
        "Row 3: k1, *{row3}; rep from * to last st, k1.\n"
        "Row 4: Purl.\n")
# the third rows that were refused at repeats = 0 before: the yo of row 1 joined the last
# stitch of the repeat before it, so the faces moved a stitch along from the written repeat
# and the decrease of row 3 crossed every place the repeat could be cut
ROW3 = ["yo, k4, k2tog", "k1, yo, k3, k2tog", "ssk, k4, yo"]


@pytest.mark.parametrize("row3", ROW3)
def test_a_lace_whose_repeat_starts_with_yo_ssk_is_cut_where_it_is_written(row3):
    text = LACE.format(row3=row3)
    one, two, cut = (pattern(text, r) for r in (1, 2, 0))
    assert (one.width, two.width, cut.width) == (8, 14, 6)
    assert one.height == two.height == cut.height == 4           # no drift: not unrolled
    for r1, r2, r0 in zip(one.rows, two.rows, cut.rows):
        copy = names(r1)[1:-1]                                    # the edge k1 left out
        assert names(r1)[0] == names(r1)[-1] == ("k", 1, 1, 0, 0)
        assert names(r2) == names(r1)[:1] + copy + copy + names(r1)[-1:]
        assert names(r0) == copy                                  # one period: one copy
    # row 1 seen from the front: the yo is the right loop of its ssk's face, not of the k
    # worked before it (from the repeat to the right)
    assert rows_text(text, 1)[0] == "k5 d21ky k"


def test_an_eight_stitch_lace_gives_the_faces_of_its_written_repeat():
    text = ("Row 1 (RS): k1, *yo, ssk, k1, k2tog, yo, k1; rep from * to last st, k1.\n"
            "Row 2 (WS): Purl.\n"
            "Row 3: k1, *yo, k1, sk2p, k1, yo, k1; rep from * to last st, k1.\n"
            "Row 4: Purl.\n")
    assert rows_text(text, 1) == ["k ky d12k k d21ky k", "k8", "k2 yk d312k ky k", "k8"]
    assert rows_text(text, 2) == ["k ky d12k k d21ky ky d12k k d21ky k", "k14",
                                  "k2 yk d312k ky k yk d312k ky k", "k14"]
    assert rows_text(text, 0) == ["ky d12k k d21ky", "k6", "k yk d312k ky", "k6"]
    # 2 faces a row of 6 + 2 edge stitches have 2 loops above (yo joined), the rest 1
    one = pattern(text, 1)
    assert [sum(s.top for s in r) for r in one.rows] == [8] * 4
    assert [sum(s.bottom for s in r) for r in one.rows] == [8] * 4


# count-neutral units of a repeat: each has a way to join its yarn-overs inside itself
UNITS = ["k1", "p1", "yo, ssk", "k2tog, yo", "yo, k1, k2tog", "ssk, k1, yo", "k1, yo, ssk",
         "yo, k1, sk2p, k1, yo", "k1 tbl"]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.sampled_from(UNITS), min_size=1, max_size=5), st.integers(1, 3),
       st.sampled_from(["RS", "WS"]))
def test_every_copy_of_a_repeat_gets_the_same_faces(units, repeats, side):
    """Edge k1, the repeat done 1 to 3 times, edge k1: each copy's yarn-overs join stitches of
    that copy, so every copy has the same faces (the old rule joined the first yo of a copy to
    the last stitch of the one before, so the copies differed)."""
    body = ", ".join(units)
    (row,) = parse_knitspeak(f"Row 1: k1, *{body}; rep from * to last st, k1.")
    faces = row_faces(row, repeats, side, "t.ks", CATALOG)
    per_copy = sum(1 for u in units for s in u.split(", ") if s != "yo")
    assert len(faces) == 2 + repeats * per_copy
    inner = [f.key() for f in faces[1:-1]]
    copies = [inner[k * per_copy:(k + 1) * per_copy] for k in range(repeats)]
    assert all(c == copies[0] for c in copies), (body, copies)
    assert faces[0].key() == faces[-1].key() == (("p" if side == "WS" else "k"), 1, 0, 0)


# ---- 2. k0 and p0 are nothing ------------------------------------------------------------

def test_k0_and_p0_are_read_as_nothing():
    with_zero = "Row 1: k2, p0, *k1, p1; rep from * to last 2 sts, k0, k2.\nRow 2: [p0] 3 times, Purl."
    plain = "Row 1: k2, *k1, p1; rep from * to last 2 sts, k2.\nRow 2: Purl."
    (r1, r2), (q1, q2) = parse_knitspeak(with_zero), parse_knitspeak(plain)
    assert [type(i).__name__ for i in r1.items] == ["Stitch", "Repeat", "Stitch"]
    assert [(i.name, i.count) for i in (r1.items[0], r1.items[2])] == [("k", 2), ("k", 2)]
    assert [type(i).__name__ for i in r2.items] == ["Fill"]
    for reps in (0, 1, 3):
        assert rows_text(with_zero, reps) == rows_text(plain, reps)


@pytest.mark.parametrize("text, where, words", [
    ("Row 1: k2, yo0, k2.", "line 1, column 14", "only k0 and p0 are read as nothing"),
    ("Row 1: k2, ssk00, k2.", "line 1, column 15", "only k0 and p0 are read as nothing"),
    ("Row 1: p0.", "line 1, column 7", "only stitches written 0 times"),
    ("Row 1: k2, k99999999.", "line 1, column 13", "is too large"),
    ("Row 1: k20000.", "line 1, column 9", "20000 is not a number from 0 to 10000"),
    ("Row 1: *k2; rep from * to last 0 sts.", "line 1, column 32", "0 is not a number from 1"),
    ("Rows 2, 4 and 99999999: Knit.", "line 1, column 15", "is too large"),
    ("Rows 3-1000000: Knit.", "line 1, column 8", "is too large"),
    ("Rows 1, x: Knit.", None, None),       # (not a header at all: refused at the start)
])
def test_a_bad_number_is_refused_at_its_own_column(text, where, words):
    with pytest.raises(KnitSpeakError) as err:
        parse_knitspeak(text, "bad.ks")
    msg = str(err.value)
    assert msg.startswith("bad.ks: line 1, column ") and "fix: " in msg
    if where:
        assert where in msg and words in msg, msg


# ---- 3. BO N sts and BO all sts: the bind-off row -----------------------------------------

BODY = "Row 1 (RS): *k2, p2; rep from * to last 2 sts, k2.\nRow 2 (WS): *p2, k2; rep from * to last 2 sts, p2.\n"


@pytest.mark.parametrize("bind_off", ["BO 18 sts.", "BO all sts.", "Bind off all sts.", "BO.",
                                      "BO 18.", "BO rem sts (loosely, in pattern)."])
def test_a_bind_off_row_is_read_and_left_to_the_border(bind_off):
    """The bind-off row is the stitch mesh's top border (tessellate gives the faces whose top
    edges lie on the border the type bind-off; pattern leaves border rows alone), so the
    pattern is the rows below it."""
    text = BODY + f"Row 3: {bind_off}\n"
    rows = parse_knitspeak(text)
    assert len(rows) == 3
    (item,) = rows[2].items
    assert (isinstance(item, Stitch) and item.name == "bo") or \
        (isinstance(item, Fill) and item.name == "bo")
    for reps in (0, 4):
        assert rows_text(text, reps) == rows_text(BODY, reps)
    assert parse_knitspeak("Row 3: BO 17 sts.")[0].items == (Stitch("bo", 17, 1, 8),)


@pytest.mark.parametrize("text, where, words", [
    ("Row 1: Knit.\nRow 2: BO sts.", "line 2, column 8", "does not say how many"),
    ("Row 1: Knit.\nRow 2: k2, BO all sts.", "line 2, column 12", "'BO' inside a pattern row"),
    ("Row 1: k2, BO 2 sts, k2.", "line 1, column 12", "'BO' inside a pattern row"),
])
def test_a_bind_off_that_is_not_a_row_of_its_own_is_refused_where_it_is(text, where, words):
    with pytest.raises(KnitSpeakError) as err:
        pattern(text)
    assert where in str(err.value) and words in str(err.value) and "fix: " in str(err.value)


# ---- 4. slipped crosses, 1/2 and 2/1 crosses ---------------------------------------------

# seen from the front (a RS row), as our pattern text: a face's mark is that of the loop that
# leaves from under it, its type that of the stitch made on the loop that lands on it. A/B:
# the A stitches cross in front (knotty-stitch.xml: rc-1/2 "slip next 2 stitches onto cable
# needle and hold at back, knit next stitch ..., knit 2 stitches from cable needle")
CROSSES = {
    "1/1 LSC": "s@+1b k@-1f", "1/1 RSC": "k@+1f s@-1b",
    "1/1 LPC": "k@+1b p@-1f", "1/1 RPC": "p@+1f k@-1b",
    "1/2 LC": "k@+1b k@+1b k@-2f", "1/2 RC": "k@+2f k@-1b k@-1b",
    "2/1 LC": "k@+2b k@-1f k@-1f", "2/1 RC": "k@+1f k@+1f k@-2b",
    "2/1 LPC": "k@+2b k@-1f p@-1f", "2/1 RPC": "p@+1f k@+1f k@-2b",
    "1/2 LSC": "s@+1b k@+1b k@-2f", "2/1 RSC": "k@+1f s@+1f s@-2b",
}


def front(row: str, side: str = "RS") -> str:
    (statement,) = parse_knitspeak(f"Row 1: {row}.")
    return " ".join(f.type_name() + (f"@{f.shift:+d}{'f' if f.order > 0 else 'b'}"
                                     if f.shift else "")
                    for f in row_faces(statement, 1, side, "t.ks"))


@pytest.mark.parametrize("name", sorted(CROSSES))
def test_each_cross_has_its_faces(name):
    assert front(name) == CROSSES[name]
    # in a pattern: catalog types (k, p, s) with cable edges, a rearrangement of its loops
    p = pattern(f"Round 1: *p2, {name}, p2; rep from *.\nRound 2: Knit.")
    assert p.has_cables
    crossed = [s for s in p.rows[0] if s.cable_shift]
    assert all(CATALOG.get(s.name).kind == "face" for s in crossed)
    # exported and read again: the same name, the same faces
    text = format_knitspeak(p, CATALOG)
    assert name in text
    again = knitspeak_pattern(text, CATALOG, "again.ks")
    assert [names(r) for r in again.rows] == [names(r) for r in p.rows]


@pytest.mark.parametrize("kind", ["RC", "LC", "RPC", "LPC", "RSC", "LSC"])
@pytest.mark.parametrize("a, b", [(1, 1), (1, 2), (2, 1), (2, 2), (1, 3), (3, 2)])
def test_the_a_stitches_cross_in_front_in_the_named_direction(a, b, kind):
    faces = cable_faces(a, b, kind)
    shifts = [f.shift for f in faces]
    assert sorted(x + s for x, s in enumerate(shifts)) == list(range(a + b))   # permutation
    front_group = [x for x, f in enumerate(faces) if f.order > 0]
    assert len(front_group) == a                          # A stitches in front
    right = kind.startswith("R")
    assert all((faces[x].shift > 0) == right for x in front_group)
    assert all(abs(faces[x].shift) == b for x in front_group)
    lands_front = {x + faces[x].shift for x in front_group}
    for x, f in enumerate(faces):                         # the stitch made where each lands
        want = ("s" if "S" in kind[1:] and x in lands_front else
                "p" if "P" in kind and x not in lands_front else "k")
        assert f.type_name() == want, (x, f)


def test_slipped_crosses_on_a_wrong_side_row_are_slips_with_the_yarn_behind():
    """Worked from the wrong side, a 1/1 LSC is the same stitches seen from the back: seen from
    the front its slipped loop passes behind, and the slip keeps the yarn on the wrong side
    (the catalog's s, as sl1 is on both sides)."""
    assert front("1/1 LSC", "WS") == "p@+1b s@-1f"      # the slipped loop lands on the right,
    assert front("1/1 RSC", "WS") == "s@+1f p@-1b"      # from the loop that leaves behind


# ---- the crosses through pattern and yarn-gen ---------------------------------------------

def _cable_pieces(y, mesh, cable: np.ndarray) -> list[tuple[int, int, np.ndarray]]:
    """(source cable edge, destination cable edge, points (n, 3)) of every cable piece."""
    mid = mesh.vertices[mesh.edges[cable]].mean(axis=1)
    role = y.point_role == POINT_ROLE_NAMES.index("cable")
    off, out = y.yarn_offsets, []
    for yy in range(y.n_yarns):
        lo, hi = int(off[yy]), int(off[yy + 1])
        r = role[lo:hi]
        for s0 in np.flatnonzero(r & ~np.r_[False, r[:-1]]):
            s1 = s0
            while s1 + 1 < len(r) and r[s1 + 1]:
                s1 += 1
            before, after = y.point_position[lo + s0 - 1], y.point_position[lo + s1 + 1]
            src = cable[np.argmin(np.linalg.norm(mid[:, :2] - before[:2], axis=1))]
            dst = cable[np.argmin(np.linalg.norm(mid[:, :2] - after[:2], axis=1))]
            if before[1] > after[1]:
                src, dst = dst, src
            out.append((src, dst, y.point_position[lo + s0 - 1:lo + s1 + 2]))
    return out


def test_the_crosses_sheet_gets_yarns_that_cross_front_over_back(tmp_path):
    """patterns/crosses.ks (slipped, purled, 1/2 and 2/1 crosses) on a flat sheet (course
    along x, front +z) through pattern and yarn-gen: each cable piece carries its loop the
    shift its edge names, and where a loop crossing in front meets one behind it passes over."""
    lib = PatternLibrary(CATALOG)
    assert "crosses" in lib.names() and lib("crosses").has_cables
    config = ('[pipeline]\ndefault_scene = "s"\n[scenes.s]\n'
              'input = { generator = "sheet", width = 0.08, height = 0.032, columns = 4, rows = 2 }\n'
              'units = "m"\nstitch_size = [0.005, 0.004]\n'
              '[scenes.s.pattern]\nedits = [{ op = "pattern", pattern = "crosses", rows = [1, 5], '
              'tiling = "partial" }]\n')
    cfg, _, tess = label_and_tessellate(tmp_path, config)
    pat, out = str(tmp_path / "pattern.h5"), str(tmp_path / "yarn-gen.h5")
    res = run_tool("stitchmesh-pattern", tess, "--config", cfg, "-o", pat)
    assert res.returncode == 0, res.stderr
    res = run_tool("stitchmesh-yarn-gen", pat, "--config", cfg, "-o", out)
    assert res.returncode == 0, res.stderr
    sf = read_stage_file(out)
    mesh, y = sf.mesh, sf.yarns
    cable = np.flatnonzero((mesh.edge_flags & FLAG_CABLE) != 0)
    used = set(np.array(mesh.stitch_type_names)[mesh.face_stitch_type].tolist())
    assert "s" in used and "p" in used
    assert len(cable) == 2 * 10           # one repeat: 10 crossed stitches in each of 2 rows
    width = np.median(np.linalg.norm(np.diff(mesh.vertices[mesh.edges[cable]], axis=1)[:, 0],
                                     axis=1))
    pieces = _cable_pieces(y, mesh, cable)
    assert len(pieces) == 2 * len(cable)         # two legs per loop
    for src, dst, _ in pieces:
        moved = (mesh.vertices[mesh.edges[dst]].mean(axis=0)[0]
                 - mesh.vertices[mesh.edges[src]].mean(axis=0)[0]) / width
        assert round(moved) == mesh.edge_cable_shift[src]
    assert set(np.abs(mesh.edge_cable_shift[cable]).tolist()) == {1, 2}
    crossed = 0
    for i in range(len(pieces)):
        for j in range(i + 1, len(pieces)):
            oa, ob = (mesh.edge_cable_order[pieces[k][0]] for k in (i, j))
            if oa == ob:
                continue
            pa, pb = pieces[i][2], pieces[j][2]
            for k, t, m, s in crossings_2d(pa[:, :2], pb[:, :2]):
                za = pa[k, 2] + t * (pa[k + 1, 2] - pa[k, 2])
                zb = pb[m, 2] + s * (pb[m + 1, 2] - pb[m, 2])
                assert (za > zb) == (oa > ob)
                crossed += 1
    assert crossed >= len(cable)


def test_the_crosses_pattern_is_a_valid_cable_pattern():
    p = PatternLibrary(CATALOG)("crosses")
    for row in p.rows:
        check_cables(row, "crosses.ks")
    assert p.width == 14


def test_every_two_number_cross_of_stitch_maps_list_has_faces():
    """Of stitch-maps' names (test-all-knames.ks, written by others), every A/B RC, LC, RPC, LPC,
    RSC and LSC is one row of its own that imports: A + B faces, a rearrangement of its loops,
    the A in front; and its BO row is read as a bind-off."""
    path = shared_file("knitspeak-hkleiros", "test-all-knames.ks")
    lines = [ln.strip() for ln in open(path, encoding="utf-8")]
    crosses = [ln for ln in lines if re.fullmatch(r"Row 1 : [0-9]/[0-9] (RC|LC|RPC|LPC|RSC|LSC) \.",
                                                  ln)]
    assert len(crosses) >= 50 and any("LSC" in c for c in crosses) and any("RSC" in c
                                                                            for c in crosses)
    for ln in crosses:
        a, b = (int(n) for n in re.search(r"([0-9])/([0-9])", ln).groups())
        p = pattern(ln)
        (row,) = p.rows
        assert len(row) == a + b and sum(1 for s in row if s.cable_order > 0) == a, ln
        check_cables(row, path)
    assert "Row 1 : BO ." in lines
    (bind_off,) = parse_knitspeak("Row 1 : BO .")
    assert bind_off.items == (Stitch("bo", 1, 1, 9),)
