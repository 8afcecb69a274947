"""Finding patterns by name: the built-in library (patterns/, installed as the data package
``stitchmesh.patterns``), folders in $STITCHMESH_PATTERNS, then the stage's ``pattern_dirs``;
later folders win. A name with a slash or ending in ``.pattern`` or ``.ks`` is a file path
(relative to pipeline.toml). ``.ks`` files are KnitSpeak (knitspeak.py, knitspeak_pattern.py)."""

from __future__ import annotations

import difflib
import os
from importlib import resources

from stitchmesh.catalog import Catalog
from stitchmesh.errors import ConfigError
from stitchmesh.stages.pattern.knitspeak_pattern import knitspeak_pattern
from stitchmesh.stages.pattern.textformat import MAX_TEXT, Pattern, parse_pattern

ENV_VAR = "STITCHMESH_PATTERNS"
SUFFIX = ".pattern"
KNITSPEAK = ".ks"
SUFFIXES = (SUFFIX, KNITSPEAK)


def _stem(entry: str) -> str | None:
    """A library file's pattern name, or None for a file that is no pattern."""
    for suffix in SUFFIXES:
        if entry.endswith(suffix):
            return entry[:-len(suffix)]
    return None


def read_text(path: str) -> str:
    """A pattern file's text; bytes that are not UTF-8, and files over the size limit, are
    refused naming the line and column."""
    with open(path, "rb") as fh:
        data = fh.read(MAX_TEXT * 4 + 1)
    if len(data) > MAX_TEXT * 4:
        raise ConfigError("the file is too large for a pattern", path=path,
                          fix=f"a pattern file holds at most {MAX_TEXT} characters")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[:exc.start]
        line = before.count(b"\n") + 1
        column = exc.start - (before.rfind(b"\n") + 1) + 1
        raise ConfigError(f"byte 0x{data[exc.start]:02x} is not UTF-8 text", path=path,
                          element=f"line {line}, column {column}",
                          fix="save the file as UTF-8") from None


def library_folders(extra_folders=(), base: str = ".") -> list[str]:
    """The folders patterns are looked up in, later ones winning."""
    env = [p for p in os.environ.get(ENV_VAR, "").split(os.pathsep) if p]
    return [str(resources.files("stitchmesh.patterns")), *env,
            *(os.path.join(base, f) for f in extra_folders)]


def is_path(name: str) -> bool:
    """A pattern named by file path (relative to pipeline.toml) rather than by name."""
    return "/" in name or name.endswith(SUFFIXES)


def pattern_files(names: list[str], extra_folders=(), base: str = ".") -> list[str]:
    """The files the patterns ``names`` resolve to (names not found are left out: the stage
    itself refuses them with a did-you-mean)."""
    found: dict[str, str] = {}
    for folder in library_folders(extra_folders, base):
        if os.path.isdir(folder):
            for entry in sorted(os.listdir(folder)):
                if _stem(entry):
                    found[_stem(entry)] = os.path.join(folder, entry)
    return [os.path.normpath(os.path.join(base, n)) if is_path(n) else found[n]
            for n in names if is_path(n) or n in found]


class PatternLibrary:
    def __init__(self, catalog: Catalog, extra_folders=(), base: str = ".") -> None:
        self.folders = library_folders(extra_folders, base)
        self.catalog, self.base = catalog, base
        self._cache: dict[str, Pattern] = {}

    def names(self) -> dict[str, str]:
        """name -> file of every pattern in the library folders."""
        out = {}
        for folder in self.folders:
            if not os.path.isdir(folder):
                raise ConfigError("pattern folder not found", path=folder,
                                  fix=f"create it or remove it from pattern_dirs / {ENV_VAR}")
            for entry in sorted(os.listdir(folder)):
                if _stem(entry):
                    out[_stem(entry)] = os.path.join(folder, entry)
        return out

    def load_file(self, path: str, repeats: int = 0) -> Pattern:
        """The pattern in a file; ``repeats`` (KnitSpeak only): 0 for one period of the
        ``*...*`` repeat, N to keep whole rows with N repeats."""
        if (path, repeats) not in self._cache:
            if not os.path.isfile(path):
                raise ConfigError("pattern file not found", path=path,
                                  fix="check the path (relative to pipeline.toml)")
            name = _stem(os.path.basename(path)) or path
            if path.endswith(KNITSPEAK):
                pattern = knitspeak_pattern(read_text(path), self.catalog, path, name, repeats)
            elif repeats:
                raise ConfigError("repeats applies to KnitSpeak (.ks) patterns only", path=path,
                                  fix="leave repeats out (a text pattern is one repeat)")
            else:
                pattern = parse_pattern(read_text(path), self.catalog, path, name)
            self._cache[(path, repeats)] = pattern
        return self._cache[(path, repeats)]

    def __call__(self, name: str, key: str = "pattern", repeats: int = 0) -> Pattern:
        if is_path(name):
            return self.load_file(os.path.normpath(os.path.join(self.base, name)), repeats)
        known = self.names()
        if name not in known:
            near = difflib.get_close_matches(name, list(known), n=3, cutoff=0.4)
            raise ConfigError(f"no pattern named {name!r}", element=f"key {key}.pattern",
                              fix=f"nearest: {', '.join(near) or 'none'}; all: {', '.join(known)}")
        return self.load_file(known[name], repeats)
