"""Batch builds on a workflow engine (issue 17): the Snakemake workflow comes from the same
steps as the Make rules; sweeps expand into scenes; a batch on the engine builds the same
bytes as make, and a failing scene does not stop the others."""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import netCDF4
import numpy as np
import pytest

from stitchmesh import registry
from stitchmesh.config import parse_pipeline
from stitchmesh.errors import ConfigError
from stitchmesh.plan import rules, snakefile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SNAKEMAKE = os.path.join(ROOT, ".venv", "bin", "snakemake")

CONFIG = """
[pipeline]
default_scene = "one"

[scenes.one]
input = { generator = "sheet", columns = 3, rows = 2 }
stitch_size = 0.1
stages = ["label", "tessellate", "pattern", "mesh-relax"]
outputs = ["vtk", "pictures"]

[scenes.one.pattern]
edits = [{ op = "pattern", pattern = "seed", tiling = "partial" }]

[scenes.two]
input = { generator = "tube", segments = 6, rings = 2 }
stitch_size = 0.1
stages = ["label", "tessellate", "yarn-gen"]
outputs = ["vtk", "checks"]

[scenes.bad]
input = { generator = "sheet", columns = 3, rows = 3 }
stitch_size = 0.1
stages = ["label", "tessellate"]
[scenes.bad.label]
seeds = [{ lowest = "y", extent = "loop" }]
"""

SWEEP = """
[sweeps.sizes]
template = "one"
vary = { stitch_size = [0.1, 0.12, 0.15], "pattern.edits" = [[{ op = "pattern", pattern = "seed", tiling = "partial" }], [{ op = "pattern", pattern = "moss", tiling = "partial" }]] }
"""


def make_targets(text: str) -> dict[str, list[str]]:
    return {m.group(1): m.group(2).split() for m in
            re.finditer(r"^scene-(\S+): (.*)$", text, re.MULTILINE)}


def snake_targets(text: str) -> dict[str, list[str]]:
    out = {}
    for m in re.finditer(r"^rule scene_(\S+):\n    input: (.*)$", text, re.MULTILINE):
        out[m.group(1)] = re.findall(r"'([^']*)'", m.group(2))
    return out


def test_the_workflow_has_the_make_rules_files_with_threads_and_memory(tmp_path):
    """Every scene of pipeline.toml: the engine's workflow makes exactly the files the Make
    rules make; each stage job declares its stage's threads and memory."""
    config = os.path.join(ROOT, "pipeline.toml")
    build = str(tmp_path / "build")
    by_make = make_targets(rules(config, build, ".venv/bin"))
    text = snakefile(config, build, ".venv/bin")
    by_engine = snake_targets(text)
    assert set(by_engine) == {n.replace("-", "_") for n in by_make}
    for name, files in by_make.items():
        assert by_engine[name.replace("-", "_")] == files, name
    stages = registry.stages()
    for rule in re.finditer(r"rule \S+__stage_(\S+):\n(.*?)\n\n", text, re.DOTALL):
        stage = rule.group(1).replace("_", "-")
        body = rule.group(2)
        assert f"threads: {stages[stage].threads}\n" in body
        mem = int(re.search(r"mem_mb=(\d+)", body).group(1))
        assert mem >= stages[stage].memory_mb
        assert "stitchmesh.timed" in body and ".run.json" in body and "log:" in body
    assert "threads: 4" in text                              # the relaxations ask for more


def test_a_sweep_expands_into_scenes(tmp_path):
    path = str(tmp_path / "pipeline.toml")
    (tmp_path / "pipeline.toml").write_text(CONFIG + SWEEP)
    pipe = parse_pipeline(CONFIG + SWEEP, path)
    assert pipe.sweeps == {"sizes": [f"sizes-{i}" for i in range(1, 7)]}
    assert pipe.own_scenes == ["one", "two", "bad"]
    s = pipe.scenes["sizes-4"]                     # stitch 0.12 with moss (row-major product)
    assert s.stitch_size == (0.12, 0.12)
    assert pipe.stage_parameters(s, "pattern")["edits"][0]["pattern"] == "moss"
    assert s.stages == pipe.scenes["one"].stages and "sweep sizes 4 of 6" in s.description
    rules_text = rules(path, str(tmp_path / "b"), ".venv/bin")
    assert "SWEEP_sizes := sizes-1 sizes-2 sizes-3 sizes-4 sizes-5 sizes-6" in rules_text
    assert "ALL_SCENES := one two bad\n" in rules_text


@pytest.mark.parametrize("sweep, words", [
    ('[sweeps.x]\ntemplate = "nope"\nvary = { stitch_size = [0.1] }', "template 'nope'"),
    ('[sweeps.x]\ntemplate = "one"\nvary = { colour = [1] }', "'colour' is not a scene key"),
    ('[sweeps.x]\ntemplate = "one"\nvary = { "relax.steps" = [1] }', "'relax' is not a stage"),
    ('[sweeps.x]\ntemplate = "one"\nvary = { stitch_size = 0.1 }', "stitch_size must list"),
    ('[sweeps.x]\ntemplate = "one"\nvary = { stitch_size = [0.1, 0.2], "pattern.edits" = ['
     + ", ".join(["[]"] * 600) + "] }", "1200 scenes, more than 1000"),
    ('[sweeps.x]\ntemplate = "one"\nvary = { stitch_size = [-1.0] }', "scenes.x-1"),
])
def test_bad_sweeps_are_refused_naming_the_key(tmp_path, sweep, words):
    with pytest.raises(ConfigError) as err:
        parse_pipeline(CONFIG + sweep, str(tmp_path / "pipeline.toml"))
    assert words in str(err.value), str(err.value)


