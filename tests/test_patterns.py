"""The pattern library and text format: every pattern parses, tiles the sheet and the tube into
valid stitch meshes whose types fit their faces, conserves stitch counts, and round-trips
(text -> stitch mesh -> text). Bad patterns and misfits are refused with line and column."""

from __future__ import annotations

import numpy as np
import pytest

from stitch_checks import assert_valid_stitch_mesh, row_stitch_counts
from stitchmesh.catalog import load_catalog
from stitchmesh.registry import stage_defaults
from stitchmesh.errors import ConfigError
from stitchmesh.numerics import generators
from stitchmesh.stages.label.kernel import label_mesh
from stitchmesh.stages.pattern.kernel import region_pattern, run_edits
from stitchmesh.stages.pattern.library import PatternLibrary
from stitchmesh.stages.pattern.textformat import format_pattern, parse_pattern
from stitchmesh.stages.tessellate.kernel import tessellate
from test_tessellate import scene_meshes

CATALOG = load_catalog()
LIBRARY = PatternLibrary(CATALOG)
NAMES = sorted(LIBRARY.names())
REQUIRED = {"stockinette", "reverse-stockinette", "garter", "rib-1x1", "rib-2x2", "seed", "moss",
            "basketweave", "flame-ribbing", "braid-cable", "ridged-feather", "diagonal-eyelets"}
SCENES = {name: scene_meshes(name) for name in ("sheet", "tube")}


def test_library_has_every_required_pattern_and_each_parses():
    assert REQUIRED <= set(NAMES)
    kinds = {name: LIBRARY(name) for name in NAMES}
    assert kinds["flame-ribbing"].changes_topology
    assert {"kyk", "d213k"} <= {s.name for row in kinds["flame-ribbing"].rows for s in row}
    assert kinds["braid-cable"].has_cables
    lace = {s.name for row in kinds["diagonal-eyelets"].rows for s in row}
    assert {"yk", "d12k"} <= lace          # yarn-overs and decreases


@pytest.mark.parametrize("scene", sorted(SCENES))
@pytest.mark.parametrize("name", NAMES)
def test_pattern_tiles_the_scene_into_a_valid_stitch_mesh(scene, name):
    _, res, _ = SCENES[scene]
    pattern = LIBRARY(name)
    out = run_edits(res.mesh, res.input_mesh, [{"op": "pattern", "pattern": name,
                                                "tiling": "partial"}], CATALOG, LIBRARY)
    sm = out.mesh
    assert_valid_stitch_mesh(sm, out.input_mesh, CATALOG)
    bottom, top = row_stitch_counts(sm)
    assert np.array_equal(top[:-1], bottom[1:]), "stitches are lost or made between rows"
    assert sm.n_rows() == res.mesh.n_rows()
    used = set(np.array(sm.stitch_type_names)[sm.face_stitch_type])
    assert {s.name for row in pattern.rows for s in row} <= used
    if pattern.has_cables:
        assert (sm.edge_cable_shift != 0).sum() > 0
        assert ((sm.edge_flags & 4) > 0).sum() == (sm.edge_cable_shift != 0).sum()
    if pattern.changes_topology:
        # each row gains what the pattern's row gains, once per repeat: the rows' stitch counts
        # over the plain count are k (w - w0) for one whole number of repeats k
        widths = np.array([sum(s.bottom for s in row) for row in pattern.rows])
        gain = bottom - bottom[0]
        step = widths - widths[0]
        if step.any():
            repeats = gain.max() / step.max()
            assert repeats >= 1 and repeats == int(repeats)
            assert set(gain.tolist()) == set((repeats * step).tolist())
        else:
            assert not gain.any()


def one_tile_sheet(pattern):
    """A labelled and tessellated sheet exactly one repeat wide, with a cast-on row below one
    repeat of rows and at least one plain row above."""
    v, o, c = generators.sheet(pattern.width * 0.1, (pattern.height + 2) * 0.1, 1, 2)
    lm = label_mesh(v, o, c, {"seeds": [{"lowest": "y"}], "corner_angle": 50.0,
                              "pair_triangles": True, "auto_flip": True, "flip_rows": [],
                              "labels_file": ""}).mesh
    return tessellate(lm, (0.1, 0.1), stage_defaults("tessellate"))


@pytest.mark.parametrize("name", NAMES)
def test_text_stitch_mesh_text_round_trip(name):
    pattern = LIBRARY(name)
    text = format_pattern(pattern)
    assert format_pattern(parse_pattern(text, CATALOG)) == text       # the format is a fixpoint
    res = one_tile_sheet(pattern)
    out = run_edits(res.mesh, res.input_mesh,
                    [{"op": "pattern", "pattern": name, "rows": [1, 1 + pattern.height]}],
                    CATALOG, LIBRARY)
    back = region_pattern(out.mesh, (1, 1 + pattern.height), name=pattern.name,
                          tiling=pattern.tiling)
    back.description = pattern.description
    assert format_pattern(back) == text


