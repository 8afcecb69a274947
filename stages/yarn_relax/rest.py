"""Rest lengths of the yarn's length springs from the knitter's loop length (yarn-relax).

Pure arrays in and out. A segment is numbered by the control point that starts it (as in
numerics/yarn_energy.py topology()) and belongs to that point's yarn loop; a loop's length is
the summed length of its segments (the control polygon's length, the length the springs hold).
"""

from __future__ import annotations

import numpy as np

from stitchmesh.errors import ConfigError

# the scale loop_length may put on the generated lengths (as rest_scale's declared range)
SCALE_RANGE = (0.1, 2.0)
MM_PER_UNIT = {"m": 1000.0, "cm": 10.0, "mm": 1.0, "in": 25.4}    # "unitless": no conversion


def length_text(length: float, units: str) -> str:
    """A length in scene units as text in mm (``19.96 mm``), or in scene units when the
    scene is unitless."""
    if units in MM_PER_UNIT:
        return f"{length * MM_PER_UNIT[units]:.4g} mm"
    return f"{length:.4g} scene units"


def segment_lengths(segments: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(S,) length of each segment; segments: (S, 2) point indices, points: (P, 3)."""
    return np.linalg.norm(points[segments[:, 1]] - points[segments[:, 0]], axis=1)


def loop_lengths(segments: np.ndarray, points: np.ndarray, point_loop: np.ndarray
                 ) -> np.ndarray:
    """(L,) length of every yarn loop that starts a segment, in the units of ``points``
    (P, 3); segments: (S, 2) point indices; point_loop: (P,) yarn-loop id of each point
    (loops without a segment are left out, as are points with a negative id)."""
    loop = np.asarray(point_loop, np.int64)[segments[:, 0]]
    keep = loop >= 0
    ids, inverse = np.unique(loop[keep], return_inverse=True)
    return np.bincount(inverse, weights=segment_lengths(segments, points)[keep],
                       minlength=len(ids))


def median_loop_length(segments: np.ndarray, points: np.ndarray, point_loop: np.ndarray
                       ) -> float:
    """The median of loop_lengths (same units as ``points``); 0 for no loops."""
    lengths = loop_lengths(segments, points, point_loop)
    return float(np.median(lengths)) if len(lengths) else 0.0


def rest_scale_per_segment(segments: np.ndarray, rest_points: np.ndarray,
                           point_loop: np.ndarray, radius: float, loop_length: float,
                           rest_scale: float) -> np.ndarray:
    """(S,) factor on each segment's generated length that gives its rest length.

    segments: (S, 2) point indices (topology().segments); rest_points: (P, 3) the generated
    control points in yarn radii; point_loop: (P,) yarn-loop ids; radius: the yarn radius in
    scene units (so a length in radii times radius is in scene units); loop_length: the
    wanted rest length of a loop in scene units, 0 to keep the generated lengths, in which
    case every segment gets ``rest_scale`` (dimensionless). Above 0 every segment gets
    loop_length / (median generated loop length in scene units): the median loop then rests at
    loop_length and every other loop keeps its proportion to it (rest_scale must be 1).
    Raises ConfigError naming loop_length when that scale lies outside SCALE_RANGE, or when
    both loop_length and rest_scale are set.
    """
    S = len(segments)
    if loop_length <= 0:
        return np.full(S, float(rest_scale))
    if rest_scale != 1.0:
        raise ConfigError(f"loop_length = {loop_length:g} and rest_scale = {rest_scale:g} both "
                          "set the rest lengths", element="keys loop_length and rest_scale",
                          fix="set one of them (rest_scale = 1 with loop_length)")
    generated = median_loop_length(segments, rest_points, point_loop) * radius
    scale = loop_length / generated if generated > 0 else np.inf
    if not SCALE_RANGE[0] <= scale <= SCALE_RANGE[1]:
        raise ConfigError(f"loop_length = {loop_length:g} is {scale:.3g} times the generated "
                          f"yarn's median loop length ({generated:.4g}); the rest lengths may "
                          f"be scaled by {SCALE_RANGE[0]:g} to {SCALE_RANGE[1]:g} only",
                          element="key loop_length",
                          fix=f"choose a loop_length from {SCALE_RANGE[0] * generated:.3g} to "
                              f"{SCALE_RANGE[1] * generated:.3g}, or make the stitch size "
                              "fit it (stitch_size = [l / 3.8, l / 5.0])")
    return np.full(S, scale)