def _run(args: list[str], env: dict) -> subprocess.CompletedProcess:
    return subprocess.run(args, capture_output=True, text=True, timeout=600, env=env)


# the same threads everywhere (Snakemake sets the BLAS libraries' thread counts to the job's),
# and one creation time: then the two builds must give the same bytes
SAME = {"STITCHMESH_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1", "SOURCE_DATE_EPOCH": "1700000000"}
RECORDS = (".log", ".run.json", "report.md", "report.csv", "Snakefile")   # timings, not outputs


@pytest.mark.skipif(not os.path.exists(SNAKEMAKE),
                    reason="Snakemake is an optional extra (pip install -e '.[batch]'); "
                           ".ci/run installs it")
@pytest.mark.skipif(shutil.which("make") is None, reason="GNU make is not installed")
def test_a_batch_on_the_engine_builds_what_make_builds(tmp_path):
    """Two small scenes and a failing one, by `make scenes` and by `make batch`: the failing
    scene stops neither; both reports name it and why; every file the two builds make is the
    same, byte for byte (the history files but their wall-clock times)."""
    (tmp_path / "pipeline.toml").write_text(CONFIG)
    env = dict(os.environ, **SAME)
    common = ["make", "-C", ROOT, f"CONFIG={tmp_path / 'pipeline.toml'}",
              f"BUILD={tmp_path / 'build'}"]
    by_make = _run(common + ["scenes"], env)
    assert by_make.returncode != 0
    os.rename(tmp_path / "build", tmp_path / "make")
    by_engine = _run(common + ["batch", "SNAKEMAKE_FLAGS=--max-threads 1"], env)
    assert by_engine.returncode != 0, by_engine.stdout + by_engine.stderr
    for res in (by_make, by_engine):
        said = res.stdout + res.stderr
        assert "(2 of 3 scenes built, 1 failed" in said and "FAILED bad: label:" in said, said
    made, engine = tmp_path / "make", tmp_path / "build"
    files = sorted(str(p.relative_to(made)) for p in made.rglob("*") if p.is_file())
    theirs = sorted(str(p.relative_to(engine)) for p in engine.rglob("*") if p.is_file())
    assert [f for f in theirs if f != "Snakefile"] == files
    compared = 0
    for f in files:
        if f.endswith(RECORDS):
            continue
        if f.endswith(".nc"):
            a, b = netCDF4.Dataset(made / f), netCDF4.Dataset(engine / f)
            for name, var in a.variables.items():
                if name != "wall_time":
                    assert np.array_equal(var[:], b.variables[name][:]), (f, name)
            continue
        assert (made / f).read_bytes() == (engine / f).read_bytes(), f
        compared += 1
    assert compared >= 20
    assert any(f.endswith("mesh-relax.h5") for f in files) and "two/checks.json" in files


@pytest.mark.skipif(shutil.which("make") is None, reason="GNU make is not installed")
def test_make_batch_without_the_engine_says_how_to_install_it(tmp_path):
    (tmp_path / "pipeline.toml").write_text(CONFIG)
    res = _run(["make", "-C", ROOT, f"CONFIG={tmp_path / 'pipeline.toml'}",
                f"BUILD={tmp_path / 'build'}", "batch", "SNAKEMAKE=/nonexistent/snakemake"],
               dict(os.environ))
    assert res.returncode == 2
    assert "make batch needs Snakemake (an optional extra)" in res.stderr
    assert "pip install -e '.[batch]'" in res.stderr
    assert not (tmp_path / "build" / "Snakefile").exists()


def test_a_scene_command_reaches_the_engine_quoted_with_its_braces_kept(tmp_path):
    """Snakemake formats shell lines ({input}, {threads}): a scene's own command line keeps
    its braces (doubled in the workflow) and runs in a shell, timed, like make's."""
    text = CONFIG.replace('stages = ["label", "tessellate"]\n[scenes.bad.label]',
                          'stages = ["label", "tessellate"]\ncommands = { tessellate = '
                          '"my-tess {input} -o {output} --x=\'{{a}}\' $HOME" }\n[scenes.bad.label]')
    (tmp_path / "pipeline.toml").write_text(text)
    workflow = snakefile(str(tmp_path / "pipeline.toml"), str(tmp_path / "b"), ".venv/bin")
    rule = re.search(r"rule bad__stage_tessellate:\n(.*?)\n\n", workflow, re.DOTALL).group(1)
    shell = eval(re.search(r"shell: (.*)", rule).group(1))        # the Python string literal
    assert "-- /bin/sh -c " in shell and "{{a}}" in shell and "$HOME" in shell
    assert f"my-tess {tmp_path}/b/bad/label.h5 -o {tmp_path}/b/bad/tessellate.h5" in shell
    assert shell.startswith("STITCHMESH_THREADS=${{STITCHMESH_THREADS:-{threads}}} ")
    assert (tmp_path / "b" / "bad" / "tessellate.cmd").read_text().startswith("my-tess {input}")
