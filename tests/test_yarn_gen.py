"""yarn-gen: every stitch type's model, whole yarns on real scenes, the outputs, bad input."""

from __future__ import annotations

import json
import os
import shutil
import subprocess

import h5py
import numpy as np
import pytest

from conftest import label_and_tessellate, run_tool
from stitchmesh.catalog import load_catalog
from stitchmesh.formats.bcc import curves_from_yarns, read_bcc, write_bcc
from stitchmesh.formats.hdf5 import read_stage_file
from stitchmesh.formats.schema import YARN_KIND_NAMES
from stitchmesh.stages.yarn_gen.atlas import FACE_SIZE, atlas_entries, single_face_mesh
from stitchmesh.stages.yarn_gen.kernel import face_models, generate
from stitchmesh.stages.yarn_gen.models import (model_for, port_position, reference_polygon,
                                               square_to_reference)
from stitchmesh.numerics.mvc import mean_value_coordinates
from yarn_checks import (CLEARANCE, closest_approach, face_crossings, sharpest_turn,
                         tangent_jumps)

CATALOG = load_catalog()
OWN_TYPES = """
family = "a test's own stitches"

[[stitch]]
name = "kk2"
bottom = 2
top = 2
actions = "kp"
colour = "#123456"
description = "two loops through two: a shape no built-in type has"

[[stitch]]
name = "ypy2"
bottom = 1
top = 3
actions = "ypy"
colour = "#654321"
"""


def _square_to_face(uv: np.ndarray, b: int, t: int) -> np.ndarray:
    """Unit-square points of a model -> points of the one-face mesh (reference polygon
    scaled to FACE_SIZE), through mean value coordinates as the embedding does."""
    poly = reference_polygon(b, t)
    w = mean_value_coordinates(poly, square_to_reference(np.atleast_2d(uv), b, t))
    return w @ (poly * np.asarray(FACE_SIZE))


def check_one_face(name: str, b: int, t: int, catalog=CATALOG) -> dict:
    """Generate the type's yarn on its own face and check it against its model: every
    crossing seen along the normal is one the model declares, in the declared order; curves
    are C1 and pass through the edge crossings; pieces keep their clearance."""
    mesh = single_face_mesh(name, b, t)
    models, face_model = face_models(mesh, catalog)
    yarns = generate(mesh, models, face_model, 1.0)
    model = model_for(catalog.get(name), b, t)
    # every edge crossing of the face is reached by exactly one yarn end (one face only)
    ends = []
    off = yarns.yarn_offsets
    for y in range(yarns.n_yarns):
        assert not yarns.yarn_closed[y]
        ends += [yarns.point_position[off[y] + 1], yarns.point_position[off[y + 1] - 2]]
    # (a cast-on ignores its bottom edges and a bind-off its top ones, paper 4.3)
    want = [("left",), ("right",)] \
        + [("bottom", i, c) for i in range(b) for c in (0, 1) if name != "cast-on"] \
        + [("top", j, c) for j in range(t) for c in (0, 1) if name != "bind-off"]
    assert len(ends) == len(want)
    port_xy = np.array([_square_to_face(port_position(p, b, t), b, t)[0] for p in want])
    port_xy[:2] = [_wale_point(mesh, b, side) for side in (0, 1)]
    got = np.array(ends)[:, :2]
    dist = np.linalg.norm(got[:, None] - port_xy[None], axis=2)
    assert (dist.min(axis=0) < 1e-9).all(), f"{name}: a crossing of the face's edges is missed"
    assert np.array_equal(np.sort(dist.argmin(axis=0)), np.arange(len(want)))
    assert tangent_jumps(yarns) < 1e-6
    # which yarn is which strand: the strand's ports are the yarn's ends
    strand_of = {}
    for s_idx, s in enumerate(model.strands):
        a = _square_to_face(s.points[0], b, t)[0]
        for y in range(yarns.n_yarns):
            if s.start[0] in ("left", "right"):
                a = _wale_point(mesh, b, 0 if s.start[0] == "left" else 1)
            if np.linalg.norm(yarns.point_position[off[y] + 1, :2] - a) < 1e-9 or \
                    np.linalg.norm(yarns.point_position[off[y + 1] - 2, :2] - a) < 1e-9:
                strand_of.setdefault(y, set()).add(s_idx)
    seen = face_crossings(yarns, mesh, 0)
    declared = [(np.array([c.u, c.v]) * np.asarray(FACE_SIZE), c.over, c.under)
                for c in model.crossings]
    assert len(seen) == len(declared), f"{name} {b}-{t}: {len(seen)} crossings, {len(declared)} declared"
    for point, (y_over, _), (y_under, _), dz in seen:
        pair = strand_of[y_over] | strand_of[y_under]
        # the declared crossing of these two yarns' strands nearest to the one seen
        cands = [d for d in declared if {d[1], d[2]} <= pair]
        assert cands, f"{name} {b}-{t}: yarns cross at {point[:2]} where no crossing is declared"
        d = min(cands, key=lambda d: np.linalg.norm(point[:2] - d[0]))
        assert np.linalg.norm(point[:2] - d[0]) < 0.08 * FACE_SIZE[0]
        assert d[1] in strand_of[y_over] and d[2] in strand_of[y_under], \
            f"{name} {b}-{t}: crossing at {point[:2]} in the wrong order"
        assert dz >= 1.0                    # centre lines a radius apart or more where they cross
    return {"crossings": seen, "clearance": closest_approach(yarns), "model": model}


