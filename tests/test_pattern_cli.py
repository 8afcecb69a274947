"""stitchmesh-pattern end to end: config edits, listings, --check, --extract, and refusals that
exit 2 and write nothing."""

from __future__ import annotations

import os

import numpy as np

from conftest import run_tool
from stitchmesh.formats import read_stage_file

CONFIG = """
[pipeline]
default_scene = "swatch"

[scenes.swatch]
input = {{ generator = "sheet", width = 1.2, height = 1.0, columns = 4, rows = 2 }}
stitch_size = 0.1
stages = ["label", "tessellate", "pattern"]

[scenes.swatch.pattern]
{pattern}
"""


def build(tmp_path, pattern: str = "edits = []"):
    cfg = tmp_path / "pipeline.toml"
    cfg.write_text(CONFIG.format(pattern=pattern))
    label, tess = tmp_path / "label.h5", tmp_path / "tessellate.h5"
    assert run_tool("stitchmesh-label", "--config", str(cfg), "-o", str(label)).returncode == 0
    res = run_tool("stitchmesh-tessellate", str(label), "--config", str(cfg), "-o", str(tess))
    assert res.returncode == 0, res.stderr
    return str(cfg), str(tess)


def refused(res, out, *words):
    assert res.returncode == 2, res.stdout + res.stderr
    for w in words:
        assert w in res.stderr, res.stderr
    assert not os.path.exists(out)


def test_help_and_listings():
    assert run_tool("stitchmesh-pattern", "--help").returncode == 0
    res = run_tool("stitchmesh-pattern", "--list-stitches")
    assert res.returncode == 0 and "d213k" in res.stdout and "cast-on" in res.stdout
    res = run_tool("stitchmesh-pattern", "--list-patterns")
    assert res.returncode == 0 and "flame-ribbing" in res.stdout and "cables" in res.stdout


def test_pattern_from_config_then_extract_the_text(tmp_path):
    cfg, tess = build(tmp_path, 'edits = [{ op = "pattern", pattern = "flame-ribbing", rows = [1, 7] }]')
    out = tmp_path / "pattern.h5"
    res = run_tool("stitchmesh-pattern", tess, "--config", cfg, "-o", str(out), "--vtk")
    assert res.returncode == 0, res.stderr
    sf = read_stage_file(str(out))
    assert sf.attrs["stage"] == "pattern" and sf.mesh.stitch_type_colours is not None
    names = set(np.array(sf.mesh.stitch_type_names)[sf.mesh.face_stitch_type])
    assert {"kyk", "d213k", "p"} <= names
    assert (tmp_path / "pattern.vtu").exists()
    res = run_tool("stitchmesh-pattern", str(out), "--extract", "1:3")
    assert res.returncode == 0, res.stderr
    rows = res.stdout.splitlines()[2:]
    assert rows == ["p kyk p2 kyk p2 kyk p2 kyk p", "p k3 p2 k3 p2 k3 p2 k3 p"]


def test_check_a_pattern_file(tmp_path):
    good = tmp_path / "mine.pattern"
    good.write_text("name: mine\nk2 p2\np2 k2\n")
    res = run_tool("stitchmesh-pattern", "--check", str(good))
    assert res.returncode == 0 and "4 stitches x 2 rows" in res.stdout
    bad = tmp_path / "bad.pattern"
    bad.write_text("k2 p2\nk kyq p\n")
    res = run_tool("stitchmesh-pattern", "--check", str(bad))
    assert res.returncode == 2
    assert "bad.pattern: line 2, column 3: unknown stitch type 'kyq'" in res.stderr
    assert "nearest known:" in res.stderr


