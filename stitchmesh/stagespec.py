"""What a stage declares about itself, in one place (its package's ``spec.py``).

A stage registers a :class:`StageSpec` through the entry-point group ``stitchmesh.stages``; the
configuration checks, ``--help``, the generated Make rules, the parameter reference
(docs/PARAMETERS.md), the views, the pictures and the history files all come from it. Nothing
here imports a stage, numba or h5py: loading every declaration is cheap.

File kinds: ``polygon-mesh`` is a scene's input (a mesh file meshio reads, or a built-in
generator); the others are the schema's kinds (formats/SCHEMA.md).
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import numbers
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType

from stitchmesh.errors import ConfigError
from stitchmesh.makesafe import rule_path, unsafe_path_characters

STAGE_NAME = "[a-z][a-z0-9]*(-[a-z0-9]+)*"
POLYGON_MESH = "polygon-mesh"
STITCH_MESH = "stitch-mesh"
YARN_MODEL = "yarn-model"
FILE_KINDS = (POLYGON_MESH, "labelled-mesh", STITCH_MESH, YARN_MODEL)
PARAMETER_KINDS = ("float", "int", "bool", "str", "choice", "file", "folders", "value")
SCENE_SETTINGS = ("input", "units", "stitch_size")
_PYTHON_TYPES = {"float": float, "int": int, "bool": bool, "str": str, "file": str}

# check(value, key, path): raises ConfigError naming ``key`` (the parameter's dotted path)
Check = Callable[[object, str, str], None]


def type_name(value) -> str:
    return type(value).__name__


def expect(value, types, key: str, path: str, what: str):
    """``value`` if it is of ``types`` (a bool is never a number), else a ConfigError."""
    allowed = types if isinstance(types, tuple) else (types,)
    if isinstance(value, bool) and bool not in allowed:
        raise ConfigError(f"expected {what}, got a boolean", path=path, element=f"key {key}",
                          fix=f"write {what}")
    if not isinstance(value, allowed):
        raise ConfigError(f"expected {what}, got {type_name(value)} {value!r}", path=path,
                          element=f"key {key}", fix=f"write {what}")
    return value


def unknown_keys(table: dict, allowed, prefix: str, path: str) -> None:
    """A ConfigError for the first key of ``table`` not in ``allowed``, with a did-you-mean."""
    for key in table:
        if key not in allowed:
            near = difflib.get_close_matches(key, list(allowed), n=3)
            hint = (f"did you mean {', '.join(near)}?" if near
                    else f"allowed: {', '.join(sorted(allowed)) or 'none'}")
            raise ConfigError("unknown key", path=path, element=f"key {prefix}{key}",
                              fix=f"remove it or correct the spelling ({hint})")


def check_make_safe_path(value: str, key: str, path: str) -> None:
    """A path that a generated Make rule can name (stitchmesh.makesafe.rule_path); "" is
    none."""
    if value:
        rule_path(value, key, path)


def is_point(value) -> bool:
    """A list of three finite numbers (not bools)."""
    return (isinstance(value, list) and len(value) == 3
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                    for x in value))


def check_point(value, key: str, path: str) -> list:
    """A point: a list of three finite numbers (not bools), else a ConfigError naming ``key``."""
    p = expect(value, list, key, path, "a list of three numbers")
    if not is_point(p):
        raise ConfigError("point must be three finite numbers", path=path,
                          element=f"key {key}", fix="write point = [x, y, z]")
    return p


def is_index(value) -> bool:
    """A non-negative whole number (not a bool)."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def frozen_value(value):
    """A TOML value made read-only: lists and tuples (at any depth) become tuples, tables
    read-only mappings (types.MappingProxyType); other values are returned as they are."""
    if isinstance(value, (list, tuple)):
        return tuple(frozen_value(v) for v in value)
    if isinstance(value, Mapping):
        return MappingProxyType({k: frozen_value(v) for k, v in value.items()})
    return value


