"""Every stage's parameters as one frozen, typed object built from its declaration (issue 30
item 2): the type has exactly the declared parameters, it cannot be changed, a missing or
unknown key is refused naming it, and each kernel runs on the bare declared defaults."""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping

import numpy as np
import pytest

from conftest import SWATCH_CONFIG, label_and_tessellate
from stitchmesh import registry
from stitchmesh.errors import ConfigError
from stitchmesh.formats.hdf5 import read_stage_file
from stitchmesh.numerics import generators
from stitchmesh.registry import stage_defaults

STAGES = sorted(registry.stages())
KINDS = {"float": float, "int": int, "bool": bool, "str": str, "file": str, "folders": tuple}


@pytest.mark.parametrize("name", STAGES)
def test_the_params_type_has_exactly_the_declared_parameters_typed_by_kind(name):
    spec = registry.get(name)
    fields = {f.name: f.type for f in dataclasses.fields(spec.params_type)}
    assert list(fields) == [p.name for p in spec.parameters]
    params = spec.params(stage_defaults(name))
    for p in spec.parameters:
        value = getattr(params, p.name)
        if p.kind in KINDS:
            assert type(value) is KINDS[p.kind], p.name
        elif p.kind == "choice":
            assert value == p.default and type(value) is type(p.default), p.name
        elif isinstance(p.default, list):
            assert isinstance(value, tuple) and len(value) == len(p.default), p.name
        elif isinstance(p.default, dict):
            assert isinstance(value, Mapping) and not isinstance(value, dict), p.name
    assert spec.params(params) is params          # an object of the type passes as it is


