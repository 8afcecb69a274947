"""The knitout kernel (issue 32, first slice): stitch meshes built by the stage kernels (label,
tessellate, pattern) become knitout programs that run on knitout-interpreter's virtual machine
with full validation, and whose knit graph equals ours: loops per course, which loop each is
pulled through, knit or purl. The kernel is imported directly (the stage's entry point is not
registered yet)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

pytest.importorskip("knitout_interpreter")

from hypothesis import given, settings, strategies as st  # noqa: E402

from stitchmesh.catalog import load_catalog  # noqa: E402
from stitchmesh.numerics import generators  # noqa: E402
from stitchmesh.registry import stage_defaults  # noqa: E402
from stitchmesh.stages.knitout.kernel import KnitoutError, Machine, knitout  # noqa: E402
from stitchmesh.stages.knitout.loops import KNIT, PURL  # noqa: E402
from stitchmesh.stages.knitout.schedule import BACK, FRONT  # noqa: E402
from stitchmesh.stages.knitout.verify import (compare, our_courses, run_program,  # noqa: E402
                                              verify)

STITCH = (0.005, 0.004)          # course, wale (m)


def stitch_mesh(generator: str, pattern: str | None = None, **kw):
    """A built-in mesh labelled, tessellated at STITCH and patterned (partial tiling) by the
    stage kernels."""
    from stitchmesh.stages.label.kernel import label_mesh
    from stitchmesh.stages.pattern.kernel import run_edits
    from stitchmesh.stages.pattern.library import PatternLibrary
    from stitchmesh.stages.tessellate.kernel import tessellate

    v, o, c = generators.GENERATORS[generator](**kw)
    labelled = label_mesh(v, o, c, stage_defaults("label")).mesh
    res = tessellate(labelled, STITCH, stage_defaults("tessellate"))
    if pattern is None:
        return res.mesh
    cat = load_catalog()
    return run_edits(res.mesh, res.input_mesh, [{"op": "pattern", "pattern": pattern,
                                                 "tiling": "partial"}], cat,
                     PatternLibrary(cat)).mesh


def sheet(columns: int, rows: int, pattern: str | None = None):
    return stitch_mesh("sheet", pattern, width=STITCH[0] * columns, height=STITCH[1] * rows,
                       columns=1, rows=1)


@pytest.fixture(scope="module")
def meshes():
    """The test meshes: a 10x8 stockinette sheet, 2x2 and 1x1 rib sheets, a stockinette tube
    and a 2x2 rib tube (16 stitches round, 8 rows)."""
    tube = dict(radius=0.012, height=0.032, segments=8, rings=2)
    return {"stockinette": sheet(10, 8), "rib-2x2": sheet(10, 8, "rib-2x2"),
            "rib-1x1": sheet(10, 8, "rib-1x1"), "tube": stitch_mesh("tube", **tube),
            "rib-tube": stitch_mesh("tube", "rib-2x2", **tube)}


def knitted(mesh, machine: Machine = Machine()):
    res = knitout(mesh, machine)
    return res, verify(res.model, res.program, machine)


def types_of(mesh) -> np.ndarray:
    return np.asarray([str(mesh.stitch_type_names[t]) for t in mesh.face_stitch_type])


def types(mesh) -> Counter:
    return Counter(str(mesh.stitch_type_names[t]) for t in mesh.face_stitch_type)


def check_equal(mesh, res, v) -> None:
    """Zero violations, our graph equals the machine's, one loop per top course edge."""
    assert v.violations == []
    assert v.differences == []
    made = mesh.face_top_count()
    made[types_of(mesh) == "cast-on"] = np.maximum(made[types_of(mesh) == "cast-on"], 1)
    assert v.loops == res.model.n_loops == int(made.sum())     # one loop per top edge
    assert v.passes == res.program.passes
    rows = [len(x) for x in res.model.row_loops]
    assert v.loops == sum(rows)
    assert v.course_loops == our_courses(res.model, res.program)