@dataclass(frozen=True)
class Parameter:
    """One stage parameter.

    kind: float, int (ranges ``low``..``high``, ``low_open``/``high_open`` make a bound
    exclusive), bool, str, choice (one of ``choices``), file (a path relative to pipeline.toml,
    "" for none: the stage's output depends on it), folders (a list of folder paths relative to
    pipeline.toml: the output depends on their files), value (any TOML value, checked by
    ``check``). ``check`` runs after the kind's own checks, for structured values.
    yarn: the key of a scene's ``yarn`` table that sets this parameter ("" for none), its value
    (scene units) times ``yarn_factor``, e.g. ``diameter`` x 0.5 for a radius.
    """

    name: str
    default: object
    doc: str
    kind: str = "value"
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    check: Check | None = None
    unit: str = ""
    yarn: str = ""
    yarn_factor: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in PARAMETER_KINDS:
            raise ValueError(f"parameter {self.name}: unknown kind {self.kind!r}")
        if self.kind == "choice" and self.default not in self.choices:
            raise ValueError(f"parameter {self.name}: default not among its choices")

    def range_text(self) -> str:
        """The allowed values in words, e.g. ``> 0 and <= 1`` or ``"shape" or "motion"``."""
        if self.kind == "choice":
            return " or ".join(f'"{c}"' if isinstance(c, str) else str(c) for c in self.choices)
        if self.kind in ("float", "int"):
            fmt = "{:d}" if self.kind == "int" else "{:g}"
            parts = []
            if self.low is not None:
                parts.append(f"{'>' if self.low_open else '>='} " + fmt.format(self.low))
            if self.high is not None:
                parts.append(f"{'<' if self.high_open else '<='} " + fmt.format(self.high))
            return " and ".join(parts)
        return ""

    def example(self) -> str:
        return f"{self.name} = {toml_value(self.default)}"

    def validate(self, value, key: str, path: str) -> None:
        """Raise ConfigError (naming ``key``) unless ``value`` is allowed."""
        fix = f"write e.g. {self.example()}"
        if self.kind == "float":
            expect(value, (int, float), key, path, "a number")
            self._check_range(value, key, path, fix)
        elif self.kind == "int":
            expect(value, int, key, path, "a whole number")
            self._check_range(value, key, path, fix)
        elif self.kind == "bool":
            expect(value, bool, key, path, "true or false")
        elif self.kind in ("str", "file"):
            expect(value, str, key, path, "a file path" if self.kind == "file" else "a string")
            if self.kind == "file":
                check_make_safe_path(value, key, path)
        elif self.kind == "choice":
            if value not in self.choices or isinstance(value, bool):
                raise ConfigError(f"{self.name} must be {self.range_text()}", path=path,
                                  element=f"key {key}", fix=fix)
        elif self.kind == "folders":
            expect(value, list, key, path, "a list of folders")
            if not all(isinstance(x, str) and x for x in value):
                raise ConfigError(f"{self.name} must list folder paths", path=path,
                                  element=f"key {key}", fix=f"write {self.name} = [\"mine\"]")
            for i, folder in enumerate(value):
                check_make_safe_path(folder, f"{key}[{i}]", path)
        if self.check is not None:
            self.check(value, key, path)

    @property
    def python_type(self) -> type:
        """The type of its field in the stage's parameter object (StageSpec.params_type):
        float, int, bool, str; a choice the type of its default; folders and list values a tuple,
        table values a read-only mapping; any other value ``object``."""
        if self.kind in _PYTHON_TYPES:
            return _PYTHON_TYPES[self.kind]
        if self.kind == "choice":
            return type(self.default)
        if self.kind == "folders" or isinstance(self.default, (list, tuple)):
            return tuple
        return Mapping if isinstance(self.default, Mapping) else object

    def converted(self, value, key: str, path: str):
        """``value`` as its field in the parameter object holds it: a float parameter's number
        as a float, an int parameter's as an int, lists (at any depth) as tuples, tables as
        read-only mappings. A value of the wrong type is a ConfigError naming ``key``; ranges and
        choices are checked by :meth:`validate`, not here."""
        if self.kind == "float":
            return float(expect(value, numbers.Real, key, path, "a number"))
        if self.kind == "int":
            return int(expect(value, numbers.Integral, key, path, "a whole number"))
        if self.kind == "bool":
            return expect(value, bool, key, path, "true or false")
        if self.kind in ("str", "file"):
            return expect(value, str, key, path,
                          "a file path" if self.kind == "file" else "a string")
        return frozen_value(value)

    def _check_range(self, value, key: str, path: str, fix: str) -> None:
        bad = not math.isfinite(value)
        if self.low is not None:
            bad |= value <= self.low if self.low_open else value < self.low
        if self.high is not None:
            bad |= value >= self.high if self.high_open else value > self.high
        if bad:
            raise ConfigError(f"{self.name} = {value} must be {self.range_text()}", path=path,
                              element=f"key {key}", fix=fix)


