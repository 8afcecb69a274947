"""stitchmesh-render: PNG pictures of stage files, rendered off screen (no display needed).

Faces are coloured by a cell array of the file's VTK view: ``shape`` (default: bottom-top
course-edge counts, so increases and decreases stand out), ``stitch_type``, ``row`` or
``input_face``; edges are drawn thin. Several views (front, side, top) can be rendered side by
side. This is for looking at results and for reports; ParaView is the tool for inspecting them.

``--engine mitsuba`` path-traces a yarn-model file instead (Mitsuba 3, the optional extra
``pip install -e '.[render]'``; docs/RENDERS.md): one view, the same camera keys.

examples:
  stitchmesh-render build/taper/tessellate.h5 -o taper.png
  stitchmesh-render build/hat/tessellate.h5 -o hat.png --color stitch_type --views front,top
  stitchmesh-render build/fig16-rib/yarn-relax.h5 --engine mitsuba --views front --spp 64
"""

from __future__ import annotations

import os
import sys

import numpy as np

from stitchmesh import cli
from stitchmesh.errors import ConfigError
from stitchmesh.formats.atomic import write_bytes
from stitchmesh.catalog import read_checked
from stitchmesh.formats.schema import FLAG_CABLE, PICTURE_COLOURS, SHAPE_NAMES
from stitchmesh.formats.vtk import faces_grid

PROG = "stitchmesh-render"
COLOURS = PICTURE_COLOURS
VIEWS = ("front", "back", "side", "top", "bottom", "iso")
AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1), "-x": (-1, 0, 0), "-y": (0, -1, 0),
        "-z": (0, 0, -1)}
FOCUS = ("all", "top", "bottom", "cable")


FRONT = {"x": (0, 0, 1), "y": (0, 0, 1), "z": (0, -1, 0)}


