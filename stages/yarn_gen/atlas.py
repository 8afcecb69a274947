"""Every stitch type's yarn on its own face: the atlas picture (``make pictures``) and the
per-type checks of the tests use these one-face stitch meshes.

examples:
  python -m stitchmesh.stages.yarn_gen.atlas -o build/pictures/stitch-atlas.png
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from stitchmesh.formats.mesh import KnitMesh
from stitchmesh.formats.schema import EDGE_COURSE, EDGE_WALE
from stitchmesh.numerics.topology import build_edges
from stitchmesh.stages.yarn_gen.models import reference_polygon

FACE_SIZE = (12.0, 10.0)      # width and height of an atlas face, in yarn radii
TWISTED = ("k_1", "k_-1", "p_1", "y_1", "y_-1", "k_1y", "d12k_-1")


def single_face_mesh(name: str, bottom: int, top: int, size=FACE_SIZE, origin=(0.0, 0.0)) -> KnitMesh:
    """A stitch mesh of one face of shape (bottom, top) and stitch type ``name``: its reference
    polygon scaled to ``size`` (width, height) at ``origin``, in the z = 0 plane, front +z."""
    poly = reference_polygon(bottom, top) * np.asarray(size, dtype=float) + np.asarray(origin)
    k = len(poly)
    V = np.column_stack([poly, np.zeros(k)])
    offsets = np.array([0, k], np.int64)
    corners = np.arange(k, dtype=np.int64)
    topo = build_edges(offsets, corners, k)
    label = np.full(len(topo.edges), EDGE_COURSE, np.int8)
    label[topo.face_edges[[bottom, k - 1]]] = EDGE_WALE
    return KnitMesh(V, offsets, corners, topo.edges, topo.edge_faces, topo.face_edges, label,
                    np.zeros(len(topo.edges), np.uint8), np.zeros(1, np.int32),
                    np.array([bottom], np.int32), face_stitch_type=np.zeros(1, np.int16),
                    stitch_type_names=[name], face_parent=np.zeros(1, np.int64),
                    vertex_parent_face=np.zeros(k, np.int64),
                    vertex_parent_offsets=np.arange(k + 1, dtype=np.int64) * k,
                    vertex_parent_weights=np.eye(k).ravel())


def atlas_entries(catalog) -> list[tuple[str, int, int]]:
    """(type, bottom, top) of every face type of the catalog and the twisted variants shown."""
    out = []
    for name in catalog.names():
        st = catalog.get(name)
        out += [(name, b, t) for b, t in st.shapes if st.kind == "face"]
    for name in TWISTED:
        st = catalog.find(name)
        if st is not None:
            out += [(name, b, t) for b, t in st.shapes]
    return out


def render_atlas(output: str, catalog, columns: int = 8, panel: int = 260) -> str:
    """A PNG of every stitch type's yarn model on its own face (yarns as tubes of radius 1,
    one colour per yarn piece), labelled with the type and shape; returns ``output``."""
    import pyvista as pv
    import vtk

    from stitchmesh.formats.vtk import yarns_polydata
    from stitchmesh.render import save_screenshot
    from stitchmesh.stages.yarn_gen.kernel import face_models, generate

    vtk.vtkObject.GlobalWarningDisplayOff()
    entries = atlas_entries(catalog)
    rows = (len(entries) + columns - 1) // columns
    pl = pv.Plotter(off_screen=True, window_size=(columns * panel, rows * panel), border=False)
    pl.set_background("white")
    labels, where = [], []
    step = np.array([FACE_SIZE[0] * 1.5, -FACE_SIZE[1] * 1.6])
    for i, (name, b, t) in enumerate(entries):
        origin = np.array([i % columns, i // columns]) * step
        mesh = single_face_mesh(name, b, t, origin=origin)
        models, face_model = face_models(mesh, catalog)
        yarns = generate(mesh, models, face_model, 1.0)
        lines = pv.wrap(yarns_polydata(yarns, 6))
        pl.add_mesh(lines.tube(radius=1.0, n_sides=10), scalars="yarn_id", cmap="tab10",
                    show_scalar_bar=False, smooth_shading=True)
        face = pv.PolyData(mesh.vertices - [0, 0, 2.5], faces=np.r_[len(mesh.vertices),
                                                                    np.arange(len(mesh.vertices))])
        pl.add_mesh(face, color="#ece8df", show_edges=True, edge_color="#888888", line_width=2)
        labels.append(f"{name} {b}-{t}")
        where.append([origin[0] + FACE_SIZE[0] / 2, origin[1] - 2.2, 3.0])
    pl.add_point_labels(np.array(where), labels, font_size=14, point_size=1, shape=None,
                        show_points=False, always_visible=True, text_color="black")
    pl.view_xy()
    pl.reset_camera(bounds=None)
    pl.camera.zoom(1.25)
    save_screenshot(pl, output)
    return output


def main(argv: list[str] | None = None) -> int:
    from stitchmesh import cli
    from stitchmesh.catalog import load_catalog

    parser = argparse.ArgumentParser(prog="stitchmesh-yarn-atlas", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-o", "--output", required=True, help="PNG to write")
    parser.add_argument("--stitch-types", action="append", default=[], metavar="FOLDER",
                        help="extra stitch-type folders")
    args = parser.parse_args(argv)
    log = cli.setup_logging("stitchmesh-yarn-atlas", False, False)

    def body() -> int:
        log.info("wrote %s", render_atlas(args.output, load_catalog(args.stitch_types)))
        return 0

    return cli.run("stitchmesh-yarn-atlas", body)


if __name__ == "__main__":
    sys.exit(main())
