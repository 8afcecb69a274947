"""Package discovery for the project's layout: the import package ``stitchmesh`` is assembled
from top-level folders (stages/ is ``stitchmesh.stages``, formats/ ``stitchmesh.formats`` ...).
Every folder with an ``__init__.py`` under a root is a package, so a new stage folder needs no
entry in a hand-kept list. Everything else is in pyproject.toml."""

import os

from setuptools import setup

ROOTS = {"stitchmesh": "stitchmesh", "stitchmesh.formats": "formats",
         "stitchmesh.numerics": "numerics", "stitchmesh.stages": "stages",
         "stitchmesh.stitch_types": "stitch_types", "stitchmesh.patterns": "patterns"}


def packages() -> list[str]:
    found = []
    for name, folder in ROOTS.items():
        for here, dirs, files in os.walk(folder):
            dirs[:] = sorted(d for d in dirs if not d.startswith((".", "__")))
            if "__init__.py" in files:
                rel = os.path.relpath(here, folder)
                found.append(name if rel == "." else f"{name}.{rel.replace(os.sep, '.')}")
    return found


setup(package_dir=ROOTS, packages=packages())
