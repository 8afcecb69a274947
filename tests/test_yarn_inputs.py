"""The yarn in physical terms: a scene's gauge and yarn tables, and yarn-relax's loop_length."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import run_tool, swatch_yarns

from stitchmesh.config import parse_pipeline, stamp_text
from stitchmesh.errors import ConfigError
from stitchmesh.formats.hdf5 import read_stage_file
from stitchmesh.numerics import yarn_energy as ye
from stitchmesh.stages.yarn_relax import rest

HEAD = """
[scenes.a]
input = { generator = "tube", radius = 0.05 }
units = "m"
"""
SIZE = 'stitch_size = [0.005, 0.004]\n'
GAUGE = 'gauge = { stitches = 20, rows = 28, per = 0.1 }\n'
YARN = 'yarn = { diameter = 0.0008, loop_length = 0.019 }\n'


def scene(text: str):
    pipe = parse_pipeline(text, "pipeline.toml")
    return pipe, pipe.scene("a")


def refusal(text: str) -> str:
    with pytest.raises(ConfigError) as info:
        parse_pipeline(text, "pipeline.toml")
    assert info.value.fix
    return str(info.value)


def test_gauge_gives_the_stitch_size():
    pipe, s = scene(HEAD + GAUGE)
    assert s.stitch_size == pytest.approx((0.1 / 20, 0.1 / 28), rel=1e-15)
    assert '"stitch_size"' in stamp_text(pipe, s, "tessellate")
    other = parse_pipeline(HEAD + GAUGE.replace("28", "30"), "pipeline.toml")
    assert stamp_text(other, other.scene("a"), "tessellate") != stamp_text(pipe, s, "tessellate")


def test_gauge_and_stitch_size_together_are_refused_naming_both():
    text = refusal(HEAD + GAUGE + SIZE)
    assert "scenes.a.gauge" in text and "scenes.a.stitch_size" in text


def test_diameter_and_loop_length_reach_the_stage_parameters():
    pipe, s = scene(HEAD + SIZE + YARN)
    assert pipe.stage_parameters(s, "yarn-gen")["radius"] == pytest.approx(0.0004, rel=1e-15)
    assert pipe.stage_parameters(s, "yarn-relax")["loop_length"] == 0.019
    assert pipe.parameter_keys(s, "yarn-gen")["radius"] == "scenes.a.yarn.diameter"
    assert pipe.parameter_keys(s, "yarn-relax")["loop_length"] == "scenes.a.yarn.loop_length"
    assert '"radius": 0.0004' in stamp_text(pipe, s, "yarn-gen")
    assert '"loop_length": 0.019' in stamp_text(pipe, s, "yarn-relax")
    plain_pipe, plain = scene(HEAD + SIZE)
    assert plain_pipe.stage_parameters(plain, "yarn-gen")["radius"] == 0.0      # the default
    assert plain_pipe.stage_parameters(plain, "yarn-relax")["loop_length"] == 0.0


def test_the_scene_table_wins_over_the_top_level_stage_table_and_set_wins_over_both():
    pipe, s = scene(HEAD + SIZE + YARN + "[yarn-gen]\nradius = 0.001\n")
    assert pipe.stage_parameters(s, "yarn-gen")["radius"] == pytest.approx(0.0004)
    assert pipe.stage_parameters(s, "yarn-gen", {"radius": 0.0005})["radius"] == 0.0005


@pytest.mark.parametrize("extra, keys", [
    ("[scenes.a.yarn-gen]\nradius = 0.0003\n", ["scenes.a.yarn.diameter",
                                                 "scenes.a.yarn-gen.radius"]),
    ("[scenes.a.yarn-relax]\nloop_length = 0.02\n", ["scenes.a.yarn.loop_length",
                                                       "scenes.a.yarn-relax.loop_length"]),
])
def test_a_parameter_set_twice_is_refused_naming_both_keys(extra, keys):
    text = refusal(HEAD + SIZE + YARN + extra)
    for k in keys:
        assert k in text


@pytest.mark.parametrize("table, key", [
    ("gauge = { stitches = -20, rows = 28, per = 0.1 }", "scenes.a.gauge.stitches"),
    ("gauge = { stitches = 20, rows = nan, per = 0.1 }", "scenes.a.gauge.rows"),
    ("gauge = { stitches = 20, rows = 1001, per = 0.1 }", "scenes.a.gauge.rows"),
    ("gauge = { stitches = 20, rows = 28, per = 0 }", "scenes.a.gauge.per"),
    ("gauge = { stitches = 20, rows = 28, per = inf }", "scenes.a.gauge.per"),
    ("gauge = { stitches = 20, rows = 28, per = true }", "scenes.a.gauge.per"),
    ("gauge = { stitches = 20, rows = 28 }", "scenes.a.gauge.per"),
    ("gauge = { stitches = 20, rows = 28, per = 0.1, wpi = 3 }", "scenes.a.gauge.wpi"),
    ("gauge = 20", "scenes.a.gauge"),
])
def test_bad_gauge_values_are_refused_naming_the_key(table, key):
    assert key in refusal(HEAD + table + "\n")


@pytest.mark.parametrize("table, key", [
    ("yarn = { diameter = -0.0008 }", "scenes.a.yarn.diameter"),
    ("yarn = { diameter = nan }", "scenes.a.yarn.diameter"),
    ("yarn = { diameter = 1e300 }", "scenes.a.yarn.diameter"),
    ("yarn = { diameter = 0.006 }", "scenes.a.yarn.diameter"),     # thicker than a stitch
    ("yarn = { diameter = \"thick\" }", "scenes.a.yarn.diameter"),
    ("yarn = { loop_length = -0.019 }", "scenes.a.yarn.loop_length"),
    ("yarn = { loop_length = nan }", "scenes.a.yarn.loop_length"),
    ("yarn = { loop_length = 1e300 }", "scenes.a.yarn.loop_length"),
    ("yarn = { loop_length = 0.002 }", "scenes.a.yarn.loop_length"),   # shorter than a stitch
    ("yarn = { twist = 3 }", "scenes.a.yarn.twist"),
])
def test_bad_yarn_values_are_refused_naming_the_key(table, key):
    assert key in refusal(HEAD + SIZE + table + "\n")


@pytest.mark.parametrize("value", ["-0.01", "nan", "1e300", "inf"])
def test_bad_loop_length_on_the_command_line_is_refused_naming_it(tmp_path, value):
    src = tmp_path / "none.h5"
    res = run_tool("stitchmesh-yarn-relax", str(src), "-o", str(tmp_path / "r.h5"),
                   "--set", f"loop_length={value}")
    assert res.returncode == 2
    assert "loop_length" in res.stderr


def _chain(loops: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(segments (S, 2), points (P, 3) in radii, point_loop (P,)) of one open yarn through
    loops of ``loops[i]`` points each, its points on a wiggly line with random spacing."""
    rng = np.random.default_rng(3)
    point_loop = np.repeat(np.arange(len(loops)), loops)
    P = len(point_loop)
    points = np.cumsum(rng.uniform(0.5, 3.0, size=(P, 3)), axis=0)
    topo = ye.topology(np.array([0, P]), np.array([False]), points)
    return topo.segments, points, point_loop