@pytest.mark.parametrize("name", ["stockinette", "rib-2x2", "rib-1x1", "tube", "rib-tube"])
def test_meshes_knit_on_the_virtual_machine_as_our_graph(meshes, name):
    mesh = meshes[name]
    res, v = knitted(mesh)
    check_equal(mesh, res, v)
    rows = [len(x) for x in res.model.row_loops]
    assert rows == [16 if "tube" in name else 10] * 8
    # knit-graphs starts a course where a loop works one of the course: the bind-off chain
    assert v.course_loops == rows[:-1] + [1] * rows[-1]
    purls = types(mesh)["p"]
    assert int(np.count_nonzero(res.model.loop_pull == PURL)) == purls
    assert (purls > 0) == (name not in ("stockinette", "tube"))


def test_purls_are_back_bed_knits_on_a_flat_piece(meshes):
    res, _ = knitted(meshes["rib-2x2"])
    p, m = res.program, res.model
    knit_row = (m.loop_row > 0) & (m.loop_row < len(m.rows) - 1)
    assert np.all(p.loop_bed[knit_row & (m.loop_pull == PURL)] == BACK)
    assert np.all(p.loop_bed[knit_row & (m.loop_pull == KNIT)] == FRONT)
    assert np.all(p.loop_side == 1)
    assert p.transfers > 18                    # the rib's transfers beyond the bind-off's


def test_a_tube_is_knitted_at_half_gauge_on_both_beds(meshes):
    res, _ = knitted(meshes["rib-tube"])
    p, m = res.program, res.model
    knit_row = (m.loop_row > 0) & (m.loop_row < len(m.rows) - 1)
    front_half = p.loop_needle % 2 == 0
    assert np.all((p.loop_side == 1) == front_half)
    # a knit stays on its half's bed, a purl goes to the empty needle opposite
    home = np.where(front_half, FRONT, BACK)
    assert np.all(p.loop_bed[knit_row & (m.loop_pull == KNIT)]
                  == home[knit_row & (m.loop_pull == KNIT)])
    assert np.all(p.loop_bed[knit_row & (m.loop_pull == PURL)]
                  == 1 - home[knit_row & (m.loop_pull == PURL)])
    assert p.max_rack == 2                       # the chain bind-off along a half-gauge bed


def test_the_loop_map_follows_the_rows(meshes):
    res, _ = knitted(meshes["stockinette"])
    p, m = res.program, res.model
    assert np.all(p.loop_pass >= 0)
    for r in range(1, len(m.rows)):
        assert p.loop_pass[m.row_loops[r]].min() > p.loop_pass[m.row_loops[r - 1]].max()
    # each loop of a knit row sits on the needle of the loop it is pulled through
    for x in np.flatnonzero((m.loop_row > 0) & (m.loop_row < len(m.rows) - 1)):
        assert p.loop_needle[x] == p.loop_needle[m.loop_parents[x][0]]
    assert sorted(p.loop_needle[m.row_loops[0]]) == list(range(10))
    text = res.text
    assert text.startswith(";!knitout-2\n")
    assert [ln.split()[0] for ln in p.lines if ln.split()[0] in
            ("inhook", "releasehook", "outhook")] == ["inhook", "releasehook", "outhook"]


# the built-in library on a 12x10 sheet: knitted, or refused naming what has no plan
LIBRARY = {"basketweave": None, "braid-cable": "cable edge", "diagonal-eyelets": None,
           "flame-ribbing": "'kyk'", "garter": None, "moss": None, "reverse-stockinette": None,
           "rib-1x1": None, "rib-2x2": None, "ridged-feather": None, "seed": None,
           "stockinette": None}


@pytest.mark.parametrize("pattern", sorted(LIBRARY))
def test_library_patterns(pattern):
    mesh = sheet(12, 10, pattern)
    refusal = LIBRARY[pattern]
    if refusal is None:
        check_equal(mesh, *knitted(mesh))
        return
    with pytest.raises(KnitoutError, match=refusal) as err:
        knitout(mesh, Machine())
    assert err.value.faces and str(err.value).startswith(("face ", "edge "))


