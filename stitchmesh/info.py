"""stitchmesh-info: validate a stage file and print a summary (counts, rows, face shapes,
stitch-type histogram, schema version, provenance). Exits 2 if the file breaks the schema."""

from __future__ import annotations

import json
import sys
from collections import Counter

import numpy as np

from stitchmesh import cli
from stitchmesh.catalog import read_checked
from stitchmesh.formats.hdf5 import StageFile
from stitchmesh.formats.mesh import KnitMesh

PROG = "stitchmesh-info"


def mesh_summary(m: KnitMesh) -> dict:
    sizes = m.face_sizes()
    rows = np.bincount(m.face_row) if m.n_faces else np.zeros(0, int)
    shapes = Counter(f"{b}-{t}" for b, t in zip(m.face_bottom_count.tolist(), m.face_top_count().tolist()))
    out = {
        "vertices": m.n_vertices, "faces": m.n_faces, "edges": m.n_edges,
        "border_edges": int(np.count_nonzero(m.edge_faces[:, 1] < 0)),
        "wale_edges": m.n_wale(), "course_edges": m.n_course(),
        "mismatched_edges": int(len(m.mismatched_edges())),
        "rows": m.n_rows(),
        "faces_per_row": {"min": int(rows.min()), "max": int(rows.max())} if rows.size else {},
        "polygon_sizes": {str(k): int(v) for k, v in sorted(Counter(sizes.tolist()).items())},
        "bottom-top_course_edges": dict(sorted(shapes.items())),
    }
    if m.is_stitch_mesh:
        hist = Counter(m.face_stitch_type.tolist())
        out["stitch_types"] = {m.stitch_type_names[k]: int(v) for k, v in sorted(hist.items())}
    return out


def summary(sf: StageFile) -> dict:
    attrs = dict(sf.attrs)
    attrs["stage_parameters"] = sf.stage_parameters
    out = {"file": attrs, "mesh": mesh_summary(sf.mesh)}
    if sf.input_mesh is not None:
        out["input_mesh"] = mesh_summary(sf.input_mesh)
    if sf.yarns is not None:
        out["yarns"] = {"yarns": sf.yarns.n_yarns, "control_points": sf.yarns.n_points,
                        "closed": int(sf.yarns.yarn_closed.sum())}
    return out


def _print(d: dict, indent: int = 0) -> None:
    pad = "  " * indent
    for k, v in d.items():
        if isinstance(v, dict) and v and k != "stage_parameters":
            print(f"{pad}{k}:")
            _print(v, indent + 1)
        else:
            print(f"{pad}{k}: {json.dumps(v) if isinstance(v, (dict, list)) else v}")


def main(argv: list[str] | None = None) -> int:
    parser = cli.make_parser(PROG, __doc__)
    parser.add_argument("file", help="a stage file (.h5)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")
    args = parser.parse_args(argv)

    def body() -> int:
        s = summary(read_checked(args.file))
        if args.json:
            print(json.dumps(s, indent=2))
        else:
            _print(s)
        return 0

    return cli.run(PROG, body)


if __name__ == "__main__":
    sys.exit(main())