def test_repeat_shorthand_groups_and_comments():
    p = parse_pattern("# a comment\nname: x\n(k p)2 k_1*2 p2  # trailing\nk8\n", CATALOG)
    assert [s.name for s in p.rows[0]] == ["k", "p", "k", "p", "k_1", "k_1", "p", "p"]
    assert format_pattern(p).splitlines()[2] == "k p k p k_1*2 p2"


@pytest.mark.parametrize("text, words", [
    ("k p\nk kyx p\n", ["line 2, column 3", "unknown stitch type 'kyx'", "nearest known: ky"]),
    ("k p\nk kyk p\n", ["line 2", "gives 2", "takes 3"]),
    ("kyk\n", ["starts with 1 stitches and ends with 3"]),
    ("k (p k\n", ["line 1, column 3", "never closed"]),
    ("k@+1f k@+1f\n", ["not a rearrangement"]),
    ("d12k@+1f k\n", ["one loop below"]),
    ("cast-on\n", ["border or cable stitch"]),
    ("name: a\ntiling: sideways\nk\n", ["tiling 'sideways'"]),
    ("k\nname: late\n", ["line 2", "before the first row"]),
])
def test_bad_patterns_name_line_and_column(text, words):
    with pytest.raises(ConfigError) as err:
        parse_pattern(text, CATALOG, "bad.pattern")
    message = str(err.value)
    for w in words:
        assert w in message, message


def test_a_pattern_that_does_not_fit_its_region_gives_both_sizes():
    _, res, _ = SCENES["sheet"]                     # 40 stitches wide
    with pytest.raises(ConfigError, match=r"6 stitches wide.*region's 40 stitches"):
        run_edits(res.mesh, res.input_mesh, [{"op": "pattern", "pattern": "flame-ribbing",
                                              "tiling": "full"}], CATALOG, LIBRARY)
    with pytest.raises(ConfigError, match=r"6 rows high.*region's 5 rows"):
        run_edits(res.mesh, res.input_mesh, [{"op": "pattern", "pattern": "flame-ribbing",
                                              "rows": [1, 6], "columns": [0, 36]}], CATALOG, LIBRARY)
    with pytest.raises(ConfigError, match=r"12 stitches wide but the region has only 8"):
        run_edits(res.mesh, res.input_mesh, [{"op": "pattern", "pattern": "ridged-feather",
                                              "rows": [1, 5], "columns": [0, 8]}], CATALOG, LIBRARY)
    with pytest.raises(ConfigError, match="must be plain stitches"):
        run_edits(res.mesh, res.input_mesh, [{"op": "pattern", "pattern": "flame-ribbing",
                                              "rows": [0, 6], "columns": [0, 36]}], CATALOG, LIBRARY)


def test_patterns_on_regions_rows_columns_and_input_faces():
    lm, res, _ = SCENES["sheet"]
    edits = [{"op": "pattern", "pattern": "rib-2x2", "rows": [0, 6]},
             {"op": "pattern", "pattern": "flame-ribbing", "rows": [6, 18], "columns": [2, 38]},
             {"op": "pattern", "pattern": "seed", "input_faces": [50, 51, 52]},
             {"op": "pattern", "pattern": "garter", "tag": "top"}]
    tags = {"top": {"input_rows": [7, 8]}}
    out = run_edits(res.mesh, res.input_mesh, edits, CATALOG, LIBRARY, tags)
    sm = out.mesh
    assert_valid_stitch_mesh(sm, out.input_mesh, CATALOG)
    names = np.array(sm.stitch_type_names)[sm.face_stitch_type]
    rows = sm.face_row
    assert set(names[(rows >= 1) & (rows < 6)]) == {"k", "p"}
    assert {"kyk", "d213k"} <= set(names[(rows >= 6) & (rows < 18)])
    # the untouched columns beside the flames are still plain knit
    assert ((names[(rows >= 6) & (rows < 18)] == "k").sum()) > 0
    seed_faces = np.isin(sm.face_parent, [50, 51, 52])
    assert set(names[seed_faces]) <= {"k", "p"} and (names[seed_faces] == "p").any()
    top = lm.face_row[sm.face_parent] == 7
    assert set(names[top & (rows < rows.max())]) == {"k", "p"}


