"""The installed stages: every entry point of the group ``stitchmesh.stages``.

Each entry point loads to a :class:`~stitchmesh.stagespec.StageSpec` (or a callable returning
one). The built-in stages register in stitchmesh's own pyproject.toml exactly as a stage from
another installed package registers in its own:

    [project.entry-points."stitchmesh.stages"]
    my-stage = "my_package.spec:STAGE"
"""

from __future__ import annotations

import functools
import importlib
from importlib.metadata import entry_points

from stitchmesh.errors import ConfigError
from stitchmesh.stagespec import StageSpec

ENTRY_POINT_GROUP = "stitchmesh.stages"


class RegistryError(ConfigError):
    """An installed stage's declaration is broken (it does not load, or clashes with another)."""


@functools.lru_cache(maxsize=1)
def stages() -> dict[str, StageSpec]:
    """name -> declaration of every installed stage, in pipeline order."""
    found: dict[str, tuple[StageSpec, str]] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        where = f"entry point {ep.name} = {ep.value}"
        try:
            spec = ep.load()
            if callable(spec) and not isinstance(spec, StageSpec):
                spec = spec()
        except Exception as exc:              # a broken plugin must not hide the others' names
            raise RegistryError(f"the stage does not load: {type(exc).__name__}: {exc}",
                                path=_dist_name(ep), element=where,
                                fix="reinstall the package that provides it, or uninstall it") from exc
        if not isinstance(spec, StageSpec):
            raise RegistryError(f"it loads to {type(spec).__name__}, not a StageSpec",
                                path=_dist_name(ep), element=where,
                                fix="point the entry point at the stage's StageSpec")
        if spec.name != ep.name:
            raise RegistryError(f"the entry point is named {ep.name!r} but declares stage "
                                f"{spec.name!r}", path=_dist_name(ep), element=where,
                                fix="give the entry point the stage's name")
        if spec.name in found and found[spec.name][1] != ep.value:
            raise RegistryError(f"two installed packages declare stage {spec.name!r} "
                                f"({found[spec.name][1]} and {ep.value})", path=_dist_name(ep),
                                element=where, fix="uninstall one of them")
        found[spec.name] = (spec, ep.value)
    ordered = sorted(found.values(), key=lambda item: (item[0].order, item[0].name))
    for (a, _), (b, _) in zip(ordered, ordered[1:]):
        if a.order == b.order:
            raise RegistryError(f"stages {a.name!r} and {b.name!r} both declare order {a.order}",
                                element=f"entry point group {ENTRY_POINT_GROUP}",
                                fix="give each stage its own place in the pipeline")
    return {spec.name: spec for spec, _ in ordered}


def sources() -> dict[str, str]:
    """name -> file of the module each installed stage's declaration lives in (the generated
    Make rules are remade when one changes)."""
    import importlib.util

    out = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        found = importlib.util.find_spec(ep.module)
        if found is not None and found.origin:
            out[ep.name] = found.origin
    return out


def _dist_name(ep) -> str:
    dist = getattr(ep, "dist", None)
    return f"package {dist.name}" if dist is not None else "an installed package"


def get(name: str) -> StageSpec:
    """The declaration of stage ``name``; ConfigError naming the installed ones otherwise."""
    known = stages()
    if name not in known:
        import difflib

        near = difflib.get_close_matches(name, list(known), n=2)
        raise ConfigError(f"no stage named {name!r} is installed", element=f"stage {name}",
                          fix=(f"did you mean {' or '.join(near)}? " if near else "")
                          + f"installed stages: {', '.join(known)}")
    return known[name]


def stage_defaults(name: str) -> dict:
    """A fresh dict of stage ``name``'s parameter defaults."""
    return get(name).defaults()


def load_main(spec: StageSpec):
    """The stage's command-line function (argv list -> exit code)."""
    module, _, attr = spec.main.partition(":")
    return getattr(importlib.import_module(module), attr)