def test_lace_decreases_and_yarn_overs():
    """k2tog / ssk (d12k, d21k) stacked by transfers in their stacking order (the front loop
    arrives last), yarn-overs tucked on the needle they leave empty (ridged feather: d21k,
    yk, ky, d12k)."""
    mesh = sheet(12, 10, "ridged-feather")
    res, v = knitted(mesh)
    check_equal(mesh, res, v)
    m = res.model
    two = [x for x in range(m.n_loops) if len(m.loop_parents[x]) == 2]
    none = [x for x in range(m.n_loops) if m.loop_row[x] > 0 and not m.loop_parents[x]]
    assert len(two) == types(mesh)["d21k"] + types(mesh)["d12k"] == 8
    assert len(none) == types(mesh)["yk"] + types(mesh)["ky"] == 8
    # the stacking order is compared: the other order (ssk for k2tog) is seen
    import copy

    flipped = copy.deepcopy(m)
    for x in two:
        flipped.loop_parents[x] = flipped.loop_parents[x][::-1]
    ex, _ = run_program(res.text, Machine())
    found = compare(flipped, res.program, ex.resulting_knit_graph)
    assert len(found) == 8 and all("stacked" in d for d in found)
    needle = res.program.loop_needle
    for r in range(1, len(m.rows)):          # a row keeps its needles: no empty needle left
        assert sorted(needle[m.row_loops[r]]) == sorted(needle[m.row_loops[r - 1]])
    assert 1 <= res.program.max_rack <= 2


def test_lace_on_a_tube():
    """Lace on a half-gauge tube: a one-stitch move is two needles (rack 2); ridged
    feather's two-stitch moves need rack 4, refused at the default limit naming the row."""
    tube = dict(radius=0.016, height=0.048, segments=8, rings=3)
    mesh = stitch_mesh("tube", "diagonal-eyelets", **tube)
    res, v = knitted(mesh)
    check_equal(mesh, res, v)
    assert types(mesh)["d12k"] == types(mesh)["yk"] == 12 and res.program.max_rack == 2
    mesh = stitch_mesh("tube", "ridged-feather", **tube)
    with pytest.raises(KnitoutError, match="row 1 needs a transfer at rack -4") as err:
        knitout(mesh, Machine())
    assert sorted(err.value.faces) == np.flatnonzero(mesh.face_row == 1).tolist()
    res, v = knitted(mesh, Machine(rack_limit=4))
    check_equal(mesh, res, v)


TAPERED = {"narrowing": dict(radius_bottom=0.02, radius_top=0.01, height=0.04, segments=8,
                             rings=5),
           "widening": dict(radius_bottom=0.01, radius_top=0.02, height=0.04, segments=8,
                            rings=5),
           "narrowing twice": dict(radius_bottom=0.025, radius_top=0.012, height=0.06,
                                   segments=8, rings=6)}


@pytest.mark.parametrize("name", sorted(TAPERED))
def test_tapered_tubes_shift_their_loops(name):
    """Shaping rows of a tube (24 -> 16 with 8 d21k, 16 -> 24 with 8 yk, 32 -> 16): the
    loops below shifted to the new half-gauge ring two needles a round (rack 2), the
    decreases stacked in order."""
    mesh = stitch_mesh("tapered_tube", **TAPERED[name])
    res, v = knitted(mesh)
    check_equal(mesh, res, v)
    rows = [len(x) for x in res.model.row_loops]
    assert len(set(rows)) == (3 if name == "narrowing twice" else 2)
    assert res.program.max_rack == 2
    assert (rows[-1] < rows[0]) == (name != "widening")
    assert abs(rows[-1] - rows[0]) == types(mesh)["d21k"] + types(mesh)["yk"]


def relabelled(mesh, table: dict):
    """``mesh`` with the stitch types renamed by ``table`` (same shapes)."""
    from dataclasses import replace

    names = [str(n) for n in mesh.stitch_type_names]
    names += [n for n in table.values() if n not in names]
    now = [table.get(str(mesh.stitch_type_names[t]), str(mesh.stitch_type_names[t]))
           for t in mesh.face_stitch_type]
    return replace(mesh, stitch_type_names=names,
                   face_stitch_type=np.asarray([names.index(n) for n in now], np.int16))


