"""Where the knitting starts: the remesh seeds as source vertices of the time function.

A seed is { lowest = AXIS } (the border loop of each piece lowest along AXIS, "-y" for the
highest; a closed piece starts at its lowest vertex, or at the centre of its lowest flat cap),
{ point = [x, y, z] } (the border loop nearest the point, or on a closed piece the nearest
vertex) or { vertices = [i, ...] } (input vertex ids: a seed point, or a path). With
``extent = "side"`` a lowest or point seed takes one side of the border loop (the run between
corners where the border turns by more than ``corner_angle``), as a knitter casts a flat
piece on along its bottom edge; ``extent = "loop"`` (the default) takes the whole loop.

Every seed may carry a ``time`` (scene units of length, default 0): the value of the time
function on it. The time function is then the least over the seeds of time + geodesic distance
(autoknit's sources with values), so a sweater knitted up from the hem and from both cuffs
seeds the cuffs at the hem-to-underarm distance less the cuff-to-underarm one: the sleeves'
rows run round the arms and meet the body's at the underarms, where the rows merge.
"""

from __future__ import annotations

import numpy as np

from stitchmesh.errors import ConfigError
from stitchmesh.numerics.border_sides import loop_corners, split_at_corners
from stitchmesh.stagespec import check_point, expect, is_index, unknown_keys

AXES = {"x": 0, "y": 1, "z": 2}
SEED_KEYS = {"lowest", "point", "vertices", "per_piece", "extent", "time"}
MAX_TIME = 1e6       # scene units: a seed time past this is a typing error
EXTENTS = ("loop", "side")
FAR = 0.1           # a seed point farther from the mesh than this times its diagonal names nothing
FLAT_CAP = 1e-3     # vertices this close (times the diagonal) to a closed piece's lowest: its cap


def check_seeds(seeds, key: str, path: str) -> None:
    """The seeds parameter: a non-empty list of seed tables, each with exactly one of lowest,
    point or vertices."""
    expect(seeds, list, key, path, "a list of seed tables")
    if not seeds:
        raise ConfigError("at least one seed is needed", path=path, element=f"key {key}",
                          fix="write seeds = [{ lowest = \"y\" }]")
    for i, seed in enumerate(seeds):
        k = f"{key}[{i}]"
        expect(seed, dict, k, path, "a table such as { lowest = \"y\" }")
        unknown_keys(seed, SEED_KEYS, k + ".", path)
        kinds = [name for name in ("lowest", "point", "vertices") if name in seed]
        if len(kinds) != 1:
            raise ConfigError("a seed needs exactly one of lowest, point or vertices",
                              path=path, element=f"key {k}", fix="write e.g. { lowest = \"y\" }")
        if "lowest" in seed and seed["lowest"].lstrip("-") not in AXES:
            raise ConfigError("lowest must be one of x, y, z, -x, -y, -z", path=path,
                              element=f"key {k}.lowest", fix="write lowest = \"y\"")
        if "point" in seed:
            check_point(seed["point"], f"{k}.point", path)
        if "vertices" in seed:
            vs = expect(seed["vertices"], list, f"{k}.vertices", path, "a list of vertex ids")
            if not vs or not all(is_index(v) for v in vs):
                raise ConfigError("vertices must list non-negative vertex ids", path=path,
                                  element=f"key {k}.vertices", fix="write vertices = [0]")
        if "per_piece" in seed:
            expect(seed["per_piece"], bool, f"{k}.per_piece", path, "true or false")
        if "time" in seed:
            value = seed["time"]
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not 0.0 <= value <= MAX_TIME:
                raise ConfigError(f"time must be a number from 0 to {MAX_TIME:g} (scene units), "
                                  f"not {value!r}", path=path, element=f"key {k}.time",
                                  fix="write e.g. time = 0.25: the time function's value on "
                                      "the seed, a length along the rows' direction")
        if "extent" in seed:
            if "vertices" in seed:
                raise ConfigError("extent applies to lowest and point seeds, not vertices",
                                  path=path, element=f"key {k}.extent",
                                  fix="leave extent out, or seed with lowest or point")
            if seed["extent"] not in EXTENTS:
                raise ConfigError(f"extent must be \"loop\" or \"side\", not {seed['extent']!r}",
                                  path=path, element=f"key {k}.extent",
                                  fix="write extent = \"side\" (one side of the border) or "
                                      "\"loop\" (the whole border loop)")


def border_candidates(loops: list[np.ndarray], loop_piece: np.ndarray, V: np.ndarray,
                      extent: str, corner_angle: float) -> tuple[list[np.ndarray], np.ndarray]:
    """(the seedable border pieces: vertex ids (k,) of each whole loop, or (k+1,) of each side,
    the piece of each (m,)). loops: border loops (vertex ids); loop_piece: (L,) their pieces;
    V: (n, 3) vertices."""
    if extent == "loop":
        return loops, loop_piece
    pieces, owner = [], []
    for loop, c in zip(loops, loop_piece):
        sides = split_at_corners(loop, np.arange(len(loop)), loop_corners(V[loop], corner_angle))
        pieces += [vs for vs, _ in sides]
        owner += [c] * len(sides)
    return pieces, np.asarray(owner, np.int64)


