"""The Mitsuba scene of a yarn-model file (stitchmesh-render --engine mitsuba): yarn curves
converted exactly to B-splines, optional twisted plies, the camera of the VTK pictures, a
studio light and a ground. Mitsuba itself is not imported here (plain dicts and text files)."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from stitchmesh.numerics import splines

# yarn colours (sRGB 0-255), one per yarn in turn; ONE_COLOUR for colour "one"
PALETTE = ((196, 70, 52), (232, 180, 70), (60, 110, 160), (110, 150, 90), (160, 90, 140),
           (220, 140, 100), (80, 160, 170), (200, 200, 190))
ONE_COLOUR = (205, 190, 170)
GROUND_COLOUR = (150, 150, 155)
VTK_VIEW_ANGLE = 30.0          # degrees, vertical: VTK's (and pyvista's) default camera
MIN_PLY_SAMPLES_PER_TURN = 12   # samples of a ply's helix per turn about the centre line


@dataclass
class Settings:
    """What a render asks for: image size (pixels), samples per pixel, seed, camera (view,
    up, focus, zoom as stitchmesh-render's VTK pictures take them), yarn colours ("yarn":
    PALETTE per yarn, "one": ONE_COLOUR), plies (0: one round yarn; 2-4 twisted plies) and
    twist (turns per yarn diameter), ground (a plane under the yarns, with shadows) and the
    path tracer's depth."""

    width: int = 800
    height: int = 600
    spp: int = 32
    seed: int = 0
    view: str = "iso"
    up: str = "y"
    focus: object = "all"
    zoom: float = 1.0
    colour: str = "yarn"
    plies: int = 0
    twist: float = 0.25
    ground: bool = True
    max_depth: int = 6


def linear_rgb(srgb) -> list[float]:
    """sRGB 0-255 -> linear RGB 0-1 (what Mitsuba's reflectances take)."""
    c = np.asarray(srgb, np.float64) / 255.0
    return list(np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4))


def yarn_segments(points: np.ndarray, radius: np.ndarray, closed: bool) -> np.ndarray:
    """(m, 4, 4) B-spline control points (x, y, z, radius) of one yarn, 4 per Catmull-Rom
    segment: the exact curve (splines.bspline_segments) and the radius linear between control
    points as the VTK tubes take it. points: (n, 3); radius: (n,) in scene units."""
    xyz = splines.bspline_segments(points, closed)
    r = splines.linear_bspline_segments(radius, closed)
    return np.concatenate([xyz, r[:, :, None]], axis=2)


def ply_radius(r: float | np.ndarray, plies: int):
    """Radius of each of ``plies`` round plies packed in a yarn of radius r, touching their
    neighbours and the yarn's outline: r_ply = r s / (1 + s), s = sin(pi / plies) (2 plies:
    r / 2, 3: 0.464 r, 4: 0.414 r); their centres lie r - r_ply from the centre line."""
    s = np.sin(np.pi / plies)
    return r * s / (1 + s)