def two_pieces():
    """Two flat swatches side by side in one mesh, labelled and tessellated."""
    v1, o1, c1 = generators.sheet(0.12, 0.104, 4, 4)
    v = np.vstack([v1, v1 + [0.3, 0.05, 0.0]])
    o = np.concatenate([o1, o1[1:] + o1[-1]])
    c = np.concatenate([c1, c1 + len(v1)])
    lm = label_mesh(v, o, c, dict(stage_defaults("label"),
                                  seeds=[{"lowest": "y", "per_piece": True}])).mesh
    res = tessellate(lm, (0.005, 0.004), stage_defaults("tessellate"))
    second = res.mesh.face_parent >= lm.n_faces // 2
    return res, second


def test_pieces_have_consecutive_rows_and_a_regionless_pattern_tiles_each():
    res, second = two_pieces()
    sm = res.mesh
    rows_first, rows_second = set(sm.face_row[~second]), set(sm.face_row[second])
    assert max(rows_first) < min(rows_second)                    # no interleaving
    assert rows_first | rows_second == set(range(sm.n_rows()))
    out = run_edits(sm, res.input_mesh, [{"op": "pattern", "pattern": "flame-ribbing"}],
                    CATALOG, LIBRARY)
    assert_valid_stitch_mesh(out.mesh, out.input_mesh, CATALOG)
    parent_second = out.mesh.face_parent >= res.input_mesh.n_faces // 2
    names = np.array(out.mesh.stitch_type_names)[out.mesh.face_stitch_type]
    for piece in (~parent_second, parent_second):
        assert {"kyk", "d213k"} <= set(names[piece])            # both pieces carry flames
    one = run_edits(sm, res.input_mesh, [{"op": "pattern", "pattern": "flame-ribbing",
                                          "piece": 1}], CATALOG, LIBRARY)
    names = np.array(one.mesh.stitch_type_names)[one.mesh.face_stitch_type]
    parent_second = one.mesh.face_parent >= res.input_mesh.n_faces // 2
    assert "kyk" in set(names[parent_second]) and "kyk" not in set(names[~parent_second])
    with pytest.raises(ConfigError, match="piece 2 does not exist"):
        run_edits(sm, res.input_mesh, [{"op": "pattern", "pattern": "rib-2x2", "piece": 2}],
                  CATALOG, LIBRARY)


def test_rows_past_the_mesh_are_refused_not_clamped():
    _, res, _ = SCENES["sheet"]
    n = res.mesh.n_rows()
    with pytest.raises(ConfigError, match=f"reach past the {n} stitch rows"):
        run_edits(res.mesh, res.input_mesh, [{"op": "pattern", "pattern": "rib-2x2",
                                              "rows": [0, n + 5]}], CATALOG, LIBRARY)
    with pytest.raises(ConfigError, match="input_rows 0..99 reach past"):
        run_edits(res.mesh, res.input_mesh, [{"op": "pattern", "pattern": "rib-2x2",
                                              "input_rows": [0, 99]}], CATALOG, LIBRARY)


def test_a_rib_on_a_flared_tube_follows_its_wales():
    lm, res, _ = scene_meshes("taper")
    out = run_edits(res.mesh, res.input_mesh, [{"op": "pattern", "pattern": "rib-2x2"}],
                    CATALOG, LIBRARY)
    sm = out.mesh
    assert_valid_stitch_mesh(sm, out.input_mesh, CATALOG)
    names = np.array(sm.stitch_type_names)[sm.face_stitch_type]
    purl = np.array([CATALOG.find(n).is_purl if CATALOG.find(n) else False for n in names])
    border = np.isin(names, ["cast-on", "bind-off"])
    # the face each face's loop is pulled through: the face below its first bottom course edge
    below = {}
    for f in range(sm.n_faces):
        c = sm.face_vertices[sm.face_offsets[f]:sm.face_offsets[f + 1]]
        b, t = int(sm.face_bottom_count[f]), sm.face_top_count()[f]
        top = c[b + 1:][::-1]
        for k in range(t):
            below[tuple(sorted((int(top[k]), int(top[k + 1]))))] = f
    pairs = 0
    for f in range(sm.n_faces):
        c = sm.face_vertices[sm.face_offsets[f]:sm.face_offsets[f + 1]]
        if sm.face_bottom_count[f] < 1 or border[f]:
            continue
        p = below.get(tuple(sorted((int(c[0]), int(c[1])))))
        if p is None or border[p]:
            continue
        pairs += 1
        assert purl[f] == purl[p], (f, names[f], p, names[p])     # a wale keeps its stitch
    increases = (sm.face_top_count() > sm.face_bottom_count).sum()
    assert pairs > 1000 and increases > 0
