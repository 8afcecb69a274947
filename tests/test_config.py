"""pipeline.toml validation: every error names its key; stamps change only with parameters."""

from __future__ import annotations

import os

import pytest

from stitchmesh.config import load_pipeline, parse_pipeline, parse_set_option, stamp_text
from stitchmesh.errors import ConfigError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BASE = """
[scenes.a]
input = { generator = "tube", radius = 1.0 }
stitch_size = [0.1, 0.08]
"""


def test_project_pipeline_is_valid():
    pipe = load_pipeline(os.path.join(ROOT, "pipeline.toml"))
    assert pipe.default_scene in pipe.scenes
    for scene in pipe.scenes.values():
        assert scene.stages[0] in ("label", "remesh")       # the stages that read a mesh
        for stage in scene.stages:
            pipe.stage_parameters(scene, stage)


@pytest.mark.parametrize("text, key", [
    (BASE + "colour = 1\n", "scenes.a.colour"),
    (BASE + "[label]\nauto_flip = 1\n", "auto_flip"),
    (BASE + "[label]\ncorner_angle = 200\n", "corner_angle"),
    (BASE + "[label]\nseeds = [{ lowest = \"w\" }]\n", "label.seeds[0].lowest"),
    (BASE + "[label]\nseeds = [{ lowest = \"y\", point = [0, 0, 0] }]\n", "label.seeds[0]"),
    (BASE + "[label]\nflip_rows = [-1]\n", "flip_rows"),
    (BASE.replace("[0.1, 0.08]", "[0.0, 0.08]"), "scenes.a.stitch_size"),
    (BASE.replace("radius = 1.0", "radius = -1.0"), "scenes.a.input.radius"),
    (BASE.replace("radius = 1.0", "radius = 1.0, segmnts = 3"), "scenes.a.input.segmnts"),
    (BASE.replace("\"tube\"", "\"torus\""), "scenes.a.input.generator"),
    (BASE + "stages = [\"yarn-relax\"]\n", "scenes.a.stages[0]"),
    (BASE + "stages = [\"tessellate\"]\n", "scenes.a.stages"),
    (BASE + "[tessellate]\noverrides = [{ edge = 3 }]\n", "tessellate.overrides[0].n"),
    (BASE + "[tessellate]\noverrides = [{ edge = 3, n = 0 }]\n", "tessellate.overrides[0].n"),
    (BASE + "[tessellate]\nseams = [{ edge = 3, vertices = [1, 2] }]\n", "tessellate.seams[0]"),
    (BASE + "[tessellate]\nseams = [{ vertices = [1, 1] }]\n", "tessellate.seams[0].vertices"),
    (BASE + "[tessellate]\nmax_faces = 0\n", "tessellate.max_faces"),
    (BASE + "[tessellate]\nmax_face = 10\n", "tessellate.max_face"),
    (BASE + "units = \"furlong\"\n", "scenes.a.units"),
    ("[pipeline]\ndefault_scene = \"b\"\n" + BASE, "pipeline.default_scene"),
    ("[pipelin]\n" + BASE, "pipelin"),
    (BASE + "[knot-tie]\nradius = 1\n", "knot-tie"),
    (BASE + "[scenes.a.yarn-relax]\nsteps = 1\n", "scenes.a.yarn-relax"),
    (BASE + "stages = [\"label\", \"pattern\"]\n", "scenes.a.stages[1]"),
    (BASE + "stages = [\"label\", \"tessellate\", \"tessellate\"]\n", "scenes.a.stages[2]"),
    (BASE + "stages = []\n", "scenes.a.stages"),
    (BASE + "stages = [\"label\"]\ncommands = { pattern = \"x {output}\" }\n",
     "scenes.a.commands.pattern"),
    (BASE + "commands = { label = \"x {out}\" }\n", "scenes.a.commands.label"),
    (BASE + "commands = { label = \"x {input}\" }\n", "scenes.a.commands.label"),
    (BASE + "commands = { label = \"x {output\" }\n", "scenes.a.commands.label"),
    (BASE + "outputs = [\"png\"]\n", "scenes.a.outputs[0]"),
    (BASE + "[mesh-relax]\nstop_on = \"energy\"\n", "mesh-relax.stop_on"),
    (BASE + "[mesh-relax]\nlevels = 7\n", "mesh-relax.levels"),
    (BASE + "up = \"w\"\n", "scenes.a.up"),
    (BASE + "commands = { label = \"\"\"cp {output}\necho\"\"\" }\n", "scenes.a.commands.label"),
    (BASE + "commands = { label = \"cp {output:d}\" }\n", "scenes.a.commands.label"),
    (BASE + "commands = { label = \"cp {output!r}\" }\n", "scenes.a.commands.label"),
    (BASE.replace("{ generator = \"tube\", radius = 1.0 }", "\"sp ace/m m.obj\""), "scenes.a.input"),
    (BASE.replace("{ generator = \"tube\", radius = 1.0 }", "\"a$b:c.obj\""), "scenes.a.input"),
    (BASE + "[label]\nlabels_file = \"my labels.txt\"\n", "label.labels_file"),
    (BASE + "[pattern]\npattern_dirs = [\"my dir\"]\n", "pattern.pattern_dirs[0]"),
    (BASE + "closeups = [{ stage = \"mesh-relax\" }]\n", "scenes.a.closeups"),
    (BASE + "stages = [\"label\"]\noutputs = [\"pictures\"]\ncloseups = [{ stage = \"tessellate\" }]\n",
     "scenes.a.closeups[0].stage"),
    (BASE + "outputs = [\"pictures\"]\ncloseups = [{ stage = \"label\", color = \"yarn\" }]\n",
     "scenes.a.closeups[0].color"),
    (BASE + "outputs = [\"pictures\"]\ncloseups = [{ stage = \"label\", zoom = 0 }]\n",
     "scenes.a.closeups[0].zoom"),
    (BASE + "outputs = [\"pictures\"]\ncloseups = [{ stage = \"label\", focus = \"side\" }]\n",
     "scenes.a.closeups[0].focus"),
    (BASE + "outputs = [\"pictures\"]\ncloseups = [{ stage = \"label\", focus = [1, 2] }]\n",
     "scenes.a.closeups[0].focus"),
    (BASE + "outputs = [\"pictures\"]\ncloseups = [{ stage = \"label\", focus = [1, 2, nan] }]\n",
     "scenes.a.closeups[0].focus"),
])
def test_bad_config_names_the_key(text, key):
    with pytest.raises(ConfigError) as info:
        parse_pipeline(text, "pipeline.toml")
    assert key in str(info.value)
    assert info.value.fix