def _wale_point(mesh, b: int, side: int) -> np.ndarray:
    """The wale crossing of the one-face mesh's left (0) or right (1) wale edge, at its wale
    fraction from the bottom end."""
    k = len(mesh.face_vertices)
    frac = 0.35 if b == 0 else 0.15
    if side == 0:
        bottom, top = mesh.vertices[0], mesh.vertices[k - 1]
    else:
        bottom, top = mesh.vertices[b], mesh.vertices[b + 1]
    return (bottom + frac * (top - bottom))[:2]


@pytest.mark.parametrize("name, b, t", atlas_entries(CATALOG))
def test_every_catalog_type_gets_a_model_with_its_crossings(name, b, t):
    check_one_face(name, b, t)


def test_a_type_from_a_tests_own_toml_file_gets_a_model(tmp_path):
    (tmp_path / "mine.toml").write_text(OWN_TYPES)
    catalog = load_catalog([str(tmp_path)])
    for name, b, t in (("kk2", 2, 2), ("ypy2", 1, 3)):
        out = check_one_face(name, b, t, catalog)
        assert out["crossings"]


def test_knit_and_purl_cross_the_other_way():
    k, p = check_one_face("k", 1, 1), check_one_face("p", 1, 1)
    assert len(k["crossings"]) == len(p["crossings"]) == 4
    order_k = {tuple(np.round(c[0][:2], 6)): c[1][0] for c in k["crossings"]}
    order_p = {tuple(np.round(c[0][:2], 6)): c[1][0] for c in p["crossings"]}
    assert order_k.keys() == order_p.keys()
    # same crossing places, every one with the other yarn on top
    assert all(order_k[x] != order_p[x] for x in order_k)
    # knit: the legs pass over the head of the loop below at its top (the knit side's Vs)
    top = max(k["crossings"], key=lambda c: c[0][1])
    model = k["model"]
    assert model.strands[min(model.crossings, key=lambda c: -c.v).over].role == "row"
    assert top[3] >= 1.0


def test_a_yarn_table_that_leaves_a_crossing_unordered_is_refused(tmp_path):
    (tmp_path / "bad.toml").write_text("""
[[stitch]]
name = "bad"
bottom = 1
top = 1
colour = "#000000"
yarn = { strands = [
  { from = "bottom0.left", to = "top0.right", points = [[0.5, 0.5]] },
  { from = "bottom0.right", to = "top0.left", points = [[0.5, 0.5]] },
  { from = "left", to = "right", points = [[0.5, 0.9]] },
] }
""")
    from stitchmesh.errors import ConfigError

    with pytest.raises(ConfigError, match="over gives no order"):
        model_for(load_catalog([str(tmp_path)]).get("bad"), 1, 1)


# ---- whole scenes --------------------------------------------------------------------------

SCENES = {
    "sheet": ('input = { generator = "sheet", width = 0.06, height = 0.04, columns = 3, rows = 2 }',
              '[scenes.s.pattern]\nedits = [{ op = "pattern", pattern = "garter", rows = [0, 4] },'
              ' { op = "pattern", pattern = "braid-cable", rows = [4, 8] }]\n'),
    "tube": ('input = { generator = "tube", radius = 0.02, height = 0.04, segments = 8, rings = 3 }',
             '[scenes.s.pattern]\nedits = [{ op = "pattern", pattern = "rib-2x2" }]\n'),
    "hat": ('input = { generator = "hat", radius = 0.03, segments = 12, rings = 4 }\n'
            '[scenes.s.label]\nseeds = [{ lowest = "y", extent = "loop" }]',
            '[scenes.s.pattern]\nedits = [{ op = "pattern", pattern = "moss" }]\n'),
}