def test_loop_length_scales_rest_lengths_so_the_median_loop_rests_at_it():
    segments, points, point_loop = _chain([7, 9, 8, 12, 6, 10, 9])
    radius = 0.0004                                      # m per radius
    generated = rest.loop_lengths(segments, points, point_loop) * radius
    wanted = 0.9 * float(np.median(generated))
    scale = rest.rest_scale_per_segment(segments, points, point_loop, radius, wanted, 1.0)
    assert scale.shape == (len(segments),)
    rest_lengths = rest.segment_lengths(segments, points) * scale * radius
    loop = point_loop[segments[:, 0]]
    at_rest = np.bincount(loop, weights=rest_lengths)
    assert np.median(at_rest) == pytest.approx(wanted, rel=1e-12)
    assert at_rest / generated == pytest.approx(np.full(len(generated), 0.9), rel=1e-12)
    keep = rest.rest_scale_per_segment(segments, points, point_loop, radius, 0.0, 0.8)
    assert np.array_equal(keep, np.full(len(segments), 0.8))


@pytest.mark.parametrize("wanted, rest_scale", [(50.0, 1.0), (0.001, 1.0), (1.0, 0.9)])
def test_a_loop_length_far_from_the_generated_one_or_with_rest_scale_is_refused(wanted,
                                                                                 rest_scale):
    segments, points, point_loop = _chain([7, 9, 8])
    median = float(np.median(rest.loop_lengths(segments, points, point_loop)))
    with pytest.raises(ConfigError, match="loop_length"):
        rest.rest_scale_per_segment(segments, points, point_loop, 1.0, wanted * median,
                                    rest_scale)


def _median_loop(path: str) -> float:
    y = read_stage_file(path).yarns
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, y.point_position)
    return rest.median_loop_length(topo.segments, y.point_position, y.point_loop)


def test_a_relaxed_swatch_takes_the_loop_length(tmp_path):
    _, src = swatch_yarns(tmp_path)
    generated = _median_loop(src)
    wanted = round(0.94 * generated, 5)
    out = str(tmp_path / "relaxed.h5")
    res = run_tool("stitchmesh-yarn-relax", src, "-o", out, "--set", f"loop_length={wanted}",
                   "--set", "max_steps=40")
    assert res.returncode == 0, res.stderr
    assert f"{generated * 1000:.4g} mm generated" in res.stderr
    assert f"{wanted * 1000:.4g} mm at rest" in res.stderr
    relaxed = _median_loop(out)
    assert abs(relaxed / wanted - 1) < 0.02
    assert abs(relaxed / generated - 1) > 0.04          # it did change
    far = run_tool("stitchmesh-yarn-relax", src, "-o", str(tmp_path / "far.h5"),
                   "--set", f"loop_length={30 * generated}")
    assert far.returncode == 2 and "loop_length" in far.stderr
