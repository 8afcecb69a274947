"""The generated Make rules and the parameter reference come from the stage declarations."""

from __future__ import annotations

import os
import re

from stitchmesh import registry
from stitchmesh.plan import parameter_files, parameter_reference, rules

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

CONFIG = """
[scenes.a]
input = {{ generator = "sheet", columns = 3, rows = 2 }}
stitch_size = 0.1
stages = ["label", "tessellate", "pattern", "mesh-relax"]
outputs = {outputs}
{extra}
"""


def generate(tmp_path, outputs='["vtk"]', extra="") -> str:
    cfg = tmp_path / "pipeline.toml"
    cfg.write_text(CONFIG.format(outputs=outputs, extra=extra))
    return rules(str(cfg), str(tmp_path / "build"), "/venv/bin")


def rule(text: str, target: str) -> tuple[str, list[str]]:
    """(prerequisite line, recipe lines) of the rule whose targets include ``target``."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        head, sep, _ = line.partition(":")
        if sep and not line.startswith("\t") and target in head.replace("&", " ").split():
            recipe = []
            for nxt in lines[i + 1:]:
                if not nxt.startswith("\t"):
                    break
                recipe.append(nxt[1:])
            return line, recipe
    raise AssertionError(f"no rule for {target}")


def test_every_stage_has_a_make_variable_and_runs_through_it(tmp_path):
    text = generate(tmp_path)
    for spec in registry.stages().values():
        assert re.search(rf"^{spec.make_variable} \?= /venv/bin/{spec.command}$", text, re.M)
    build = tmp_path / "build" / "a"
    head, recipe = rule(text, f"{build}/tessellate.h5")
    assert f"{build}/label.h5" in head and f"{build}/tessellate.params" in head
    assert f"{build}/tessellate.cmd" in head
    # every stage runs through stitchmesh.timed, which keeps its log and run record
    assert recipe == [f"$(STITCHMESH_TIMED) {build}/tessellate.run.json {build}/tessellate.log "
                      f"-- $(TESSELLATE) {build}/label.h5 --config {tmp_path}/pipeline.toml "
                      f"--scene a --output {build}/tessellate.h5"]
    _, label = rule(text, f"{build}/label.h5")
    assert label[0].split(" -- ")[1].startswith("$(LABEL) --config")   # a generator: no input
    _, stamp = rule(text, f"{build}/tessellate.cmd")
    assert stamp[-1] == "@$(call STITCHMESH_STAMP,$@,$(TESSELLATE))"


def test_side_outputs_views_and_pictures_follow_the_declarations(tmp_path):
    build = tmp_path / "build" / "a"
    text = generate(tmp_path, outputs='["vtk", "pictures"]')
    head, recipe = rule(text, f"{build}/mesh-relax.h5")
    assert head.startswith(f"{build}/mesh-relax.h5 {build}/mesh-relax-history.nc &:")
    assert recipe[0] == f"@rm -f {build}/mesh-relax-history.nc"
    for name in ("label", "tessellate", "pattern", "mesh-relax"):
        spec = registry.get(name)
        views = " ".join(f"{build}/{name}{v}.vtu" for v in spec.views)
        assert f"{views} &: {build}/{name}.h5" in text
        for pic in spec.pictures:
            png = f"{tmp_path}/build/pictures/a-{name}{pic.suffix}.png"
            assert f"PICTURES += {png}" in text
            assert f"--color {pic.color} --views {pic.views}" in rule(text, png)[1][-1]
    assert "-error.vtu" not in text                          # written only when a stage fails
    quiet = generate(tmp_path, outputs="[]", extra="[scenes.a.mesh-relax]\nhistory = false\n")
    assert ".vtu" not in quiet and ".png" not in quiet and "history.nc" not in quiet


def test_a_scene_command_is_filled_in_quoted_and_escaped(tmp_path):
    text = generate(tmp_path, extra='commands = { pattern = "my prog --x=$HOME,y {input} -o {output} '
                                    '--params {params}" }')
    build = tmp_path / "build" / "a"
    _, recipe = rule(text, f"{build}/pattern.h5")
    assert recipe == [f"$(STITCHMESH_TIMED) {build}/pattern.run.json {build}/pattern.log -- "
                      f"/bin/sh -c 'my prog --x=$$HOME,y {build}/tessellate.h5 -o "
                      f"{build}/pattern.h5 --params {build}/pattern.params'"]
    _, stamp = rule(text, f"{build}/pattern.cmd")
    assert "$$HOME$(STITCHMESH_COMMA)y" in stamp[-1]
    assert '"command": "my prog' in (build / "pattern.params").read_text()


def test_named_files_and_folders_are_prerequisites(tmp_path):
    (tmp_path / "labels.txt").write_text("0 1 wale\n")
    (tmp_path / "types").mkdir()
    (tmp_path / "types" / "mine.toml").write_text("")
    params = dict(registry.stage_defaults("label"), labels_file="labels.txt")
    files, folders = parameter_files(registry.get("label"), params, str(tmp_path))
    assert files == [str(tmp_path / "labels.txt")] and folders == []
    params = dict(registry.stage_defaults("pattern"), stitch_types=["types"],
                  edits=[{"op": "pattern", "pattern": "rib-2x2"}])
    files, folders = parameter_files(registry.get("pattern"), params, str(tmp_path))
    assert str(tmp_path / "types" / "mine.toml") in files and folders == [str(tmp_path / "types")]
    assert any(f.endswith(os.path.join("patterns", "rib-2x2.pattern")) for f in files)
    assert any(f.endswith("knit-purl.toml") for f in files)
    text = generate(tmp_path, extra='[scenes.a.pattern]\nstitch_types = ["types"]\n')
    assert re.search(rf"^{tmp_path}/build/rules.mk: .*{tmp_path}/types", text, re.M)


def test_the_parameter_reference_in_docs_is_current():
    with open(os.path.join(ROOT, "docs", "PARAMETERS.md"), encoding="utf-8") as fh:
        assert fh.read() == parameter_reference(), "run make docs"
    text = parameter_reference()
    for spec in registry.stages().values():
        assert f"## {spec.name}" in text
        for p in spec.parameters:
            assert f"| `{p.name}` |" in text


def test_closeups_and_the_up_axis_reach_the_picture_rules(tmp_path):
    text = generate(tmp_path, outputs='["pictures"]',
                    extra='up = "z"\ncloseups = [{ stage = "mesh-relax", focus = "top", zoom = 5 }]')
    png = f"{tmp_path}/build/pictures/a-mesh-relax-closeup-top.png"
    _, recipe = rule(text, png)
    assert recipe[-1].endswith("--color shape --views top --focus=top --zoom 5 --up z")
    assert f"PICTURES += {png}" in text
    _, other = rule(text, f"{tmp_path}/build/pictures/a-tessellate.png")
    assert other[-1].endswith("--up z")
    # a close-up at a point (a crotch, a strap's base), and the contact sheet of every picture
    text = generate(tmp_path, outputs='["pictures"]',
                    extra='closeups = [{ stage = "mesh-relax", focus = [-0.5, -1, 2.25] }]')
    png = f"{tmp_path}/build/pictures/a-mesh-relax-closeup-point.png"
    _, recipe = rule(text, png)
    assert "--focus=-0.5,-1,2.25 " in recipe[-1]
    sheet = f"{tmp_path}/build/pictures/a-contact-sheet.png"
    deps, recipe = rule(text, sheet)
    assert png in deps and f"{tmp_path}/build/pictures/a-tessellate.png" in deps
    assert "stitchmesh.contact_sheet $@ $^" in recipe[-1]
