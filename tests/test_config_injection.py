"""Nothing in a configuration, a folder listing or a file name runs a command (issue 27, 1, 2
and 11): every string that reaches the generated Make rules or the Snakemake workflow is either
escaped for make and the shell or refused naming its key, under ``make -n``, ``make`` and the
workflow engine alike; scene and sweep names follow one pattern; two runs of one build folder
and a copied build folder build what they should."""

from __future__ import annotations

import json
import os
import shutil
import subprocess

import pytest

from stitchmesh.config import parse_pipeline
from stitchmesh.errors import ConfigError
from stitchmesh.plan import rules, snakefile
from stitchmesh.stagespec import toml_value

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV = os.path.join(ROOT, ".venv")
SNAKEMAKE = os.path.join(VENV, "bin", "snakemake")

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="GNU make is not installed")

HEAD = """
[pipeline]
default_scene = "one"
"""

SCENE_ONE = """
[scenes.one]
input = { generator = "sheet", columns = 3, rows = 2 }
stitch_size = 0.1
stages = ["label", "tessellate", "pattern"]
outputs = []
"""


def hostile(marker: str) -> list[str]:
    """The issue's values, each of which would create ``marker`` if a shell or make ran it."""
    return [f"p$(shell touch {marker})", f"p`touch {marker}`", f"p;touch {marker}",
            f"p\n\ttouch {marker}", "p%", "p#x", "p with space"]


def _toml(v: str) -> str:
    return json.dumps(v)            # a TOML basic string (JSON's escapes are TOML's)


def _file(folder, name: str, text: str = "") -> str:
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, name)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    return path


# each field: (name, how to write it into a configuration, the key a refusal must name)
def _scene_name(tmp, v):
    return HEAD.replace('"one"', _toml(v)) + SCENE_ONE.replace("[scenes.one]",
                                                               f"[scenes.{_toml(v)}]"), f"scenes.{v}"


def _sweep_name(tmp, v):
    return (HEAD + SCENE_ONE + f'\n[sweeps.{_toml(v)}]\ntemplate = "one"\n'
            f'vary = {{ stitch_size = [0.1, 0.2] }}\n'), f"sweeps.{v}"


def _input_path(tmp, v):
    _file(tmp, f"{v}.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    return (HEAD + SCENE_ONE.replace('{ generator = "sheet", columns = 3, rows = 2 }',
                                     _toml(f"{v}.obj")), "scenes.one.input")


def _labels_file(tmp, v):
    _file(tmp, f"{v}.labels")
    return (HEAD + SCENE_ONE + f"[scenes.one.label]\nlabels_file = {_toml(v + '.labels')}\n",
            "scenes.one.label.labels_file")


def _stitch_type_folder(tmp, v):
    os.makedirs(os.path.join(tmp, v), exist_ok=True)
    return (HEAD + SCENE_ONE + f"[scenes.one.pattern]\nstitch_types = [{_toml(v)}]\n",
            "scenes.one.pattern.stitch_types[0]")


def _file_in_pattern_folder(tmp, v):
    _file(os.path.join(tmp, "pd"), f"{v}.pattern", "k\n")
    return (HEAD + SCENE_ONE + '[scenes.one.pattern]\npattern_dirs = ["pd"]\n',
            "scenes.one.pattern.pattern_dirs[0] (its file")


def _edit_pattern_path(tmp, v):
    _file(tmp, f"{v}.pattern", "k\n")
    return (HEAD + SCENE_ONE + "[scenes.one.pattern]\nedits = [{ op = \"pattern\", pattern = "
            f"{_toml(v + '.pattern')} }}]\n", "scenes.one.pattern.edits[0].pattern")


def _edit_pattern_name(tmp, v):
    _file(os.path.join(tmp, "pd"), f"{v}.pattern", "k\n")
    return (HEAD + SCENE_ONE + '[scenes.one.pattern]\npattern_dirs = ["pd"]\nedits = [{ op = '
            f'"pattern", pattern = {_toml(v)} }}]\n', "scenes.one.pattern.edits[0].pattern")