def _transport_frame(t: np.ndarray, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """(normal, binormal), both (S, 3), along unit tangents t (S, 3) by parallel transport
    (rotation minimising); for a closed curve the twist the transport leaves at the seam is
    spread evenly along it, so the frame closes."""
    seed = np.eye(3)[np.argmin(np.abs(t[0]))]
    n = [np.cross(t[0], np.cross(seed, t[0]))]
    n[0] /= np.linalg.norm(n[0])
    for k in range(1, len(t)):
        v = n[-1] - (n[-1] @ t[k]) * t[k]
        n.append(v / np.linalg.norm(v))
    n = np.array(n)
    b = np.cross(t, n)
    if closed:
        end = n[-1] - (n[-1] @ t[0]) * t[0]
        gap = np.arctan2(end @ b[0], end @ n[0])
        a = -gap * np.arange(len(t)) / len(t)
        n, b = (np.cos(a)[:, None] * n + np.sin(a)[:, None] * b,
                -np.sin(a)[:, None] * n + np.cos(a)[:, None] * b)
    return n, b


def ply_curves(points: np.ndarray, radius: np.ndarray, closed: bool, plies: int,
               twist: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Catmull-Rom control points (k, 3) and radii (k,) of ``plies`` plies twisted about one
    yarn's centre line at ``twist`` turns per yarn diameter (2 r of the median radius): the
    centre line sampled densely enough for MIN_PLY_SAMPLES_PER_TURN samples per turn, ply j
    at angle 2 pi (s twist / (2 r) + j / plies) in a parallel-transport frame, s the arc
    length. A closed yarn takes a whole number of turns. The plies are resampled, not exact:
    their control points lie on the helix, the curve between them within Catmull-Rom's
    interpolation error of it."""
    r_med = float(np.median(radius))
    seg_len = np.linalg.norm(np.diff(points, axis=0), axis=1)
    turns_per_seg = float(np.median(seg_len)) * twist / (2 * r_med) if len(seg_len) else 0.0
    per = max(4, int(np.ceil(MIN_PLY_SAMPLES_PER_TURN * turns_per_seg)))
    c, par = splines.sample(points, closed, per)
    tan = splines.tangent(points, closed, par)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])
    turns = s * twist / (2 * r_med)
    if closed:
        total = s[-1] + np.linalg.norm(c[0] - c[-1])
        turns = s / total * max(1, round(total * twist / (2 * r_med)))
    n, b = _transport_frame(tan, closed)
    n_pts = len(radius)
    i = np.floor(par).astype(np.int64)
    f = par - i
    r = (1 - f) * radius[i % n_pts] + f * radius[(i + 1) % n_pts]
    rp = ply_radius(r, plies)
    out = []
    for j in range(plies):
        a = 2 * np.pi * (turns + j / plies)
        q = c + ((r - rp) * np.cos(a))[:, None] * n + ((r - rp) * np.sin(a))[:, None] * b
        if not closed:                        # phantom end points: the ends stay where they are
            q = np.vstack([2 * q[0] - q[1], q, 2 * q[-1] - q[-2]])
            rq = np.concatenate([[rp[0]], rp, [rp[-1]]])
        else:
            rq = rp
        out.append((q, rq))
    return out


def yarn_pieces(yarns, settings: Settings, shift: np.ndarray) -> list[np.ndarray]:
    """Per yarn, its (m, 4, 4) B-spline control points (x, y, z, radius) with ``shift`` (3,)
    subtracted from the positions: the yarn itself, or its plies (concatenated)."""
    off = yarns.yarn_offsets
    pieces = []
    for y in range(yarns.n_yarns):
        p = yarns.point_position[off[y]:off[y + 1]] - shift
        r = yarns.point_radius[off[y]:off[y + 1]]
        closed = bool(yarns.yarn_closed[y])
        if settings.plies:
            parts = [yarn_segments(q, rq, closed)
                     for q, rq in ply_curves(p, r, closed, settings.plies, settings.twist)]
            pieces.append(np.concatenate(parts))
        else:
            pieces.append(yarn_segments(p, r, closed))
    return pieces


def write_curves(path: str, segments: np.ndarray) -> None:
    """Mitsuba's bsplinecurve text file: a line "x y z radius" per control point, a blank line
    between curves, one curve of 4 control points per segment. segments: (m, 4, 4)."""
    template = "%.9g %.9g %.9g %.9g\n" * 4 + "\n"
    rows = np.asarray(segments, np.float64).reshape(-1, 16)
    with open(path, "w") as f:
        f.write("".join(template % tuple(row) for row in rows))


@dataclass
class Camera:
    """A perspective camera: origin, target, up (3,) in scene units and fov, the vertical
    field of view in degrees."""

    origin: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov: float


def vtk_camera(bounds: np.ndarray, centre: np.ndarray, direction: np.ndarray, up: np.ndarray,
               reset: bool, zoom: float, aspect: float, mesh_length: float) -> Camera:
    """The camera stitchmesh-render's VTK picture takes: from ``centre`` along ``direction``
    at 1.6 mesh lengths (the mesh's bounding-box diagonal), or, with ``reset`` (focus
    "all"), VTK's ResetCamera on ``bounds`` (2, 3): aimed at their centre from where their
    bounding sphere fills the view angle (narrowed as VTK does for a portrait picture);
    then VTK's Zoom: the 30 degree view angle divided by ``zoom``. aspect: width / height."""
    d = np.asarray(direction, np.float64) / np.linalg.norm(direction)
    if reset:
        centre = 0.5 * (bounds[0] + bounds[1])
        radius = 0.5 * float(np.linalg.norm(bounds[1] - bounds[0])) or 1.0
        angle = np.radians(VTK_VIEW_ANGLE)
        if aspect < 1:
            angle = 2 * np.arctan(np.tan(angle / 2) * aspect)
        distance = radius / np.sin(angle / 2)
    else:
        distance = 1.6 * mesh_length
    return Camera(np.asarray(centre) + d * distance, np.asarray(centre, np.float64),
                  np.asarray(up, np.float64), VTK_VIEW_ANGLE / zoom)


def yarn_bounds(sf) -> np.ndarray:
    """(2, 3) bounds of what the VTK yarn picture draws: the stitch mesh's vertices and the
    yarn curves (4 samples per segment) grown by the largest radius."""
    pts = [sf.mesh.vertices]
    off = sf.yarns.yarn_offsets
    for y in range(sf.yarns.n_yarns):
        p, _ = splines.sample(sf.yarns.point_position[off[y]:off[y + 1]],
                              bool(sf.yarns.yarn_closed[y]), 4)
        pts.append(p)
    allp = np.vstack(pts)
    r = float(sf.yarns.point_radius.max()) if len(sf.yarns.point_radius) else 0.0
    return np.stack([allp.min(axis=0) - r, allp.max(axis=0) + r])


def camera_for(sf, settings: Settings) -> Camera:
    """The camera of ``stitchmesh-render`` (VTK) for this file with the settings' view, up,
    focus and zoom (render.view_frame, render.focus_point)."""
    from stitchmesh.formats.schema import FLAG_CABLE
    from stitchmesh.render import focus_point, view_frame

    direction, up = view_frame(settings.up)[settings.view]
    mesh = sf.mesh
    cable = mesh.vertices[mesh.edges[np.flatnonzero(mesh.edge_flags & FLAG_CABLE)].ravel()]
    centre = focus_point(mesh.vertices, settings.up, settings.focus, cable)
    length = float(np.linalg.norm(mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)))
    return vtk_camera(yarn_bounds(sf), centre, direction, up, settings.focus == "all",
                      settings.zoom, settings.width / settings.height, length)


def curve_files(folder: str, pieces: list[np.ndarray], settings: Settings) -> list[tuple]:
    """Write the yarns' curves to ``folder``, one file per colour (Mitsuba aggregates the
    curves of one shape): [(path, linear rgb), ...]."""
    colours = [ONE_COLOUR] if settings.colour == "one" else list(PALETTE)
    out = []
    for k, rgb in enumerate(colours):
        mine = [p for y, p in enumerate(pieces) if y % len(colours) == k]
        if not mine:
            continue
        path = os.path.join(folder, f"yarns-{k}.txt")
        write_curves(path, np.concatenate(mine))
        out.append((path, linear_rgb(rgb)))
    return out
