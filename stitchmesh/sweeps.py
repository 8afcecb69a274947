"""Parameter sweeps in pipeline.toml: a scene template and lists of values, expanded into
scenes (every combination) before the scenes are read, so make, the workflow engine and the
batch report see them as scenes like any other.

    [sweeps.rib-sizes]
    template = "fig16-rib"                  # a scene of this file

    [sweeps.rib-sizes.vary]
    stitch_size = [[0.004, 0.0032], [0.006, 0.005]]
    "pattern.edits" = [[{ op = "pattern", pattern = "rib-2x2" }],
                       [{ op = "pattern", pattern = "seed" }]]

gives the scenes ``rib-sizes-1`` to ``rib-sizes-4``. A key is a scene key (``stitch_size``,
``input``, ``stages``, ...) or ``<stage>.<parameter>`` for the scene's stage table. The
number of scenes is bounded before anything is expanded.
"""

from __future__ import annotations

import copy
import itertools
import math

from stitchmesh.errors import ConfigError
from stitchmesh.makesafe import MAX_NAME, check_name
from stitchmesh.stagespec import expect, unknown_keys

MAX_SWEEP_SCENES = 1000
SWEEP_KEYS = {"template", "vary", "description"}


def _fail(message: str, key: str, path: str, fix: str) -> None:
    raise ConfigError(message, path=path, element=f"key {key}", fix=fix)


def expand_sweeps(sweeps, scenes: dict, scene_keys: set, stages: set,
                  path: str) -> tuple[dict, dict[str, list[str]]]:
    """(the scenes table with every sweep's scenes added, sweep name -> its scene names).

    sweeps: the [sweeps] table; scenes: the [scenes] table (not changed); scene_keys: the keys
    a scene may have; stages: the installed stage names."""
    expect(sweeps, dict, "sweeps", path, "a table of sweeps")
    out, names = dict(scenes), {}
    for name, sweep in sweeps.items():
        key = f"sweeps.{name}"
        check_name(name, key, path, "sweep")
        expect(sweep, dict, key, path, 'a table: { template = "scene", vary = { ... } }')
        unknown_keys(sweep, SWEEP_KEYS, key + ".", path)
        template = sweep.get("template")
        if not isinstance(template, str) or template not in scenes:
            _fail(f"template {template!r} is not a scene", f"{key}.template", path,
                  f"name one of {', '.join(scenes)}")
        vary = sweep.get("vary")
        if not isinstance(vary, dict) or not vary:
            _fail("vary must be a table of lists of values", f"{key}.vary", path,
                  'write vary = { stitch_size = [[0.004, 0.003], [0.005, 0.004]] }')
        for k, values in vary.items():
            if not isinstance(values, list) or not values:
                _fail(f"{k} must list its values", f"{key}.vary.{k}", path,
                      f'write "{k}" = [value1, value2]')
            stage, _, param = k.partition(".")
            if param and stage not in stages:
                _fail(f"{stage!r} is not a stage", f"{key}.vary.{k}", path,
                      f"write <stage>.<parameter> with a stage of {', '.join(sorted(stages))}")
            if not param and k not in scene_keys:
                _fail(f"{k!r} is not a scene key", f"{key}.vary.{k}", path,
                      f"use one of {', '.join(sorted(scene_keys))} or <stage>.<parameter>")
        count = math.prod(len(v) for v in vary.values())
        if count > MAX_SWEEP_SCENES:
            _fail(f"the sweep makes {count} scenes, more than {MAX_SWEEP_SCENES}", f"{key}.vary",
                  path, "sweep fewer values, or split the sweep")
        if len(f"{name}-{count}") > MAX_NAME:
            _fail(f"the sweep's scene names ({name}-1 to {name}-{count}) would be longer than "
                  f"{MAX_NAME} characters", key, path, "give the sweep a shorter name")
        names[name] = []
        for i, combo in enumerate(itertools.product(*vary.values()), start=1):
            scene_name = f"{name}-{i}"
            if scene_name in out:
                _fail(f"the sweep's scene {scene_name!r} is a scene already", key, path,
                      "rename the sweep or the scene")
            table = copy.deepcopy(scenes[template])
            said = []
            for k, value in zip(vary, combo):
                stage, _, param = k.partition(".")
                if param:
                    table.setdefault(stage, {})
                    expect(table[stage], dict, f"scenes.{template}.{stage}", path, "a table")
                    table[stage][param] = copy.deepcopy(value)
                else:
                    table[k] = copy.deepcopy(value)
                said.append(f"{k} = {_short(value)}")
            table["description"] = (f"{sweep.get('description') or scenes[template].get('description', template)}"
                                    f" (sweep {name} {i} of {count}: {'; '.join(said)})")
            out[scene_name] = table
            names[name].append(scene_name)
    return out, names


def _short(value) -> str:
    """A value as a short text for a description."""
    text = repr(value)
    if isinstance(value, list) and value and isinstance(value[0], dict):
        text = ", ".join(str(v.get("pattern", v.get("op", "?"))) for v in value)
    return text if len(text) <= 60 else text[:57] + "..."