def _stage_table_pattern_dirs(tmp, v):         # the top-level [pattern] table, not the scene's
    os.makedirs(os.path.join(tmp, v), exist_ok=True)
    return HEAD + SCENE_ONE + f"[pattern]\npattern_dirs = [{_toml(v)}]\n", "pattern.pattern_dirs[0]"


REFUSED_FIELDS = [_scene_name, _sweep_name, _input_path, _labels_file, _stitch_type_folder,
                  _file_in_pattern_folder, _edit_pattern_path, _edit_pattern_name,
                  _stage_table_pattern_dirs]


def make(*args: str, cwd: str = ROOT) -> subprocess.CompletedProcess:
    if not os.path.isdir(VENV):
        pytest.skip("needs the project's .venv (run make once)")
    return subprocess.run(["make", "-C", ROOT, *args], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


def _marker(tmp_path) -> str:
    """A file name that a hostile value's command would create (in the folder it runs in)."""
    return f"PWNED-{os.getpid()}-{tmp_path.name}"


def _runs_nothing(marker: str, *folders) -> None:
    """No folder a command could have run in holds the marker."""
    for folder in (ROOT, os.getcwd(), *folders):
        for where, _, names in os.walk(folder) if folder != ROOT else [(ROOT, [], os.listdir(ROOT))]:
            assert marker not in names, f"a command written in the configuration ran in {where}"


@pytest.mark.parametrize("field", REFUSED_FIELDS, ids=lambda f: f.__name__.strip("_"))
def test_a_hostile_path_or_name_is_refused_by_key_and_runs_nothing(tmp_path, field):
    marker = _marker(tmp_path)
    for i, value in enumerate(hostile(marker)):
        case = tmp_path / f"case{i}"
        case.mkdir()
        text, key = field(str(case), value)
        config = case / "pipeline.toml"
        config.write_text(text, encoding="utf-8")
        for generate in (rules, snakefile):
            with pytest.raises(ConfigError) as err:
                generate(str(config), str(case / "build"), ".venv/bin")
            assert f"key {key}" in str(err.value), (value, str(err.value))
        if i < 3:        # the values a shell or make would run: through make -n itself
            res = make("-n", f"CONFIG={config}", f"BUILD={case / 'build'}", "SCENE=one")
            assert res.returncode != 0
            assert f"key {key}" in res.stderr, res.stderr
            assert "No rule to make target" not in res.stderr
            assert not (case / "build" / "rules.mk").exists()
        _runs_nothing(marker, tmp_path)


def test_a_path_with_a_space_in_the_build_folder_or_config_name_is_refused_by_key(tmp_path):
    (tmp_path / "pipeline.toml").write_text(HEAD + SCENE_ONE)
    res = make("-n", f"CONFIG={tmp_path / 'pipeline.toml'}", f"BUILD={tmp_path / 'my build'}")
    assert res.returncode != 0
    assert "key BUILD" in res.stderr and "a space" in res.stderr
    assert "No rule to make target" not in res.stderr
    spaced = tmp_path / "my pipeline.toml"
    spaced.write_text(HEAD + SCENE_ONE)
    with pytest.raises(ConfigError, match="key CONFIG"):
        rules(str(spaced), str(tmp_path / "build"), ".venv/bin")
    # a project folder with a space is blamed, not the file's own name
    folder = tmp_path / "my project"
    folder.mkdir()
    (folder / "p.toml").write_text(HEAD + SCENE_ONE)
    with pytest.raises(ConfigError, match=r"key CONFIG .*: the folder .*my project'"):
        rules(str(folder / "p.toml"), str(tmp_path / "build"), ".venv/bin")


ACCEPTED_SCENE = """
[scenes.s{i}]
description = {description}
input = {{ generator = "sheet", columns = 3, rows = 2 }}
stitch_size = 0.1
stages = ["label"]
outputs = []
commands = {{ label = {command} }}
"""


def _accepted_config(marker: str) -> tuple[str, dict[str, str]]:
    """Scenes whose description, command line and a parameter value hold the hostile values
    (a command line cannot span lines: that one is left out of it). Each scene's own command
    copies the configuration as its output, then holds the value after a shell comment, so a
    command runs only if make (or the engine) expands something itself."""
    text, commands = '[pipeline]\ndefault_scene = "s0"\n', {}
    for i, value in enumerate(hostile(marker)):
        command = "cp {config} {output} #" + (value if "\n" not in value else "x")
        commands[f"s{i}"] = command
        text += ACCEPTED_SCENE.format(i=i, description=_toml(value), command=_toml(command))
    text += ("\n[scenes.p]\ninput = { generator = \"sheet\", columns = 3, rows = 2 }\n"
             "stitch_size = 0.1\nstages = [\"label\", \"tessellate\", \"pattern\"]\n"
             "outputs = []\n[scenes.p.pattern]\nedits = ["
             + ", ".join(f'{{ op = "set_type", faces = [0], type = {_toml(v)} }}'
                         for v in hostile(marker)) + "]\n")
    return text, commands


def test_hostile_text_that_is_accepted_is_passed_on_verbatim_and_runs_nothing(tmp_path):
    """Descriptions, a scene's command line and parameter values are accepted: make -n, make
    and the engine's dry run expand none of them, and each scene's command reaches /bin/sh
    byte for byte (its command stamp holds exactly the text written)."""
    marker = _marker(tmp_path)
    text, commands = _accepted_config(marker)
    config = tmp_path / "pipeline.toml"
    config.write_text(text, encoding="utf-8")
    parse_pipeline(text, str(config))                      # all of it is a valid pipeline
    build = tmp_path / "build"
    generated = rules(str(config), str(build), ".venv/bin")
    for value in hostile(marker)[:3]:                      # parameter values never reach a rule
        assert f"type = {value}" not in generated
    scenes = [f"s{i}" for i in range(len(commands))]
    res = make("-n", f"CONFIG={config}", f"BUILD={build}", "scenes", f"SCENES={' '.join(scenes)} p")
    assert res.returncode == 0, res.stderr
    _runs_nothing(marker, tmp_path)
    res = make(f"CONFIG={config}", f"BUILD={build}", "scenes", f"SCENES={' '.join(scenes)}")
    assert res.returncode == 0, res.stderr + res.stdout
    _runs_nothing(marker, tmp_path)
    for scene, command in commands.items():
        assert (build / scene / "label.h5").read_text() == text        # the command's copy
        assert (build / scene / "label.cmd").read_text() == command + "\n"
    if not os.path.exists(SNAKEMAKE):
        pytest.skip("Snakemake (the optional extra .[batch]) is not installed")
    engine = tmp_path / "engine"
    workflow = snakefile(str(config), str(engine), os.path.join(VENV, "bin"))
    (engine / "Snakefile").write_text(workflow)
    targets = [f"scene_{s}" for s in scenes]
    for dry in (["-n"], []):
        res = subprocess.run([SNAKEMAKE, *targets, "-s", str(engine / "Snakefile"), "--cores",
                              "1", "--quiet", *dry], capture_output=True, text=True,
                             cwd=str(tmp_path), timeout=300)
        assert res.returncode == 0, res.stderr + res.stdout
        _runs_nothing(marker, tmp_path)
    for scene, command in commands.items():
        assert (engine / scene / "label.h5").read_text() == text
        assert (engine / scene / "label.cmd").read_text() == command + "\n"


def test_a_command_line_over_several_lines_is_refused_by_key(tmp_path):
    text = HEAD + SCENE_ONE + 'commands = { label = "cp {config} {output}\\n\\ttouch X" }\n'
    with pytest.raises(ConfigError, match=r"key scenes\.one\.commands\.label"):
        parse_pipeline(text, str(tmp_path / "pipeline.toml"))


@pytest.mark.parametrize("name", ["-rf", "-1", "1abc", "a" * 65, "a" * 300, "é", "a.b", ""])
def test_scene_names_follow_the_documented_pattern(tmp_path, name):
    text = HEAD.replace('"one"', _toml(name)) + SCENE_ONE.replace("[scenes.one]",
                                                                  f"[scenes.{_toml(name)}]")
    with pytest.raises(ConfigError, match=r"must begin with a letter") as err:
        parse_pipeline(text, str(tmp_path / "pipeline.toml"))
    assert f"key scenes.{name}" in str(err.value)


def test_the_longest_allowed_scene_name_builds_its_file_names(tmp_path):
    name = "a" * 64
    text = HEAD.replace('"one"', _toml(name)) + SCENE_ONE.replace("[scenes.one]",
                                                                  f"[scenes.{name}]")
    pipe = parse_pipeline(text, str(tmp_path / "pipeline.toml"))
    assert list(pipe.scenes) == [name]


def test_scene_names_that_only_dashes_tell_apart_are_refused(tmp_path):
    text = HEAD + SCENE_ONE.replace("[scenes.one]", "[scenes.a-b]") + SCENE_ONE.replace(
        "[scenes.one]", "[scenes.a_b]")
    with pytest.raises(ConfigError, match=r"key scenes\.a_b: .*differ only in - and _"):
        parse_pipeline(text.replace('"one"', '"a-b"'), str(tmp_path / "pipeline.toml"))


@pytest.mark.parametrize("sweep, message", [
    ('[sweeps.""]\ntemplate = "one"\nvary = { stitch_size = [0.1] }', r"key sweeps\.: sweep name"),
    ('[sweeps.-x]\ntemplate = "one"\nvary = { stitch_size = [0.1] }', r"key sweeps\.-x: sweep name"),
    (f'[sweeps.{"s" * 63}]\ntemplate = "one"\nvary = {{ stitch_size = [0.1, 0.2, 0.3] }}',
     "would be longer than 64 characters"),
    ('[sweeps.t]\ntemplate = ["one"]\nvary = { stitch_size = [0.1] }',
     r"key sweeps\.t\.template: template \['one'\] is not a scene"),
    ('[sweeps.t]\ntemplate = { a = 1 }\nvary = { stitch_size = [0.1] }',
     r"key sweeps\.t\.template"),
])
def test_sweep_names_and_templates_are_checked_on_load(tmp_path, sweep, message):
    with pytest.raises(ConfigError, match=message):
        parse_pipeline(HEAD + SCENE_ONE + sweep + "\n", str(tmp_path / "pipeline.toml"))


TWO_STAGES = HEAD + SCENE_ONE.replace('"tessellate", "pattern"', '"tessellate"')


def test_runs_of_one_build_folder_at_once_all_succeed_and_keep_the_rules(tmp_path):
    """Several make runs started together, each finding the rules out of date, write them
    each through a temporary of its own: none fails and rules.mk is whole afterwards."""
    config = tmp_path / "pipeline.toml"
    build = tmp_path / "build"
    config.write_text(TWO_STAGES)
    for round_ in range(2):
        config.write_text(TWO_STAGES + f"# round {round_}\n")     # the rules are out of date
        runs = [subprocess.Popen(["make", "-C", ROOT, "-n", f"CONFIG={config}", f"BUILD={build}"],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                for _ in range(4)]
        results = [(p.wait(timeout=300), p.stderr.read()) for p in runs]
        for p in runs:
            p.stdout.close()
            p.stderr.close()
        assert all(code == 0 for code, _ in results), results
        assert (build / "rules.mk").read_text().endswith("\n")
        assert "scene-one:" in (build / "rules.mk").read_text()
        assert not [f for f in os.listdir(build) if ".tmp" in f]


def test_a_copied_build_folder_builds_into_itself(tmp_path):
    config = tmp_path / "pipeline.toml"
    config.write_text(TWO_STAGES)
    first, copy = tmp_path / "first", tmp_path / "copy"
    res = make(f"CONFIG={config}", f"BUILD={first}", "scene-one")
    assert res.returncode == 0, res.stderr
    shutil.copytree(first, copy, symlinks=True, copy_function=shutil.copy2)
    before = (first / "one" / "tessellate.h5").stat().st_mtime_ns
    (copy / "one" / "tessellate.h5").unlink()         # the copy's rules.mk is newer than the config
    res = make(f"CONFIG={config}", f"BUILD={copy}", "scene-one")
    assert res.returncode == 0, res.stderr
    assert (copy / "one" / "tessellate.h5").exists()
    assert f"{first}/" not in res.stdout
    assert (first / "one" / "tessellate.h5").stat().st_mtime_ns == before
    assert f"STITCHMESH_RULES_BUILD := {copy}" in (copy / "rules.mk").read_text()