@pytest.mark.parametrize("name", STAGES)
def test_the_params_object_is_frozen_and_has_no_other_attributes(name):
    spec = registry.get(name)
    params = spec.params(stage_defaults(name))
    first = spec.parameters[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(params, first, spec.parameters[0].default)
    with pytest.raises(AttributeError):
        params.not_a_parameter                    # noqa: B018 (slots: no stray attributes)
    assert not hasattr(params, "get") and not hasattr(params, "__getitem__")


@pytest.mark.parametrize("name", STAGES)
def test_nested_values_are_read_only(name):
    spec = registry.get(name)
    params = spec.params(stage_defaults(name))
    for p in spec.parameters:
        value = getattr(params, p.name)
        assert not isinstance(value, (list, dict, set)), p.name
        for item in value if isinstance(value, tuple) else ():
            assert not isinstance(item, (list, dict)), p.name


@pytest.mark.parametrize("name", STAGES)
def test_a_missing_key_is_refused_naming_it(name):
    spec = registry.get(name)
    for p in spec.parameters:
        given = stage_defaults(name)
        del given[p.name]
        with pytest.raises(ConfigError, match="missing parameter") as info:
            spec.params(given)
        assert info.value.element == f"key {name}.{p.name}"


@pytest.mark.parametrize("name", STAGES)
def test_an_unknown_key_is_refused_naming_it(name):
    spec = registry.get(name)
    first = spec.parameters[0].name
    with pytest.raises(ConfigError, match="unknown key") as info:
        spec.params(dict(stage_defaults(name), **{first + "x": 1}))
    assert info.value.element == f"key {name}.{first}x"
    assert first in info.value.fix                # the did-you-mean


def test_a_value_of_the_wrong_type_is_refused_naming_it_and_numbers_are_converted():
    spec = registry.get("yarn-relax")
    with pytest.raises(ConfigError, match="expected a number") as info:
        spec.params(dict(stage_defaults("yarn-relax"), tau="big"))
    assert info.value.element == "key yarn-relax.tau"
    with pytest.raises(ConfigError, match="boolean") as info:
        spec.params(dict(stage_defaults("yarn-relax"), max_steps=True))
    assert info.value.element == "key yarn-relax.max_steps"
    params = spec.params(dict(stage_defaults("yarn-relax"), tau=1, max_steps=np.int64(7)))
    assert type(params.tau) is float and params.tau == 1.0
    assert type(params.max_steps) is int and params.max_steps == 7


def test_the_defaults_dict_is_still_a_fresh_dict():
    a = stage_defaults("label")
    a["seeds"].append({"lowest": "x"})
    assert stage_defaults("label")["seeds"] == [{"lowest": "y"}]


# ---- each kernel on its bare declared defaults, on a tiny input ----------------------------

SHEET = (2.0, 1.5)
SIZE = (0.25, 0.2)


@pytest.fixture(scope="module")
def sheet():
    return generators.sheet(*SHEET, columns=6, rows=5)


@pytest.fixture(scope="module")
def stitches(sheet):
    from stitchmesh.stages.label.kernel import label_mesh
    from stitchmesh.stages.tessellate.kernel import tessellate

    labelled = label_mesh(*sheet, stage_defaults("label")).mesh
    return tessellate(labelled, SIZE, stage_defaults("tessellate"))


@pytest.fixture(scope="module")
def stitch_file(tmp_path_factory):
    return label_and_tessellate(tmp_path_factory.mktemp("params"), SWATCH_CONFIG)[2]


def test_remesh_runs_on_its_defaults(sheet):
    from stitchmesh.stages.remesh.kernel import remesh

    r = remesh(*sheet, stage_defaults("remesh"), SIZE)
    assert r.mesh.n_faces > 0 and np.isfinite(r.mesh.vertices).all()


def test_label_runs_on_its_defaults(sheet):
    from stitchmesh.stages.label.kernel import label_mesh

    res = label_mesh(*sheet, stage_defaults("label"))
    assert res.mesh.n_rows() == 5 and len(res.mismatched_edges) == 0


def test_tessellate_runs_on_its_defaults(stitches):
    # each of the 6 course edges (1/3 long) takes round(1.33) = 1 stitch; 1.5 / 0.2: 7 rows
    assert stitches.mesh.n_faces == 6 * 7 and stitches.mesh.n_rows() == 7


def test_pattern_runs_on_its_defaults(stitch_file, tmp_path):
    main = registry.load_main(registry.get("pattern"))
    out = str(tmp_path / "pattern.h5")
    assert main([stitch_file, "-o", out, "-q"]) == 0
    before, after = read_stage_file(stitch_file).mesh, read_stage_file(out).mesh
    assert np.array_equal(before.face_stitch_type, after.face_stitch_type)   # no edits


def test_mesh_relax_runs_on_its_defaults(stitches):
    from stitchmesh.stages.mesh_relax.kernel import relax

    res = relax(stitches.mesh, stitches.input_mesh, stage_defaults("mesh-relax"))
    assert res.converged and np.isfinite(res.positions).all() and not len(res.inverted)


def test_yarn_gen_runs_on_its_defaults(stitch_file, tmp_path):
    from stitchmesh.stages.yarn_gen.cli import generate_file

    sf, figures = generate_file(stitch_file, stage_defaults("yarn-gen"), str(tmp_path),
                                logging.getLogger("test"))
    assert sf.yarns.n_points > 0 and figures["radius"] > 0    # radius 0: sized from the mesh


def test_yarn_relax_runs_on_its_defaults():
    """As the command sets it up on the defaults: the border loops held (Eq. 5) and the patch
    forces on (swatch_builder.relax_swatch with no settings changed)."""
    from swatch_builder import relax_swatch, yarn_swatch

    y, mesh = yarn_swatch("sheet", {"width": 0.03, "height": 0.024, "columns": 1, "rows": 1})
    res, _ = relax_swatch(y, mesh)
    assert res.converged and res.steps < stage_defaults("yarn-relax")["max_steps"]
    assert np.isfinite(res.X).all()


def test_the_kernels_refuse_a_table_missing_a_parameter(sheet, stitches):
    """No fallbacks: a kernel given a table without a declared parameter names the first one
    missing instead of assuming a value."""
    from stitchmesh.stages.label.kernel import label_mesh
    from stitchmesh.stages.mesh_relax.kernel import relax as mesh_relax
    from stitchmesh.stages.tessellate.kernel import tessellate
    from stitchmesh.stages.yarn_relax import kernel as yarn_relax

    calls = {"label": lambda: label_mesh(*sheet, {"seeds": [{"lowest": "y"}]}),
             "tessellate": lambda: tessellate(stitches.input_mesh, SIZE, {"seams": []}),
             "mesh-relax": lambda: mesh_relax(stitches.mesh, stitches.input_mesh, {"levels": 2}),
             "yarn-relax": lambda: yarn_relax.relax(np.zeros((0, 3)), None, {"solver": "lbfgs"},
                                                    yarn_relax.Constraint([]))}
    for name, call in calls.items():
        first_missing = next(p.name for p in registry.get(name).parameters
                             if p.name not in ("seeds", "seams", "levels", "solver"))
        with pytest.raises(ConfigError, match="missing parameter") as info:
            call()
        assert info.value.element == f"key {name}.{first_missing}", name