def test_purl_decreases():
    """Purl decreases (d21p) shaping a reverse-stockinette tube, and d21yp lace on a tube,
    knit as ours; a flat row where purl decreases' loops would pass knits' waiting loops is
    refused naming the row."""
    tube = stitch_mesh("tapered_tube", **TAPERED["narrowing"])
    mesh = relabelled(tube, {"d21k": "d21p", "k": "p"})
    check_equal(mesh, *knitted(mesh))
    lace = stitch_mesh("tube", "eyelet-rows", radius=0.016, height=0.048, segments=8, rings=3)
    mesh = relabelled(lace, {"d12yk": "d21yp"})
    check_equal(mesh, *knitted(mesh))
    mesh = relabelled(sheet(12, 10, "diagonal-eyelets"), {"d12k": "d12p"})
    with pytest.raises(KnitoutError, match="knit and purl stitches moving past each other"):
        knitout(mesh, Machine())


def test_knitspeak_tubes():
    """The KnitSpeak lace tube (eyelet-rows.ks: k2tog and its yarn-over in one face, d12yk)
    knits; the cable tube (crosses.ks) is refused naming a face it has no plan for."""
    tube = dict(radius=0.016, height=0.048, segments=8, rings=3)
    mesh = stitch_mesh("tube", "eyelet-rows", **tube)
    res, v = knitted(mesh)
    check_equal(mesh, res, v)
    assert types(mesh)["d12yk"] == 16
    mesh = stitch_mesh("tube", "crosses", **tube)
    with pytest.raises(KnitoutError, match="has stitch type 's', which has no machine plan"):
        knitout(mesh, Machine())


def test_shaping_keeps_the_stacking_order():
    import copy

    mesh = stitch_mesh("tapered_tube", **TAPERED["narrowing"])
    res, _ = knitted(mesh)
    flipped = copy.deepcopy(res.model)
    two = [x for x in range(flipped.n_loops) if len(flipped.loop_parents[x]) == 2]
    for x in two:
        flipped.loop_parents[x] = flipped.loop_parents[x][::-1]
    ex, _ = run_program(res.text, Machine())
    found = compare(flipped, res.program, ex.resulting_knit_graph)
    assert len(two) == 8 and len(found) == 8 and all("stacked" in d for d in found)


def test_the_hat_knits_to_its_crown():
    """The hat: a tube narrowed twice (24 -> 16 -> 8, d21k) and bound off at its crown, whose
    triangles (bind-off faces of 1 bottom and no top edge) make their chain loops too."""
    mesh = stitch_mesh("hat", radius=0.02, segments=8, rings=4)
    res, v = knitted(mesh)
    assert v.ok
    rows = [len(x) for x in res.model.row_loops]
    assert rows == [24, 24, 24, 16, 16, 8, 8, 8] and v.loops == sum(rows)
    assert v.passes == res.program.passes
    crown = res.model.loop_row == len(rows) - 1
    assert np.all(res.model.loop_edge[crown] == -1) and np.all(res.model.loop_edge[~crown] >= 0)
    assert v.course_loops == our_courses(res.model, res.program)



@pytest.fixture(scope="module")
def moss_hat():
    """The hat scene's stitch mesh (pipeline.toml [scenes.hat]): the hat generator (radius
    0.09 m, 24 segments, 8 rings) labelled from its whole lowest border loop, tessellated at
    STITCH and patterned in moss (full tiling), 2400 loops in 32 rows, 120 round narrowed to 24."""
    from stitchmesh.stages.label.kernel import label_mesh
    from stitchmesh.stages.pattern.kernel import run_edits
    from stitchmesh.stages.pattern.library import PatternLibrary
    from stitchmesh.stages.tessellate.kernel import tessellate

    v, o, c = generators.GENERATORS["hat"](radius=0.09, segments=24, rings=8)
    label = stage_defaults("label")
    label["seeds"] = [{"lowest": "y", "extent": "loop"}]
    res = tessellate(label_mesh(v, o, c, label).mesh, STITCH, stage_defaults("tessellate"))
    cat = load_catalog()
    return run_edits(res.mesh, res.input_mesh, [{"op": "pattern", "pattern": "moss"}], cat,
                     PatternLibrary(cat)).mesh


