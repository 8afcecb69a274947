"""stitchmesh-stage: run any installed stage by name, or list them.

  stitchmesh-stage --list                 the installed stages, what they read and write
  stitchmesh-stage NAME [ARGS...]         run stage NAME with its own arguments (NAME --help)

Built-in stages also have their own commands (stitchmesh-label, ...); a stage from another
package needs none: the generated Make rules run it through this launcher.
"""

from __future__ import annotations

import os
import sys

from stitchmesh import interrupt

interrupt.install()       # before the stage's modules load: a signal then stops it cleanly

from stitchmesh import registry                     # noqa: E402
from stitchmesh.errors import StitchMeshError       # noqa: E402

PROG = "stitchmesh-stage"


def listing() -> str:
    rows = []
    for spec in registry.stages().values():
        command = spec.command or f"{PROG} {spec.name}"
        rows.append(f"{spec.name:<12} {' | '.join(spec.reads):<15} -> {spec.writes:<14} "
                    f"{command:<26} {spec.summary}")
    return "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if not argv or argv[0] in ("-h", "--help"):
            sys.stdout.write(f"usage: {PROG} --list | NAME [ARGS...]\n\n" + __doc__.lstrip()
                             + "\ninstalled stages:\n" + listing())
            return 0 if argv else 2
        if argv[0] == "--list":
            sys.stdout.write(listing())
            return 0
        spec = registry.get(argv[0])
        return int(registry.load_main(spec)(argv[1:]) or 0)
    except StitchMeshError as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return err.exit_code


def run_command() -> int:
    """The entry point of the built-in stages' own commands (stitchmesh-label, ...): the stage
    whose declared command is the program's name, with signals caught from the start."""
    name = os.path.basename(sys.argv[0])
    try:
        spec = next(s for s in registry.stages().values() if s.command == name)
    except StopIteration:
        print(f"{name}: error: no installed stage declares the command {name!r}", file=sys.stderr)
        return 2
    except StitchMeshError as err:
        print(f"{name}: error: {err}", file=sys.stderr)
        return err.exit_code
    return int(registry.load_main(spec)(sys.argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