@dataclass(frozen=True)
class SideOutput:
    """A file a stage writes beside its output: ``<output stem><suffix>``.

    when: the bool parameter that turns it on ("" = always); on_failure: written only when the
    stage fails (an error view marking the offending elements), so never a Make target.
    """

    suffix: str
    doc: str
    when: str = ""
    on_failure: bool = False


@dataclass(frozen=True)
class Picture:
    """A PNG ``make pictures`` renders from the stage's output with stitchmesh-render:
    ``<build>/pictures/<scene>-<stage><suffix>.png``."""

    suffix: str
    color: str
    views: str
    doc: str


@dataclass(frozen=True)
class ReportColumn:
    """A column of the batch report (stitchmesh.report) read from the stage's history: either
    ``attribute``, a global attribute of the history (a whole number, 0 where the history lacks
    it), or ``total``, the sum of a per-step variable (empty where the history lacks it)."""

    name: str
    attribute: str = ""
    total: str = ""

    def __post_init__(self) -> None:
        if bool(self.attribute) == bool(self.total):
            raise ValueError(f"report column {self.name}: give one of attribute and total")


@dataclass(frozen=True)
class HistoryVariable:
    """One per-step quantity of a stage's netCDF history: units (CF), long name, dtype
    ("f8" or "i4")."""

    units: str
    long_name: str
    dtype: str = "f8"


