"""Stage declarations and the registry: every installed stage declares itself completely and
consistently, broken plugins are refused by name, and the declarations drive validation."""

from __future__ import annotations

import types

import pytest

from conftest import run_tool
from stitchmesh import registry
from stitchmesh.errors import ConfigError
from stitchmesh.stagespec import FILE_KINDS, POLYGON_MESH, Parameter, StageSpec

BUILT_IN = ["remesh", "label", "tessellate", "pattern", "mesh-relax"]


def test_built_in_stages_register_through_entry_points_in_pipeline_order():
    found = registry.stages()
    assert [n for n in found if n in BUILT_IN] == BUILT_IN
    orders = [s.order for s in found.values()]
    assert orders == sorted(orders) and len(set(orders)) == len(orders)
    for name in BUILT_IN:
        assert registry.sources()[name].endswith("spec.py")


@pytest.mark.parametrize("name", BUILT_IN)
def test_each_declaration_is_complete_and_its_defaults_pass_its_own_checks(name):
    spec = registry.get(name)
    assert spec.summary and spec.main and spec.reads and spec.writes in FILE_KINDS
    spec.check_table(spec.defaults(), name, "test")
    main = registry.load_main(spec)
    assert callable(main)
    for p in spec.parameters:
        assert p.doc, f"{name}.{p.name} has no doc"
    a, b = spec.defaults(), spec.defaults()
    for value in a.values():                          # defaults are fresh copies
        if isinstance(value, list):
            value.append("x")
    assert b == registry.get(name).defaults()


@pytest.mark.parametrize("name", BUILT_IN)
def test_help_lists_every_declared_parameter(name):
    spec = registry.get(name)
    res = run_tool(spec.command, "--help")
    assert res.returncode == 0 and "usage" in res.stdout
    for p in spec.parameters:
        assert f"  {p.name} = " in res.stdout, p.name
    launched = run_tool("stitchmesh-stage", name, "--help")
    assert launched.returncode == 0 and launched.stdout == res.stdout


def test_launcher_lists_and_refuses_unknown_stages():
    res = run_tool("stitchmesh-stage", "--list")
    assert res.returncode == 0
    assert [line.split()[0] for line in res.stdout.splitlines()][:len(BUILT_IN)] == BUILT_IN
    bad = run_tool("stitchmesh-stage", "tesselate")
    assert bad.returncode == 2 and "did you mean tessellate" in bad.stderr


def test_parameter_kinds_check_type_and_range():
    p = Parameter("step", 1.0, "a step", kind="float", low=0.0, low_open=True, high=10.0)
    p.validate(10.0, "x.step", "f")
    for bad in (0.0, 10.5, float("nan"), True, "1"):
        with pytest.raises(ConfigError, match="x.step"):
            p.validate(bad, "x.step", "f")
    c = Parameter("mode", "a", "a mode", kind="choice", choices=("a", "b"))
    with pytest.raises(ConfigError, match='"a" or "b"'):
        c.validate("c", "k.mode", "f")
    with pytest.raises(ValueError):
        Parameter("mode", "z", "a mode", kind="choice", choices=("a", "b"))


def test_a_declaration_must_be_coherent():
    base = dict(name="x", summary="s", order=1, reads=("stitch-mesh",), writes="stitch-mesh",
                main="m:f")
    StageSpec(**base)
    with pytest.raises(ValueError, match="file kind"):
        StageSpec(**{**base, "reads": ("stitches",)})
    with pytest.raises(ValueError, match="schema file"):
        StageSpec(**{**base, "writes": POLYGON_MESH})
    with pytest.raises(ValueError, match="twice"):
        StageSpec(**base, parameters=(Parameter("a", 1, "a"), Parameter("a", 2, "b")))
    with pytest.raises(ValueError, match="scene setting"):
        StageSpec(**base, scene_settings=("colour",))
    assert StageSpec(**{**base, "name": "yarn-relax"}).make_variable == "YARN_RELAX"
    # a stage's name and suffixes become file names, make targets and variables
    for name in ("x;touch y", "X", "-x", "x-", "a b", "x$(y)", "é"):
        with pytest.raises(ValueError, match="a stage name is"):
            StageSpec(**{**base, "name": name})
    with pytest.raises(ValueError, match="cannot name"):
        StageSpec(**base, views=("-a b",))


class _EntryPoint:
    def __init__(self, name, value, loaded):
        self.name, self.value, self._loaded = name, value, loaded
        self.module = value.split(":")[0]
        self.dist = types.SimpleNamespace(name="bad-plugin")

    def load(self):
        if isinstance(self._loaded, Exception):
            raise self._loaded
        return self._loaded


@pytest.mark.parametrize("entry, message, where", [
    (("broken", "bad.spec:STAGE", ImportError("no module named bad")), "does not load",
     "package bad-plugin"),
    (("notspec", "bad.spec:STAGE", 42), "not a StageSpec", "package bad-plugin"),
    (("alias", "stitchmesh.stages.label.spec:STAGE", None), "declares stage 'label'",
     "package bad-plugin"),
    (("label", "bad.spec:OTHER", None), "two installed packages declare stage 'label'",
     "package bad-plugin"),
    (("clash", "bad.spec:STAGE", None), "both declare order 10",
     "entry point group stitchmesh.stages"),
])
def test_broken_plugins_are_refused_by_name(monkeypatch, entry, message, where):
    from stitchmesh.stages.label.spec import STAGE as LABEL

    name, value, loaded = entry
    if loaded is None:
        loaded = LABEL if name in ("alias", "label") else StageSpec(
            name="clash", summary="s", order=10, reads=("stitch-mesh",), writes="stitch-mesh",
            main="m:f")
    real = registry.entry_points(group=registry.ENTRY_POINT_GROUP)
    fake = [*real, _EntryPoint(name, value, loaded)]
    monkeypatch.setattr(registry, "entry_points", lambda group: fake)
    registry.stages.cache_clear()
    try:
        with pytest.raises(registry.RegistryError, match=message) as info:
            registry.stages()
        assert where in str(info.value)
    finally:
        monkeypatch.undo()
        registry.stages.cache_clear()