def view_frame(up: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """view -> (direction from the centre to the camera, camera up) for a scene whose up axis
    is ``up``: y up is seen from +z, z up from -y (as modellers show a z-up model); the side
    view is to the right of the front one, the top view looks down the up axis."""
    u = np.array(AXES[up], dtype=float)
    f = np.array(FRONT[up.lstrip("-")], dtype=float)
    side = np.cross(u, f)
    return {"front": (f, u), "back": (-f, u), "side": (side, u), "top": (u, f),
            "bottom": (-u, f), "iso": (f + 0.6 * u + side, u)}


def _focus(text: str):
    """--focus: a name of FOCUS, or a point x,y,z in scene units."""
    if text in FOCUS:
        return text
    try:
        point = [float(x) for x in text.split(",")]
    except ValueError:
        point = []
    if len(point) != 3 or not all(np.isfinite(point)):
        import argparse

        raise argparse.ArgumentTypeError(f"{text!r}: use one of {', '.join(FOCUS)} or a point "
                                         "x,y,z")
    return point


def focus_point(points: np.ndarray, up: str, focus,
                cable_points: np.ndarray | None = None) -> np.ndarray:
    """The point the camera looks at: the centre of the whole mesh, the point of the mesh
    highest (lowest) along the up axis, for close-ups of a crown or a hem, the centre of
    ``cable_points`` (k, 3), the ends of the cable edges, for a cable panel, or a point
    [x, y, z] given in scene units (a crotch, a strap's base)."""
    if isinstance(focus, list):
        return np.asarray(focus, np.float64)
    if focus == "all":
        return 0.5 * (points.min(axis=0) + points.max(axis=0))
    if focus == "cable":
        if cable_points is None or not len(cable_points):
            raise ValueError("focus cable: the mesh has no cable edges")
        return 0.5 * (cable_points.min(axis=0) + cable_points.max(axis=0))
    height = points @ np.array(AXES[up], dtype=float)
    return points[np.argmax(height) if focus == "top" else np.argmin(height)]
YARN_COLOURS = ("yarn", "yarn_stitch")


def yarn_tubes(sf, per_segment: int = 4, sides: int = 10):
    """The yarns of a yarn-model file as tubes of their radius (pyvista PolyData with the
    yarn view's point arrays)."""
    import pyvista as pv

    from stitchmesh.formats.vtk import yarns_polydata

    lines = pv.wrap(yarns_polydata(sf.yarns, per_segment, sf.mesh.face_stitch_type,
                                   sf.mesh.stitch_type_names))
    return lines.tube(scalars="radius", absolute=True, n_sides=sides, capping=False)


def add_yarns(pl, sf, grid, tubes, colour: str, legend: bool) -> None:
    """Draw yarn tubes (one colour per yarn, or by their face's stitch type) over the faint
    stitch mesh."""
    pl.add_mesh(grid, color="#f4f1ea", opacity=0.35, show_edges=True, edge_color="#bbbbbb",
                line_width=0.3)
    if colour == "yarn":
        pl.add_mesh(tubes, scalars="yarn_id", cmap="tab20", show_scalar_bar=False,
                    smooth_shading=True)
        return
    names = list(sf.mesh.stitch_type_names) + ["cable"]
    rgb = np.vstack([sf.mesh.stitch_type_colours if sf.mesh.stitch_type_colours is not None
                     else np.full((len(names) - 1, 3), 200), [[255, 0, 110]]]).astype(np.uint8)
    st = np.asarray(tubes.point_data["stitch_type"])
    tubes.point_data["stitch_rgb"] = rgb[np.clip(st, 0, len(names) - 1)]
    pl.add_mesh(tubes, scalars="stitch_rgb", rgb=True, smooth_shading=True)
    if legend:
        used = np.unique(st[st >= 0])
        pl.add_legend([[names[k], "#%02x%02x%02x" % tuple(rgb[k])] for k in used],
                      bcolor="#9a9a9a", face="rectangle", size=(0.18, 0.04 * len(used)))


# one colour per face shape: plain stitches pale, increases warm, decreases cool, row ends dark
SHAPE_COLOURS = ("#e8e4da", "#e4572e", "#a81c07", "#2e86ab", "#173f5f", "#444444", "#f3a712")


def render(path: str, output: str, colour: str = "shape", views: list[str] | None = None,
           size: int = 900, up: str = "y", focus: str = "all", zoom: float = 1.0) -> str:
    """Render ``path`` to ``output`` (PNG), one panel per view, the views taken about the
    scene's up axis; focus and zoom make a close-up (of a crown: focus "top"); returns
    ``output``."""
    import pyvista as pv
    import vtk

    vtk.vtkObject.GlobalWarningDisplayOff()   # "bad X server connection": off-screen is intended
    views = views or ["iso"]
    frames = view_frame(up)
    sf = read_checked(path)
    grid = pv.wrap(faces_grid(sf.mesh))
    if colour in YARN_COLOURS:
        if sf.yarns is None:
            raise ConfigError(f"--color {colour} draws yarns; this {sf.kind} file has none",
                              path=path, element="--color", fix="render a yarn-model file")
        tubes = yarn_tubes(sf)
    elif colour not in grid.cell_data:
        raise ConfigError(f"the file has no face array {colour!r}", path=path,
                          element="--color", fix=f"use one of {', '.join(grid.cell_data.keys())}")
    pl = pv.Plotter(off_screen=True, shape=(1, len(views)), window_size=(size * len(views), size),
                    border=False)
    values = np.asarray(grid.cell_data[colour]) if colour in grid.cell_data else None
    for i, view in enumerate(views):
        pl.subplot(0, i)
        if colour in YARN_COLOURS:
            add_yarns(pl, sf, grid, tubes, colour, legend=i == len(views) - 1)
        elif colour == "shape":
            from matplotlib.colors import ListedColormap

            present = [k for k in range(len(SHAPE_NAMES)) if (values == k).any()]
            annotations = {k: SHAPE_NAMES[k] for k in present}
            pl.add_mesh(grid, scalars=colour, cmap=ListedColormap(SHAPE_COLOURS),
                        clim=(-0.5, len(SHAPE_NAMES) - 0.5), show_edges=True,
                        edge_color="#555555", line_width=0.5, annotations=annotations,
                        scalar_bar_args={"title": "face shape (bottom-top)", "n_labels": 0},
                        show_scalar_bar=i == len(views) - 1)
        elif colour == "stitch_type" and "stitch_colour" in grid.cell_data:
            names = list(sf.mesh.stitch_type_names)
            rgb = sf.mesh.stitch_type_colours
            pl.add_mesh(grid, scalars="stitch_colour", rgb=True, show_edges=True,
                        edge_color="#555555", line_width=0.5)
            if i == len(views) - 1:
                used = np.unique(values)
                pl.add_legend([[names[k], "#%02x%02x%02x" % tuple(rgb[k])] for k in used],
                              bcolor="#9a9a9a", face="rectangle", size=(0.18, 0.04 * len(used)))
        elif colour.startswith("stretch_"):
            # ratio to rest on a log scale centred on 1: compressed blue, stretched red
            pl.add_mesh(grid, scalars=colour, cmap="coolwarm", clim=(0.7, 1.0 / 0.7),
                        log_scale=True, show_edges=True, edge_color="#555555", line_width=0.5,
                        show_scalar_bar=i == len(views) - 1,
                        scalar_bar_args={"title": f"{colour} (ratio to rest)"})
        else:
            pl.add_mesh(grid, scalars=colour, cmap="tab20" if colour == "stitch_type" else "viridis",
                        show_edges=True, edge_color="#555555", line_width=0.5,
                        show_scalar_bar=i == len(views) - 1)
        cable = np.flatnonzero(sf.mesh.edge_flags & FLAG_CABLE)
        if cable.size and colour not in YARN_COLOURS:   # cable edges (paper 4.5) over the faces
            lines = np.column_stack([np.full(cable.size, 2), sf.mesh.edges[cable]]).ravel()
            pl.add_mesh(pv.PolyData(sf.mesh.vertices, lines=lines), color="#ff006e", line_width=4)
        pl.add_text(f"{os.path.basename(path)}  {view}", font_size=10)
        place_camera(pl, sf, grid.length, frames[view], up, focus, zoom, path)
    save_screenshot(pl, output)
    return output


def place_camera(pl, sf, length: float, frame, up: str, focus, zoom: float, path: str) -> None:
    """Aim the plotter's camera (its active subplot): along ``frame`` (direction to the camera,
    camera up) at the focus point from 1.6 ``length`` (the mesh's diagonal), or, for focus
    "all", at everything drawn (VTK's ResetCamera); then zoom (render_scene.vtk_camera is the
    same camera for --engine mitsuba)."""
    direction, camera_up = frame
    direction = direction / np.linalg.norm(direction)
    cable_ends = sf.mesh.vertices[sf.mesh.edges[
        np.flatnonzero(sf.mesh.edge_flags & FLAG_CABLE)].ravel()]
    if focus == "cable" and not len(cable_ends):
        raise ConfigError("this mesh has no cable edges to focus on", path=path,
                          element="--focus cable", fix="focus on top, bottom or all")
    centre = focus_point(sf.mesh.vertices, up, focus, cable_ends)
    pl.camera_position = [tuple(centre + direction * length * 1.6), tuple(centre),
                          tuple(camera_up)]
    if focus == "all":
        pl.reset_camera()
    pl.camera.zoom(zoom)


def save_screenshot(pl, output: str) -> None:
    """Write a plotter's picture to ``output`` atomically and close the plotter (a full disk:
    DiskFullError, nothing left behind)."""
    import io

    try:
        buffer = io.BytesIO()
        pl.screenshot(buffer)                  # PNG made in memory, then written with os writes
    finally:
        pl.close()
    write_bytes(output, buffer.getbuffer())


def add_mitsuba_arguments(parser) -> None:
    """--engine and the options only the Mitsuba engine reads."""
    parser.add_argument("--engine", default="vtk", choices=("vtk", "mitsuba"),
                        help="vtk: diagnostic pictures (default); mitsuba: a path-traced yarn "
                             "render (needs pip install -e '.[render]')")
    group = parser.add_argument_group("--engine mitsuba")
    group.add_argument("--resolution", default="800x600",
                       help="picture size WIDTHxHEIGHT in pixels (default 800x600)")
    group.add_argument("--spp", type=int, default=32, help="samples per pixel (default 32)")
    group.add_argument("--seed", type=int, default=0, help="sampler seed (default 0)")
    group.add_argument("--yarn-colour", default="yarn", choices=("yarn", "one"),
                       help="a palette colour per yarn (default) or one colour")
    group.add_argument("--plies", type=int, default=0, choices=(0, 2, 3, 4),
                       help="twisted plies per yarn (default 0: one round yarn)")
    group.add_argument("--twist", type=float, default=0.25,
                       help="ply turns per yarn diameter (default 0.25)")
    group.add_argument("--no-ground", action="store_true", help="no ground plane")
    group.add_argument("--exr", help="also write the linear picture as OpenEXR here")


def render_mitsuba(args, views: list[str], output: str) -> str:
    """--engine mitsuba: check its options and path-trace ``args.file`` to ``output``."""
    from stitchmesh.render_scene import Settings

    try:
        width, height = (int(v) for v in args.resolution.lower().split("x"))
    except ValueError:
        width = height = 0
    checks = (("--views", len(views) == 1, f"{views}", "give one view, e.g. --views front"),
              ("--resolution", 8 <= width <= 8000 and 8 <= height <= 8000,
               repr(args.resolution), "give WIDTHxHEIGHT of 8 to 8000 pixels, e.g. 800x600"),
              ("--spp", 1 <= args.spp <= 65536, str(args.spp), "give 1 to 65536 samples"),
              ("--seed", 0 <= args.seed < 2 ** 31, str(args.seed), "give 0 to 2^31 - 1"),
              ("--twist", 0 < args.twist <= 10, str(args.twist),
               "give ply turns per diameter in (0, 10]"))
    for option, ok, value, fix in checks:
        if not ok:
            raise ConfigError(f"{option} {value} is out of range for --engine mitsuba",
                              element=option, fix=fix)
    from stitchmesh.render_mitsuba import render as path_trace

    settings = Settings(width=width, height=height, spp=args.spp, seed=args.seed, view=views[0],
                        up=args.up, focus=args.focus, zoom=args.zoom, colour=args.yarn_colour,
                        plies=args.plies, twist=args.twist, ground=not args.no_ground)
    return path_trace(args.file, output, settings, args.exr)


def main(argv: list[str] | None = None) -> int:
    parser = cli.make_parser(PROG, __doc__)
    parser.add_argument("file", help="stage file (.h5)")
    parser.add_argument("-o", "--output", help="PNG to write (default: FILE.png)")
    parser.add_argument("--color", default="shape", choices=COLOURS, help="face array to colour by")
    parser.add_argument("--views", default="iso",
                        help=f"comma-separated views from {', '.join(VIEWS)} (default: iso)")
    parser.add_argument("--size", type=int, default=900, help="pixels per panel (default 900)")
    parser.add_argument("--up", default="y", choices=list(AXES),
                        help="the scene's up axis, which the views are taken about (default y)")
    parser.add_argument("--focus", default="all", type=_focus,
                        help="look at the whole mesh, at its highest (top) or lowest point, "
                             "at its cable edges (cable), or at a point x,y,z")
    parser.add_argument("--zoom", type=float, default=1.0,
                        help="magnification, for close-ups with --focus (default 1)")
    add_mitsuba_arguments(parser)
    args = parser.parse_args(argv)
    log = cli.setup_logging(PROG, args.quiet, args.verbose)

    def body() -> int:
        views = [v.strip() for v in args.views.split(",") if v.strip()]
        for v in views:
            if v not in VIEWS:
                raise ConfigError(f"unknown view {v!r}", element="--views",
                                  fix=f"use views from {', '.join(VIEWS)}")
        if not (0.1 <= args.zoom <= 100 and 16 <= args.size <= 8000):
            raise ConfigError(f"zoom {args.zoom} or size {args.size} out of range",
                              element="--zoom / --size", fix="use a zoom from 0.1 to 100 and a "
                              "size from 16 to 8000 pixels")
        out = args.output or os.path.splitext(args.file)[0] + ".png"
        if args.engine == "mitsuba":
            log.info("wrote %s", render_mitsuba(args, views, out))
            return 0
        log.info("wrote %s", render(args.file, out, args.color, views, args.size, args.up,
                                    args.focus, args.zoom))
        return 0

    return cli.run(PROG, body)


if __name__ == "__main__":
    sys.exit(main())