def test_refusals_write_nothing(tmp_path):
    _, tess = build(tmp_path)
    out = str(tmp_path / "p.h5")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "uneven.pattern").write_text("k p\nk kyk p\n")
    (mine / "typo.pattern").write_text("k p\nk pq\n")

    def run(edits: str, *words):
        cfg = tmp_path / "c.toml"
        cfg.write_text(CONFIG.format(pattern=f'pattern_dirs = ["mine"]\nedits = [{edits}]'))
        refused(run_tool("stitchmesh-pattern", tess, "--config", str(cfg), "-o", out), out, *words)

    run('{ op = "pattern", pattern = "uneven" }', "uneven.pattern: line 2",
        "row 2 takes 3 stitches from below, but row 1 (line 1) gives 2")
    run('{ op = "pattern", pattern = "typo" }', "typo.pattern: line 2, column 3",
        "unknown stitch type 'pq'", "nearest known")
    run('{ op = "pattern", pattern = "basketweave", tiling = "full" }',
        "8 stitches wide", "does not divide the region's 12 stitches")
    run('{ op = "pattern", pattern = "flame-ribbing", rows = [1, 5] }', "6 rows high",
        "region's 4 rows")
    run('{ op = "pattern", pattern = "flame-ribbin" }', "no pattern named", "flame-ribbing")
    run('{ op = "set_type", faces = [5], type = "kyk" }', "face 5 is 1-1")
    sm = read_stage_file(tess).mesh
    inner_course = int(np.flatnonzero((sm.edge_label == 2) & (sm.edge_faces[:, 1] >= 0))[20])
    run(f'{{ op = "collapse_course", edge = {inner_course} }}', "edit 0 (collapse_course) breaks "
        "an invariant", "stitch type matches counts")
    run('{ op = "splt_course", edge = 30 }', "unknown edit op", "split_course")


def test_knitspeak_files_in_edits_and_both_ways(tmp_path):
    """A .ks file named in an edit is tiled like a pattern (and with repeats = N); a broken
    one is refused naming its line and column, and nothing is written; --from-knitspeak and
    --to-knitspeak convert both ways."""
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "rib.ks").write_text("(rib)\nRow 1 (RS): *k2, p2; rep from * to last 2 sts, k2.\n"
                                 "Row 2 (WS): *p2, k2; rep from * to last 2 sts, p2.\n")
    (mine / "bad.ks").write_text("Row 1 (RS): k2, bunny ears dec.\n")
    cfg, tess = build(tmp_path, 'edits = [{ op = "pattern", pattern = "mine/rib.ks" }]')
    out = str(tmp_path / "p.h5")
    res = run_tool("stitchmesh-pattern", tess, "--config", cfg, "-o", out)
    assert res.returncode == 0, res.stderr
    sm = read_stage_file(out).mesh
    names = [sm.stitch_type_names[t] for t in sm.face_stitch_type]
    assert names.count("k") == names.count("p") > 0          # a 2x2 rib: as many k as p

    def refused_with(edits, *words):
        c = tmp_path / "c.toml"
        c.write_text(CONFIG.format(pattern=f"edits = [{edits}]"))
        refused(run_tool("stitchmesh-pattern", tess, "--config", str(c), "-o", out), out, *words)

    os.remove(out)
    refused_with('{ op = "pattern", pattern = "mine/bad.ks" }', "bad.ks: line 1, column 17",
                 "'bunny ears dec' on a RS row has no stitch type")
    refused_with('{ op = "pattern", pattern = "rib-2x2", repeats = 2 }',
                 "repeats applies to KnitSpeak")
    refused_with('{ op = "pattern", pattern = "mine/rib.ks", repeats = 99 }',
                 "repeats must be a whole number from 0 to 64")
    res = run_tool("stitchmesh-pattern", "--from-knitspeak", str(mine / "rib.ks"),
                   "--repeats", "1")
    assert res.returncode == 0 and res.stdout.splitlines()[-2:] == ["k2 p2 k2"] * 2, res.stdout
    res = run_tool("stitchmesh-pattern", "--to-knitspeak", "braid-cable", "--flat")
    assert res.returncode == 0 and "Row 1 (RS): *p2, k2, 2/2 RC, p2; rep from *." in res.stdout
    res = run_tool("stitchmesh-pattern", "--check", str(mine / "rib.ks"))
    assert res.returncode == 0 and "4 stitches x 2 rows, ok" in res.stdout
