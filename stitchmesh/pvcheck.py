"""Open VTK files in ParaView, as our users do: ``pvpython stitchmesh/pvcheck.py FILE...``
(``make check-vtk`` runs it on every .vtu and .vtp under build/). Each file is opened with
OpenDataFile (the reader ParaView picks, 5.11 or newer), updated, and must give cells and
points; prints one line per file and exits 1 if any failed. It runs in pvpython's own Python
and imports nothing of stitchmesh."""

import sys


def check(path: str) -> str:
    """'' if ParaView reads ``path`` into a dataset with points and cells, else why not."""
    from paraview.simple import Delete, OpenDataFile

    try:
        source = OpenDataFile(path)
    except RuntimeError as exc:                  # "File not readable. No reader found ..."
        return str(exc).strip()
    if source is None:
        return "ParaView has no reader for it"
    try:
        source.UpdatePipeline()
        info = source.GetDataInformation()
        points, cells = info.GetNumberOfPoints(), info.GetNumberOfCells()
    finally:
        Delete(source)
    if points == 0 or cells == 0:
        return f"read as {points} points and {cells} cells (empty or unreadable)"
    return ""


def main(paths: list[str]) -> int:
    if not paths:
        print("usage: pvpython stitchmesh/pvcheck.py FILE.vtu|FILE.vtp ...", file=sys.stderr)
        return 2
    failed = 0
    for path in paths:
        problem = check(path)
        failed += bool(problem)
        print(f"{'FAILED' if problem else 'ok'} {path}" + (f": {problem}" if problem else ""))
    print(f"pvcheck: {len(paths) - failed} of {len(paths)} files open in ParaView")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
