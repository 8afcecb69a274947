"""Errors that the command-line tools turn into one clear message and a non-zero exit."""

from __future__ import annotations


class StitchMeshError(Exception):
    """An input problem the user can fix.

    path: the file at fault; element: where in it (``face 12``, ``edge 3 (vertices 4-9)``,
    ``line 7, column 3``, ``key label.seeds``); fix: what to do about it.
    """

    exit_code = 2

    def __init__(self, message: str, *, path: str | None = None, element: str | None = None,
                 fix: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.path = path
        self.element = element
        self.fix = fix

    def __str__(self) -> str:
        where = ": ".join(str(p) for p in (self.path, self.element) if p)
        text = f"{where}: {self.message}" if where else self.message
        if self.fix:
            text += f"\n  fix: {self.fix}"
        return text


class ConfigError(StitchMeshError):
    """pipeline.toml (or a --set override) is wrong: unknown key, wrong type, impossible value."""


class MeshError(StitchMeshError):
    """An input mesh cannot be used: unreadable, non-manifold, non-orientable, degenerate."""


class SchemaError(StitchMeshError):
    """An HDF5 stage file breaks the schema in formats/SCHEMA.md."""


class FacesError(StitchMeshError):
    """A stage cannot make its output on some faces of its input mesh; ``faces``: their
    indices (a list of int, possibly empty), which the stage's command marks in
    ``<output>-error.vtu``."""

    def __init__(self, message: str, *, faces=(), **kwargs) -> None:
        super().__init__(message, **kwargs)
        self.faces = list(faces)


class LabelError(FacesError):
    """The mesh cannot be separated into knitting rows (paper section 5.1)."""


class TessellateError(FacesError):
    """A labelled mesh cannot be tessellated with the requested stitch size and values."""


class RelaxError(StitchMeshError):
    """A relaxation cannot run or went wrong (non-finite values)."""


class CheckFailed(StitchMeshError):
    """Built outputs fail a check of what they must be (stitchmesh.checks): exit 1, not 2,
    since the input was valid and the stage that made them is at fault."""

    exit_code = 1