@pytest.mark.parametrize("rack_limit", [2, 4])
def test_the_moss_hat_knits_its_shaping_rows(moss_hat, rack_limit):
    """The moss hat's shaping rows (120 -> 96 -> 72 -> 48 -> 24) shift loops that moss keeps
    on both beds; a loop leaving a transit needle must not be taken along by a transfer from
    that needle (the virtual machine once found knits on empty needles at rack_limit 4, and at
    rack_limit 2 stacks merged, needing rack 4 in row 26). It knits at the default rack 2."""
    res, v = knitted(moss_hat, Machine(rack_limit=rack_limit))
    assert v.violations == [] and v.differences == []
    rows = [len(x) for x in res.model.row_loops]
    assert rows == [120] * 6 + [96] * 8 + [72] * 8 + [48] * 4 + [24] * 6
    assert v.loops == res.model.n_loops == sum(rows) and v.passes == res.program.passes
    assert v.course_loops == our_courses(res.model, res.program)
    crown = res.model.loop_row == len(rows) - 1          # the crown's triangles: no top edge
    assert np.all(res.model.loop_edge[crown] == -1) and np.all(res.model.loop_edge[~crown] >= 0)
    assert 0 < int(np.count_nonzero(res.model.loop_pull == PURL)) < res.model.n_loops
    assert 2 <= res.program.max_rack <= rack_limit


def test_the_moss_hat_at_rack_1_is_refused_naming_its_first_shaping_row(moss_hat):
    """Shifting loops along a half-gauge tube takes rack 2: refused naming row 6."""
    with pytest.raises(KnitoutError, match=r"^row 6: .*rack 2, beyond the rack limit 1"):
        knitout(moss_hat, Machine(rack_limit=1))

@settings(max_examples=8, deadline=None)
@given(columns=st.integers(1, 14), rows=st.integers(2, 9))
def test_flat_sizes(columns, rows):
    mesh = sheet(columns, rows)
    res, v = knitted(mesh)
    check_equal(mesh, res, v)
    assert [len(x) for x in res.model.row_loops] == [columns] * rows


@pytest.mark.parametrize("segments,radius,around", [(5, 0.005, 5), (6, 0.006, 6),
                                                    (7, 0.011, 14)])
def test_tube_sizes(segments, radius, around):
    mesh = stitch_mesh("tube", radius=radius, height=0.012, segments=segments, rings=1)
    res, v = knitted(mesh)
    check_equal(mesh, res, v)
    assert res.figures()["tube"]
    assert [len(x) for x in res.model.row_loops] == [around] * 3


def test_a_face_type_with_no_plan_is_refused_naming_the_face(meshes):
    mesh = meshes["stockinette"]
    names = [str(n) for n in mesh.stitch_type_names]
    f = int(np.flatnonzero(mesh.face_row == 3)[4])
    broken = mesh.face_stitch_type.copy()
    broken[f] = names.index("kyk")
    from dataclasses import replace

    with pytest.raises(KnitoutError) as err:
        knitout(replace(mesh, face_stitch_type=broken), Machine())
    assert f"face {f}" in str(err.value) and "'kyk'" in str(err.value)
    assert err.value.faces == [f]


def test_machine_limits_are_refused(meshes):
    with pytest.raises(KnitoutError, match="needs 10 needles"):
        knitout(meshes["stockinette"], Machine(width=9))
    with pytest.raises(KnitoutError, match="beyond the rack limit 1"):
        knitout(meshes["tube"], Machine(rack_limit=1))
    knitted_narrow = knitted(meshes["stockinette"], Machine(width=10, rack_limit=1))
    check_equal(meshes["stockinette"], *knitted_narrow)


