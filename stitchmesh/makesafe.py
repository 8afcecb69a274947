"""What may reach the generated Make rules and the Snakemake workflow, and how.

Every string from pipeline.toml, from a folder listing or from the command line that ends up in
``<build>/rules.mk`` or ``<build>/Snakefile`` goes through one of the functions here:

- a **path** in a target or prerequisite list (files, folders, the build folder) cannot be
  escaped for make in every position (spaces split words, ``%`` makes a pattern rule, ``=``
  a target-specific variable, ``$`` a reference, ``*?[`` globs, ``:`` and ``(`` archive members,
  ``{`` a Snakemake wildcard), so it is refused, naming the key it came from, unless it holds
  only letters, digits (of any script) and ``- _ . / + , @``;
- a **name** (scene, sweep) must match ``[A-Za-z][A-Za-z0-9_-]{0,63}``: it begins with a
  letter, so it can never be read as an option (``-rf``), and it is short enough for a file
  name with a suffix;
- a **word** of a recipe is quoted for the shell and its ``$`` doubled for make
  (:func:`recipe_word`), so make expands nothing in it and the shell runs nothing in it.

docs/CONFIGURATION.md ("What may appear in names and paths") is the user-facing statement.
"""

from __future__ import annotations

import re
import shlex

from stitchmesh.errors import ConfigError

PATH_PUNCTUATION = "-_./+,@"
_SAFE_PATH = re.compile(r"[\w" + re.escape(PATH_PUNCTUATION) + r"]+\Z")
NAME_PATTERN = "[A-Za-z][A-Za-z0-9_-]{0,63}"
MAX_NAME = 64
_NAME = re.compile(NAME_PATTERN + r"\Z", re.ASCII)


def unsafe_path_characters(value: str) -> list[str]:
    """The characters of ``value`` a Make rule cannot name, in order of first appearance."""
    return list(dict.fromkeys(c for c in value if not _SAFE_PATH.match(c)))


def _shown(c: str) -> str:
    return {" ": "a space", "\n": "a newline", "\t": "a tab", "\r": "a carriage return"}.get(
        c, repr(c))


def rule_path(value: str, key: str, config: str, *, base: str = "") -> str:
    """``value`` unchanged when a Make rule and the workflow can name it as a file, else a
    ConfigError naming ``key`` (the pipeline.toml key, folder entry or make variable it came
    from). ``base``: the folder relative paths were joined to, blamed instead of the key when
    the characters are its own."""
    if not isinstance(value, str) or not value:
        raise ConfigError("the path is empty", path=config, element=f"key {key}",
                          fix="name a file or folder")
    bad = unsafe_path_characters(value)
    if not bad:
        return value
    what = ", ".join(_shown(c) for c in bad)
    if base and unsafe_path_characters(base):
        raise ConfigError(f"the folder {base!r} holds {what}, which the Make rules cannot "
                          "name", path=config, element=f"key {key}",
                          fix="move the project (or pipeline.toml) to a folder whose path has "
                              f"only letters, digits and {' '.join(PATH_PUNCTUATION)}")
    raise ConfigError(f"the path {value!r} holds {what}, which the Make rules cannot name",
                      path=config, element=f"key {key}",
                      fix=f"rename the file or folder (letters, digits and "
                          f"{' '.join(PATH_PUNCTUATION)} only are safe)")


def check_name(value, key: str, config: str, what: str = "scene") -> str:
    """A scene or sweep name, else a ConfigError naming ``key``."""
    if isinstance(value, str) and _NAME.match(value):
        return value
    shown = repr(value) if len(repr(value)) <= 40 else repr(value)[:37] + "..."
    raise ConfigError(f"{what} name {shown} is not a name: it must begin with a letter and hold "
                      f"only letters, digits, - and _ (at most {MAX_NAME} characters)",
                      path=config, element=f"key {key}",
                      fix=f"rename the {what}, e.g. {what}-1")


def recipe_word(value: str) -> str:
    """One word of a Make recipe: quoted for /bin/sh, ``$`` doubled so make leaves it alone."""
    if "\n" in value or "\r" in value or "\0" in value:
        raise ValueError(f"a recipe word cannot hold a line break or NUL: {value!r}")
    return shlex.quote(value).replace("$", "$$")
