"""Where the knitting starts: the remesh seeds as source vertices of the time function.

A seed is { lowest = AXIS } (the border loop of each piece lowest along AXIS, "-y" for the
highest; a closed piece starts at its lowest vertex), { point = [x, y, z] } (the border loop
nearest the point, or on a closed piece the nearest vertex) or { vertices = [i, ...] } (input
vertex ids: a seed point, or a path).
"""

from __future__ import annotations

import numpy as np

from stitchmesh.errors import ConfigError
from stitchmesh.stagespec import check_point, expect, is_index, unknown_keys

AXES = {"x": 0, "y": 1, "z": 2}
SEED_KEYS = {"lowest", "point", "vertices", "per_piece"}
FAR = 0.1           # a seed point farther from the mesh than this times its diagonal names nothing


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


def source_vertices(seeds: list[dict], V: np.ndarray, loops: list[np.ndarray],
                    piece: np.ndarray, loop_piece: np.ndarray, n_input: int,
                    config_path: str | None, key: str = "remesh.seeds", frame=None
                    ) -> tuple[np.ndarray, list[str]]:
    """(source vertex ids, a note per seed). V: (n, 3) vertices (the input's first n_input),
    in the unit frame ``frame`` (kernel.Frame: seed points are taken into it, and lengths and
    points in messages out of it) or, without one, in scene units; loops: border loops
    (vertex ids); piece: (n,) connected piece of each vertex; loop_piece: the piece of each
    loop."""
    chosen: list[np.ndarray] = []
    notes = []
    scale = 1.0 if frame is None else frame.scale
    diagonal = float(np.linalg.norm(np.ptp(V, axis=0)))
    for i, seed in enumerate(seeds):
        k = f"{key}[{i}]"
        if "vertices" in seed:
            ids = np.asarray(seed["vertices"], np.int64)
            if (ids >= n_input).any():
                bad = int(ids[ids >= n_input][0])
                raise ConfigError(f"vertex {bad} does not exist (the mesh has {n_input})",
                                  path=config_path, element=f"key {k}.vertices",
                                  fix="use vertex ids of the (0-based) input mesh")
            chosen.append(ids)
            notes.append(f"seed {i}: {len(ids)} vertices from {int(ids[0])}")
            continue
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
            own = [j for j in range(len(loops)) if loop_piece[j] == piece[nearest]]
            if own:
                d = [float(np.linalg.norm(V[loops[j]] - q, axis=1).min()) for j in own]
                j = own[int(np.argmin(d))]
                chosen.append(loops[j])
                notes.append(f"seed {i}: the border loop of {len(loops[j])} vertices nearest "
                             f"{p.tolist()}")
            else:
                chosen.append(np.array([nearest]))
                notes.append(f"seed {i}: vertex {nearest} nearest {p.tolist()} (a closed piece)")
            continue
        axis = seed["lowest"]
        sign = -1.0 if axis.startswith("-") else 1.0
        ax = AXES[axis.lstrip("-")]
        pieces = np.unique(piece) if seed.get("per_piece", True) else [None]
        for c in pieces:
            own = [j for j in range(len(loops)) if c is None or loop_piece[j] == c]
            if own:
                score = [sign * V[loops[j], ax].mean() for j in own]
                j = own[int(np.argmin(score))]
                chosen.append(loops[j])
                notes.append(f"seed {i}: the lowest border loop along {axis} "
                             f"({len(loops[j])} vertices)")
            else:
                ids = np.flatnonzero(piece == c)
                v = int(ids[np.argmin(sign * V[ids, ax])])
                chosen.append(np.array([v]))
                notes.append(f"seed {i}: vertex {v}, the lowest along {axis} of a closed piece")
    return np.unique(np.concatenate(chosen)), notes