def flat_cap_centre(V: np.ndarray, ids: np.ndarray, ax: int, sign: float
                    ) -> tuple[int, int]:
    """(the vertex to start a closed piece from, the vertices of its lowest flat cap): of the
    piece's vertices ``ids`` within FLAT_CAP x the diagonal of the lowest along axis ``ax``
    (sign -1: the highest), the one nearest their centroid. A cap's rim vertex would start the
    rows off-centre, so that they run diagonally round the piece; its centre starts them as
    rings. A piece whose lowest point is a single vertex (an egg's tip) starts there."""
    height = sign * V[ids, ax]
    diagonal = float(np.linalg.norm(np.ptp(V[ids], axis=0)))
    cap = ids[height <= height.min() + FLAT_CAP * diagonal]
    centre = V[cap].mean(axis=0)
    return int(cap[np.argmin(np.linalg.norm(V[cap] - centre, axis=1))]), len(cap)


def source_vertices(seeds: list[dict], V: np.ndarray, loops: list[np.ndarray],
                    piece: np.ndarray, loop_piece: np.ndarray, n_input: int,
                    config_path: str | None, key: str = "remesh.seeds", frame=None,
                    corner_angle: float = 50.0
                    ) -> tuple[np.ndarray, list[str], list[tuple[np.ndarray, float]]]:
    """(source vertex ids, a note per seed, the sources of each seed with its time in the
    frame's units: (ids (k,), time) per seed). V: (n, 3) vertices (the input's first n_input),
    in the unit frame ``frame`` (kernel.Frame: seed points are taken into it, and lengths and
    points in messages out of it) or, without one, in scene units; loops: border loops
    (vertex ids); piece: (n,) connected piece of each vertex; loop_piece: the piece of each
    loop; corner_angle: degrees of turn that end a border side (extent = "side")."""
    chosen: list[np.ndarray] = []
    notes = []
    groups: list[tuple[np.ndarray, float]] = []
    scale = 1.0 if frame is None else frame.scale
    diagonal = float(np.linalg.norm(np.ptp(V, axis=0)))
    for i, seed in enumerate(seeds):
        k = f"{key}[{i}]"
        first = len(chosen)
        _choose_seed(seed, i, k, V, loops, piece, loop_piece, n_input, config_path, frame,
                     corner_angle, scale, diagonal, chosen, notes)
        groups.append((np.unique(np.concatenate(chosen[first:])),
                       float(seed.get("time", 0.0)) / scale))
    return np.unique(np.concatenate(chosen)), notes, groups


def _choose_seed(seed: dict, i: int, k: str, V: np.ndarray, loops: list[np.ndarray],
                 piece: np.ndarray, loop_piece: np.ndarray, n_input: int,
                 config_path: str | None, frame, corner_angle: float, scale: float,
                 diagonal: float, chosen: list[np.ndarray], notes: list[str]) -> None:
    """Append seed i's source vertices (one array, or one per piece) to ``chosen`` and its
    line to ``notes`` (see source_vertices)."""
    if "vertices" in seed:
        ids = np.asarray(seed["vertices"], np.int64)
        if (ids >= n_input).any():
            bad = int(ids[ids >= n_input][0])
            raise ConfigError(f"vertex {bad} does not exist (the mesh has {n_input})",
                              path=config_path, element=f"key {k}.vertices",
                              fix="use vertex ids of the (0-based) input mesh")
        chosen.append(ids)
        notes.append(f"seed {i}: {len(ids)} vertices from {int(ids[0])}")
        return
    extent = seed.get("extent", "loop")
    borders, border_piece = border_candidates(loops, loop_piece, V, extent, corner_angle)
    what = "border loop" if extent == "loop" else "border side"
    if "point" in seed:
        p = np.asarray(seed["point"], np.float64)
        q = p if frame is None else frame.to_unit(p)
        dist = np.linalg.norm(V - q, axis=1)
        nearest = int(np.argmin(dist))
        if not dist[nearest] <= FAR * diagonal:        # (a point past the float range: inf)
            at = V[nearest] if frame is None else frame.to_scene(V[nearest])
            raise ConfigError(
                f"seed point {p.tolist()} lies {scale * dist[nearest]:.4g} from the mesh "
                f"(its diagonal is {scale * diagonal:.4g}): it names no border and no "
                "vertex", path=config_path, element=f"key {k}.point",
                fix=f"give a point on or near the surface, e.g. vertex {nearest} at "
                    f"{np.round(at, 6).tolist()}")
        own = [j for j in range(len(borders)) if border_piece[j] == piece[nearest]]
        if own:
            d = [float(np.linalg.norm(V[borders[j]] - q, axis=1).min()) for j in own]
            j = own[int(np.argmin(d))]
            chosen.append(borders[j])
            notes.append(f"seed {i}: the {what} of {len(borders[j])} vertices nearest "
                         f"{p.tolist()}")
        else:
            chosen.append(np.array([nearest]))
            notes.append(f"seed {i}: vertex {nearest} nearest {p.tolist()} (a closed piece)")
        return
    axis = seed["lowest"]
    sign = -1.0 if axis.startswith("-") else 1.0
    ax = AXES[axis.lstrip("-")]
    pieces = np.unique(piece) if seed.get("per_piece", True) else [None]
    for c in pieces:
        own = [j for j in range(len(borders)) if c is None or border_piece[j] == c]
        if own:
            score = [sign * V[borders[j], ax].mean() for j in own]
            j = own[int(np.argmin(score))]
            chosen.append(borders[j])
            notes.append(f"seed {i}: the lowest {what} along {axis} "
                         f"({len(borders[j])} vertices)")
        else:
            ids = np.arange(len(V)) if c is None else np.flatnonzero(piece == c)
            v, cap = flat_cap_centre(V, ids, ax, sign)
            chosen.append(np.array([v]))
            notes.append(f"seed {i}: vertex {v}, the lowest along {axis} of a closed piece"
                         + (f" (the centre of its flat cap of {cap} vertices)"
                            if cap > 1 else ""))