def scene_yarns(tmp_path, name: str, extra: str = "") -> tuple[str, str]:
    """(yarn-gen output, the stitch mesh it read) of a small scene made by the stage commands."""
    inp, pattern = SCENES[name]
    config = (f'[pipeline]\ndefault_scene = "s"\n[scenes.s]\n{inp.split(chr(10))[0]}\nunits = "m"\n'
              'stitch_size = [0.005, 0.004]\n' + "\n".join(inp.split("\n")[1:]) + "\n" + pattern
              + extra)
    cfg, _, tess = label_and_tessellate(tmp_path, config)
    pat = str(tmp_path / "pattern.h5")
    res = run_tool("stitchmesh-pattern", tess, "--config", cfg, "-o", pat)
    assert res.returncode == 0, res.stderr
    out = str(tmp_path / "yarn-gen.h5")
    res = run_tool("stitchmesh-yarn-gen", pat, "--config", cfg, "-o", out, "--set", "bcc=true",
                   "--set", "obj=true", "--vtk")
    assert res.returncode == 0, res.stderr
    return out, pat


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    return {name: scene_yarns(tmp_path_factory.mktemp(name), name) for name in SCENES}


@pytest.mark.parametrize("name", sorted(SCENES))
def test_scene_yarns_are_whole_continuous_and_clear(scenes, name):
    out, _ = scenes[name]
    sf = read_stage_file(out)
    y, mesh = sf.yarns, sf.mesh
    rows = mesh.n_rows()
    kinds = [YARN_KIND_NAMES[k] for k in y.yarn_kind]
    if name == "sheet":     # one yarn turning at the row ends, both ends tied
        assert y.n_yarns == 1 and not y.yarn_closed.any() and kinds == ["row"]
    else:                   # one closed yarn per row around the tube (paper Fig. 7b)
        assert y.n_yarns == rows and y.yarn_closed.all() and set(kinds) == {"row"}
        assert sorted(y.yarn_row) == list(range(rows))
    assert tangent_jumps(y) < 1e-6
    assert sharpest_turn(y, mesh) < 90.0     # pieces meet at edge crossings without a kink
    # no gap: consecutive control points never farther apart than a face is wide
    step = max(np.linalg.norm(np.diff(y.point_position[y.yarn_offsets[k]:y.yarn_offsets[k + 1]],
                                      axis=0), axis=1).max() for k in range(y.n_yarns))
    lengths = np.linalg.norm(mesh.vertices[mesh.edges[:, 0]] - mesh.vertices[mesh.edges[:, 1]], axis=1)
    assert step < lengths.max()
    assert closest_approach(y) >= CLEARANCE
    # every wale edge is crossed by one yarn, every interior course edge by two (cable edges
    # aside: their loops end below them and start above them)
    crossings = edge_crossings(y, mesh)
    from stitchmesh.formats.schema import EDGE_WALE, FLAG_CABLE

    wale = mesh.edge_label == EDGE_WALE
    interior_course = ~wale & (mesh.edge_faces[:, 1] >= 0) & ((mesh.edge_flags & FLAG_CABLE) == 0)
    assert (crossings[wale] == 1).all()
    assert (crossings[interior_course] == 2).all()
    assert sf.attrs["yarn_embedding_exact"] == 1


def edge_crossings(y, mesh) -> np.ndarray:
    """(E,) how many control points lie on each mesh edge (weights on its two ends only)."""
    lookup = {(int(a), int(b)): e for e, (a, b) in enumerate(mesh.edges)}
    count = np.zeros(mesh.n_edges, np.int64)
    w_off = y.point_weight_offsets
    for p in np.flatnonzero(y.point_face >= 0):
        f = y.point_face[p]
        w = y.point_weights[w_off[p]:w_off[p + 1]]
        corners = mesh.face_vertices[mesh.face_offsets[f]:mesh.face_offsets[f + 1]]
        on = corners[np.abs(w) > 1e-12]
        if len(on) == 2:
            e = lookup.get((int(min(on)), int(max(on))))
            if e is not None:
                count[e] += 1
    return count