def test_the_verification_sees_violations_and_other_graphs(meshes):
    res, _ = knitted(meshes["rib-tube"])
    lines = res.program.lines
    _, v = run_program("\n".join(lines[:6] + ["knit + f0 3"] + lines[6:]), Machine())
    assert any("Inactive_Carrier" in x for x in v)
    _, v = run_program("\n".join(lines + ["rack 3"]), Machine())
    assert any("Max_Rack" in x for x in v)
    i = next(k for k, ln in enumerate(lines) if ln.startswith("knit - b"))
    wrong = list(lines)
    wrong[i] = wrong[i].replace(" b", " f", 1)        # a back-half knit on the front bed
    ex, v = run_program("\n".join(wrong), Machine())
    assert compare(res.model, res.program, ex.resulting_knit_graph)


def pattern_file(tmp_path, columns: int = 6, rows: int = 5) -> str:
    """A tessellated stockinette sheet written as a stitch-mesh file."""
    from stitchmesh.formats.hdf5 import KIND_STITCH, StageFile, provenance, write_stage_file
    from stitchmesh.stages.label.kernel import label_mesh
    from stitchmesh.stages.tessellate.kernel import tessellate

    v, o, c = generators.sheet(STITCH[0] * columns, STITCH[1] * rows, 1, 1)
    res = tessellate(label_mesh(v, o, c, stage_defaults("label")).mesh, STITCH,
                     stage_defaults("tessellate"))
    source = str(tmp_path / "pattern.h5")
    write_stage_file(source, StageFile(KIND_STITCH, res.mesh, provenance("test", {}, "x", "m"),
                                       res.input_mesh))
    return source


def test_the_stage_writes_the_loop_map_and_the_program(tmp_path):
    """The stage's file work (stages/knitout/cli.py, without the entry point): a pattern
    file in, a stitch-mesh file with the /knitout loop map and <stem>.k out."""
    import h5py

    from stitchmesh.formats.hdf5 import read_stage_file
    from stitchmesh.stages.knitout.cli import knit_file, write_outputs
    from stitchmesh.stages.knitout.spec import STAGE

    source, output = pattern_file(tmp_path), str(tmp_path / "knitout.h5")
    params = STAGE.defaults()
    sf, result, check = knit_file(source, params)
    assert check.ok and check.loops == 30
    write_outputs(output, sf, result, str(tmp_path / "knitout.k"))
    back = read_stage_file(output)
    assert back.mesh.n_faces == 30
    with h5py.File(output) as fh:
        g = fh["knitout"]
        assert sorted(g) == sorted(["loop_bed", "loop_edge", "loop_face", "loop_needle",
                                    "loop_pass", "loop_pull", "loop_row"])
        assert np.array_equal(g["loop_needle"][()], result.program.loop_needle)
        assert int(g.attrs["passes"]) == result.program.passes == check.passes
    from knitout_interpreter.run_knitout import run_knitout

    _, _, graph = run_knitout(str(tmp_path / "knitout.k"))
    assert graph.loop_count == 30


def test_the_stage_runs_as_a_registered_command(tmp_path):
    """python -m stitchmesh.stages.knitout, with the entry point pyproject.toml is to carry
    declared by a distribution of its own on PYTHONPATH."""
    import os
    import subprocess
    import sys

    info = tmp_path / "ep" / "knitoutstage-0.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: knitoutstage\nVersion: 0.0\n")
    (info / "entry_points.txt").write_text("[stitchmesh.stages]\n"
                                           "knitout = stitchmesh.stages.knitout.spec:STAGE\n")
    source, output = pattern_file(tmp_path, 4, 3), str(tmp_path / "out" / "knit.h5")
    env = dict(os.environ, PYTHONPATH=str(tmp_path / "ep"))
    run = subprocess.run([sys.executable, "-m", "stitchmesh.stages.knitout", source, "-o", output,
                          "--set", "rack_limit=1"], env=env, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr
    assert "no violations, 12 loops" in run.stderr
    assert os.path.exists(output) and os.path.exists(str(tmp_path / "out" / "knit.k"))
    run = subprocess.run([sys.executable, "-m", "stitchmesh.stages.knitout", source, "-o", output,
                          "--set", "width=3"], env=env, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 2 and "needs 4 needles" in run.stderr
    assert not os.path.exists(output)