def test_toml_syntax_error_gives_line_and_column():
    with pytest.raises(ConfigError, match="line 2"):
        parse_pipeline("[scenes.a]\ninput = = 3\n", "pipeline.toml")


def test_parameters_resolve_in_order_and_stamps_track_them():
    text = BASE + "[label]\nauto_flip = false\ncorner_angle = 30\n[scenes.a.label]\ncorner_angle = 40\n"
    pipe = parse_pipeline(text, "pipeline.toml")
    scene = pipe.scene("a")
    params = pipe.stage_parameters(scene, "label", parse_set_option(["flip_rows=[1]"], "label"))
    assert params["auto_flip"] is False and params["corner_angle"] == 40 and params["flip_rows"] == [1]
    stamp = stamp_text(pipe, scene, "label")
    same = parse_pipeline(text + "\n# a comment\n", "pipeline.toml")
    assert stamp_text(same, same.scene("a"), "label") == stamp
    changed = parse_pipeline(text.replace("corner_angle = 40", "corner_angle = 41"), "pipeline.toml")
    assert stamp_text(changed, changed.scene("a"), "label") != stamp


@pytest.mark.parametrize("text, words", [
    (BASE + "stages = [\"label\", \"pattern\"]\n", ["reads stitch-mesh", "'label', which writes a labelled-mesh"]),
    (BASE + "stages = [\"tessellate\", \"label\"]\n", ["comes before 'tessellate'"]),
    (BASE + "stages = [\"tessellate\"]\n", ["the scene's input mesh", "such as label"]),
    (BASE + "[scenes.a.knot-tie]\nsteps = 1\n", ["no stage named 'knot-tie' is installed",
                                                   "installed stages: remesh, label, tessellate"]),
    (BASE + "commands = { label = \"x {out}\" }\n", ["unknown field {out}", "{output}"]),
    (BASE + "stages = [\"label\", \"tessellate\"]\noutputs = [\"checks\"]\n",
     ["checks yarns, and this scene makes none", "outputs[0]"]),
])
def test_stage_list_and_command_refusals_say_why(text, words):
    with pytest.raises(ConfigError) as info:
        parse_pipeline(text, "pipeline.toml")
    for w in words:
        assert w in str(info.value)


def test_a_scene_command_goes_into_the_stamp():
    text = BASE + "stages = [\"label\", \"tessellate\"]\n"
    pipe = parse_pipeline(text, "pipeline.toml")
    own = parse_pipeline(text + "commands = { tessellate = \"mine {input} {output}\" }\n",
                         "pipeline.toml")
    assert own.scene("a").commands == {"tessellate": "mine {input} {output}"}
    assert stamp_text(own, own.scene("a"), "tessellate") != stamp_text(pipe, pipe.scene("a"),
                                                                         "tessellate")
    assert stamp_text(own, own.scene("a"), "label") == stamp_text(pipe, pipe.scene("a"), "label")


def test_set_option_is_validated():
    with pytest.raises(ConfigError, match="auto_flp"):
        parse_set_option(["auto_flp=true"], "label")