@dataclass(frozen=True)
class StageSpec:
    """A pipeline stage as the rest of stitchmesh sees it.

    name: as in pipeline.toml (``mesh-relax``); order: its place in the pipeline (scenes list
    stages by increasing order); reads: the file kinds it takes; writes: the kind it writes;
    main: ``module:function`` of its command line (argv list -> exit code); command: the
    installed executable ("" to run as ``stitchmesh-stage NAME``); parameters: its [<name>]
    table; scene_settings: the scene keys it reads (they go into its parameter stamp);
    views: suffixes of the VTK files stitchmesh-export writes from its output ("" is
    ``<stage>.vtu``); side_outputs, pictures, history: see those classes; depends(params,
    base): files its parameters name beyond ``file`` and ``folders`` parameters (e.g. patterns
    named by name), paths absolute or relative to ``base`` (pipeline.toml's folder);
    resume_argument: the flag the Make rule passes so that a run after an interruption
    continues from its checkpoint ("" for stages without checkpoints). threads: the most
    threads its kernels put to use (a workflow engine reserves them and passes the count in
    STITCHMESH_THREADS); memory_mb: a first estimate of its peak memory in MiB for a cluster
    scheduler (raised from the last run's record where there is one). view_color: the cell
    array its views are coloured by in ParaView (stitchmesh.paraview_script; a yarn view is
    coloured by yarn whatever this says). report_columns: columns of the batch report its
    history fills beyond the ``<name>_steps``, ``_residual`` and ``_converged`` that every stage
    with a history gets (``<name>`` with ``-`` as ``_``).
    """

    name: str
    summary: str
    order: int
    reads: tuple[str, ...]
    writes: str
    main: str
    command: str = ""
    paper: str = ""
    parameters: tuple[Parameter, ...] = ()
    scene_settings: tuple[str, ...] = ()
    views: tuple[str, ...] = ()
    side_outputs: tuple[SideOutput, ...] = ()
    pictures: tuple[Picture, ...] = ()
    history: dict[str, HistoryVariable] = field(default_factory=dict)
    default: bool = True
    depends: Callable[[dict, str], list[str]] | None = None
    resume_argument: str = ""
    threads: int = 1
    memory_mb: int = 1024
    view_color: str = "stitch_type"
    report_columns: tuple[ReportColumn, ...] = ()

    def __post_init__(self) -> None:
        if not re.fullmatch(STAGE_NAME, self.name, re.ASCII):
            raise ValueError(f"stage {self.name!r}: a stage name is {STAGE_NAME} (it names "
                             "files, make targets and variables)")
        words = [*self.views, *(s.suffix for s in self.side_outputs),
                 *(p.suffix for p in self.pictures)]
        if any(unsafe_path_characters(w) for w in words):
            raise ValueError(f"stage {self.name}: a view, side output or picture suffix holds "
                             "a character the Make rules cannot name")
        bad = [k for k in (*self.reads, self.writes) if k not in FILE_KINDS]
        if bad:
            raise ValueError(f"stage {self.name}: unknown file kind {bad[0]!r}")
        if self.writes == POLYGON_MESH:
            raise ValueError(f"stage {self.name}: a stage writes a schema file, not a mesh")
        unknown = [s for s in self.scene_settings if s not in SCENE_SETTINGS]
        if unknown:
            raise ValueError(f"stage {self.name}: unknown scene setting {unknown[0]!r}")
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise ValueError(f"stage {self.name}: a parameter is declared twice")
        if self.report_columns and not self.history:
            raise ValueError(f"stage {self.name}: report columns are read from a history, and "
                             "it declares none")
        for column in self.report_columns:
            if column.total and column.total not in self.history:
                raise ValueError(f"stage {self.name}: report column {column.name} totals "
                                 f"{column.total}, which is not a history variable")
        for side in self.side_outputs:
            if side.when and self.parameter(side.when).kind != "bool":
                raise ValueError(f"stage {self.name}: {side.suffix} is turned on by "
                                 f"{side.when}, which is not a bool parameter")

    @property
    def column_prefix(self) -> str:
        """Its batch report columns' prefix: ``mesh-relax`` -> ``mesh_relax``."""
        return self.name.replace("-", "_")

    @property
    def make_variable(self) -> str:
        """The make variable naming its program: ``mesh-relax`` -> ``MESH_RELAX``."""
        return self.name.upper().replace("-", "_")

    def parameter(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def defaults(self) -> dict:
        """A fresh dict of the parameter defaults (safe to mutate)."""
        return {p.name: copy.deepcopy(p.default) for p in self.parameters}

    @cached_property
    def params_type(self) -> type:
        """The frozen dataclass (slots) of its parameters, one field per declared parameter
        typed by :attr:`Parameter.python_type`; its kernels read their settings from one
        (``params.k_stretch``), built by :meth:`params`."""
        words = re.split("[^a-z0-9]", self.name)
        cls = dataclasses.make_dataclass(
            "".join(w.capitalize() for w in words) + "Params",
            [(p.name, p.python_type) for p in self.parameters], frozen=True, slots=True)
        cls.__doc__ = (f"The [{self.name}] parameters, as declared by the stage "
                       f"(stitchmesh.stagespec.StageSpec.params).")
        return cls

    def params(self, values, path: str = "") -> object:
        """Its parameter object (:attr:`params_type`) from ``values``, a mapping of every
        declared parameter and no other (an object of the type is returned as it is).
        A missing or unknown key, or a value of the wrong type, is a ConfigError naming it."""
        if isinstance(values, self.params_type):
            return values
        expect(values, Mapping, self.name, path, "a table of parameters")
        unknown_keys(values, {p.name for p in self.parameters}, f"{self.name}.", path)
        missing = [p.name for p in self.parameters if p.name not in values]
        if missing:
            raise ConfigError(f"missing parameter{'s' if len(missing) > 1 else ''} "
                              f"{', '.join(missing)}", path=path,
                              element=f"key {self.name}.{missing[0]}",
                              fix=f"pass every declared parameter (stage_defaults("
                                  f"{self.name!r}) gives the defaults)")
        return self.params_type(**{p.name: p.converted(values[p.name], f"{self.name}.{p.name}",
                                                       path)
                                   for p in self.parameters})

    def check_table(self, table, prefix: str, path: str) -> dict:
        """Type- and range-check a [<stage>] table (or --set overrides); returns it unchanged.
        ``prefix`` is the table's dotted key, e.g. ``scenes.tube.mesh-relax``."""
        expect(table, dict, prefix, path, "a table")
        key = f"{prefix}." if prefix else ""
        by_name = {p.name: p for p in self.parameters}
        unknown_keys(table, by_name, key, path)
        for name, value in table.items():
            by_name[name].validate(value, key + name, path)
        return table

    def side_outputs_for(self, params: dict) -> list[SideOutput]:
        """The side outputs a successful run with ``params`` writes."""
        return [s for s in self.side_outputs
                if not s.on_failure and (not s.when or params[s.when])]


def toml_value(value) -> str:
    """A Python value as TOML text (for examples and the parameter reference)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, float):
        text = repr(value)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + " }" \
            if value else "{}"
    return str(value)