def test_each_face_crosses_as_its_stitch_type_says(scenes):
    """On the garter sheet, the head of the loop below passes under the new loop's legs at the
    top of a knit face and over them at the top of a purl face, seen along the face normal."""
    out, _ = scenes["sheet"]
    sf = read_stage_file(out)
    mesh, y = sf.mesh, sf.yarns
    names = mesh.stitch_type_names
    home = np.full(int(y.point_loop.max()) + 1, np.iinfo(np.int64).max)
    ok = y.point_face >= 0
    np.minimum.at(home, y.point_loop[ok], mesh.face_row[y.point_face[ok]])
    checked = {"k": 0, "p": 0}
    from stitchmesh.formats.schema import FLAG_CABLE

    cable_faces = set(mesh.edge_faces[(mesh.edge_flags & FLAG_CABLE) != 0].ravel().tolist())
    for f in range(mesh.n_faces):
        name = names[mesh.face_stitch_type[f]]
        if name not in checked or mesh.face_row[f] == 0 or f in cable_faces:
            continue        # (the cable face's pieces pass beside cable edges: their own test)
        seen = face_crossings(y, mesh, f)
        assert len(seen) == 4, f"face {f} ({name}): {len(seen)} crossings"
        top = max(seen, key=lambda c: np.dot(c[0] - mesh.vertices[mesh.face_vertices[mesh.face_offsets[f]]],
                                             mesh.wale_direction()[f]))
        loop_over = y.point_loop[top[1][1]]
        over_is_head = home[loop_over] < mesh.face_row[f]
        assert over_is_head == (name == "p"), f"face {f} ({name})"
        checked[name] += 1
    assert checked["k"] > 10 and checked["p"] > 10


def test_outputs_bcc_obj_and_views(scenes, tmp_path):
    out, _ = scenes["tube"]
    sf = read_stage_file(out)
    stem = os.path.splitext(out)[0]
    back = read_bcc(stem + ".bcc")
    ref = curves_from_yarns(sf.yarns)
    assert len(back.curves) == sf.yarns.n_yarns and back.curve_type == "C0"
    assert all(np.array_equal(a, b) for a, b in zip(back.curves, ref.curves))
    assert np.array_equal(back.closed, sf.yarns.yarn_closed)
    again = str(tmp_path / "again.bcc")
    write_bcc(again, back)
    assert open(again, "rb").read() == open(stem + ".bcc", "rb").read()   # exact round trip
    obj_lines = [ln for ln in open(stem + ".obj") if ln.startswith("l ")]
    assert len(obj_lines) == sf.yarns.n_yarns
    import pyvista as pv

    view = pv.read(stem + ".vtp")
    assert view.n_cells == sf.yarns.n_yarns
    for array in ("radius", "yarn_id", "stitch_face", "stitch_type", "loop_id"):
        assert array in view.point_data
    assert np.allclose(view.point_data["radius"], sf.yarns.point_radius[0])
    assert set(np.unique(view.cell_data["kind"])) == {0}


PVPYTHON = shutil.which("pvpython")


@pytest.mark.skipif(PVPYTHON is None, reason="pvpython is not installed (apt-get install "
                    "paraview); ParaView loading of the yarn view is not checked")
def test_paraview_opens_the_yarn_view_and_draws_tubes(scenes):
    path = os.path.splitext(scenes["hat"][0])[0] + ".vtp"
    script = os.path.join(os.path.dirname(__file__), "scripts", "pv_arrays.py")
    res = subprocess.run([PVPYTHON, "--force-offscreen-rendering", script, path],
                         capture_output=True, text=True, timeout=300)
    line = next((ln for ln in res.stdout.splitlines() if ln.startswith("JSON")), None)
    assert line, res.stdout + res.stderr
    found = json.loads(line[4:])[path]
    assert found["reader"] == "XMLPolyDataReader"
    assert {"radius", "stitch_type", "loop_id"} <= set(found["point_arrays"])
    assert found["tube_points"] > found["points"]


# ---- bad input -----------------------------------------------------------------------------

def _retyped(src: str, dst: str, face: int, name: str) -> None:
    """Copy a stitch-mesh file, giving ``face`` the stitch type ``name``."""
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as fh:
        names = [n.decode() if isinstance(n, bytes) else n for n in fh["mesh/stitch_type_names"][()]]
        names.append(name)
        del fh["mesh/stitch_type_names"]
        fh["mesh"].create_dataset("stitch_type_names", data=np.array(names, dtype=object),
                                  dtype=h5py.string_dtype("utf-8"))
        colours = np.vstack([fh["mesh/stitch_type_colours"][()], [[9, 9, 9]]]).astype(np.uint8)
        del fh["mesh/stitch_type_colours"]
        fh["mesh/stitch_type_colours"] = colours
        types = fh["mesh/face_stitch_type"][()]
        types[face] = len(names) - 1
        fh["mesh/face_stitch_type"][...] = types


def test_a_type_without_a_model_is_refused_naming_face_and_type(scenes, tmp_path):
    _, pat = scenes["tube"]
    folder = tmp_path / "types"
    folder.mkdir()
    (folder / "plain.toml").write_text('[[stitch]]\nname = "blank"\nbottom = 1\ntop = 1\n'
                                       'colour = "#ffffff"\n')
    bad = str(tmp_path / "bad.h5")
    sf = read_stage_file(pat)
    face = int(np.flatnonzero((sf.mesh.face_bottom_count == 1) & (sf.mesh.face_top_count() == 1))[5])
    _retyped(pat, bad, face, "blank")
    out = tmp_path / "yarns.h5"
    env = dict(os.environ, STITCHMESH_STITCH_TYPES=str(folder))
    res = subprocess.run([os.path.join(os.path.dirname(__import__("sys").executable),
                                       "stitchmesh-yarn-gen"), bad, "-o", str(out)],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 2
    assert f"face {face}" in res.stderr and "'blank'" in res.stderr and "no yarn model" in res.stderr
    assert not out.exists()


def test_a_face_whose_shape_does_not_fit_its_type_is_refused(scenes, tmp_path):
    _, pat = scenes["tube"]
    sf = read_stage_file(pat)
    face = int(np.flatnonzero((sf.mesh.face_bottom_count == 1) & (sf.mesh.face_top_count() == 1))[3])
    bad = str(tmp_path / "bad.h5")
    _retyped(pat, bad, face, "kp")
    out = tmp_path / "yarns.h5"
    res = run_tool("stitchmesh-yarn-gen", bad, "-o", str(out))
    assert res.returncode == 2
    assert f"face {face}" in res.stderr and "'kp'" in res.stderr
    assert not out.exists()


def test_help_lists_the_parameters():
    res = run_tool("stitchmesh-yarn-gen", "--help")
    assert res.returncode == 0
    for name in ("radius", "bcc", "obj", "samples", "stitch_types"):
        assert name in res.stdout


def test_cable_faces_move_loops_by_their_shift_front_over_back(scenes):
    """On the flat sheet (course along x, front +z): every cable piece carries the loop below a
    cable edge to the head the edge's shift names (shift stitches to the right), and where a
    loop crossing in front meets one crossing behind, the front one passes over."""
    from stitchmesh.formats.schema import FLAG_CABLE, POINT_ROLE_NAMES

    out, _ = scenes["sheet"]
    sf = read_stage_file(out)
    mesh, y = sf.mesh, sf.yarns
    cable = np.flatnonzero((mesh.edge_flags & FLAG_CABLE) != 0)
    assert len(cable) >= 8
    mid = mesh.vertices[mesh.edges[cable]].mean(axis=1)
    width = np.median(np.linalg.norm(np.diff(mesh.vertices[mesh.edges[cable]], axis=1)[:, 0], axis=1))
    role = y.point_role == POINT_ROLE_NAMES.index("cable")
    pieces = []              # (source edge, destination edge, points (n, 3))
    off = y.yarn_offsets
    for yy in range(y.n_yarns):
        lo, hi = int(off[yy]), int(off[yy + 1])
        r = role[lo:hi]
        starts = np.flatnonzero(r & ~np.r_[False, r[:-1]])
        for s0 in starts:
            s1 = s0
            while s1 + 1 < len(r) and r[s1 + 1]:
                s1 += 1
            before, after = y.point_position[lo + s0 - 1], y.point_position[lo + s1 + 1]
            # the loop's ends: the cable edges nearest the points it leaves and reaches
            src = cable[np.argmin(np.linalg.norm(mid[:, :2] - before[:2], axis=1))]
            dst = cable[np.argmin(np.linalg.norm(mid[:, :2] - after[:2], axis=1))]
            if before[1] > after[1]:            # traversed from above: swap
                src, dst = dst, src
            pieces.append((src, dst, y.point_position[lo + s0 - 1:lo + s1 + 2]))
    assert len(pieces) == 2 * len(cable)        # two legs per loop
    for src, dst, _ in pieces:
        moved = (mesh.vertices[mesh.edges[dst]].mean(axis=0)[0]
                 - mesh.vertices[mesh.edges[src]].mean(axis=0)[0]) / width
        assert round(moved) == mesh.edge_cable_shift[src]
    crossed = 0
    for a in range(len(pieces)):
        for b in range(a + 1, len(pieces)):
            oa, ob = mesh.edge_cable_order[pieces[a][0]], mesh.edge_cable_order[pieces[b][0]]
            if oa == ob:
                continue
            from yarn_checks import crossings_2d

            pa, pb = pieces[a][2], pieces[b][2]
            for k, t, m, s in crossings_2d(pa[:, :2], pb[:, :2]):
                za = pa[k, 2] + t * (pa[k + 1, 2] - pa[k, 2])
                zb = pb[m, 2] + s * (pb[m + 1, 2] - pb[m, 2])
                assert (za > zb) == (oa > ob)
                crossed += 1
    assert crossed >= len(cable)


def test_a_cable_repeat_cut_by_partial_tiling_is_made_plain(tmp_path):
    """A flaring tube whose increases shift the braid's wales: where the tiling cuts a cable
    repeat, pattern makes its cable edges plain (their loops would leave the run) and
    yarn-gen runs."""
    from stitchmesh.formats.schema import FLAG_CABLE
    from stitchmesh.numerics.cables import broken_runs

    config = ('[pipeline]\ndefault_scene = "s"\n[scenes.s]\n'
              'input = { generator = "tapered_tube", radius_bottom = 0.04, radius_top = 0.05, '
              'height = 0.08, segments = 8, rings = 3 }\n'
              'units = "m"\nstitch_size = [0.005, 0.004]\n'
              '[scenes.s.pattern]\nedits = [{ op = "pattern", pattern = "braid-cable", tiling = "partial" }]\n')
    cfg, _, tess = label_and_tessellate(tmp_path, config)
    pat = str(tmp_path / "pattern.h5")
    res = run_tool("stitchmesh-pattern", tess, "--config", cfg, "-o", pat)
    assert res.returncode == 0, res.stderr
    mesh = read_stage_file(pat).mesh
    cable = (mesh.edge_flags & FLAG_CABLE) != 0
    assert cable.any() and not broken_runs(mesh, cable, mesh.edge_cable_shift)
    assert "cut by the tiling" in res.stderr
    res = run_tool("stitchmesh-yarn-gen", pat, "-o", str(tmp_path / "y.h5"))
    assert res.returncode == 0, res.stderr


def test_mismatched_wale_directions_give_small_closed_pieces(tmp_path):
    """A sheet knitted from both its bottom and its top, rows meeting head to head (paper 4.4,
    Fig. 8): the row yarns stop at the seam and the yarn between two neighbouring stitches on
    either side of it closes into a small piece of four faces."""
    config = ('[pipeline]\ndefault_scene = "s"\n[scenes.s]\n'
              'input = { generator = "sheet", width = 0.04, height = 0.04, columns = 2, rows = 4 }\n'
              'units = "m"\nstitch_size = [0.005, 0.004]\n'
              '[scenes.s.label]\nseeds = [{ lowest = "y" }, { lowest = "-y" }]\nauto_flip = false\n')
    _, _, tess = label_and_tessellate(tmp_path, config)
    out = str(tmp_path / "y.h5")
    res = run_tool("stitchmesh-yarn-gen", tess, "-o", out)
    assert res.returncode == 0, res.stderr
    sf = read_stage_file(out)
    mesh, y = sf.mesh, sf.yarns
    seam = mesh.mismatched_edges()
    assert len(seam) == 8
    pieces = np.flatnonzero(y.yarn_kind == YARN_KIND_NAMES.index("mismatch"))
    assert len(pieces) == len(seam) - 1 and y.yarn_closed[pieces].all()
    beside = set(mesh.edge_faces[seam].ravel().tolist())
    for k in pieces:
        faces = set(y.point_face[y.yarn_offsets[k]:y.yarn_offsets[k + 1]].tolist())
        assert faces <= beside and len(faces) == 4
    assert closest_approach(y) >= CLEARANCE and tangent_jumps(y) < 1e-6
