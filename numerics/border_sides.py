"""Border loops and their sides: the runs of a border between corners where it turns sharply.

Shared by the stages that seed knitting from a border (label, remesh): a flat sheet's border
is one loop, but a knitter casts on along one of its sides.
"""

from __future__ import annotations

import numpy as np

from stitchmesh.numerics.topology import EdgeTopology, boundary_loops

EVEN_TURN_DEGREES = 10.0    # a loop whose turns all lie this close to each other is one side
RIGHT_ANGLE_TURN = 89.0     # degrees: an evenly turning loop with turns this sharp has corners


def loop_turns(points: np.ndarray) -> np.ndarray:
    """(k,) degrees the closed polyline ``points`` (k, 3) turns at each of its vertices."""
    incoming = points - np.roll(points, 1, axis=0)
    outgoing = np.roll(points, -1, axis=0) - points
    cos = np.einsum("ij,ij->i", incoming, outgoing) / np.maximum(
        np.linalg.norm(incoming, axis=1) * np.linalg.norm(outgoing, axis=1), 1e-300)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def loop_corners(points: np.ndarray, corner_angle: float) -> np.ndarray:
    """Indices into the closed loop ``points`` (k, 3) of its corners: turns sharper than
    ``corner_angle`` degrees. A loop that turns evenly (a coarse tube's rim turns 360/k degrees
    at every vertex) has none, however coarse; a loop of right-angle (or sharper) turns is a
    polygon's outline, not a rim: a single quad's border has four corners."""
    turn = loop_turns(points)
    even = (turn.max() - turn.min() <= EVEN_TURN_DEGREES) and turn.max() < RIGHT_ANGLE_TURN
    return np.zeros(0, dtype=np.int64) if even else np.flatnonzero(turn > corner_angle)


def split_at_corners(vs: np.ndarray, es: np.ndarray, corner_at: np.ndarray
                     ) -> list[tuple[np.ndarray, np.ndarray]]:
    """A border loop (vertices (k,), edges (k,), edge i from vs[i] to vs[i+1]) cut at its
    corners into sides: (vertices (n+1,), edges (n,)) each; the whole loop where it has none."""
    if corner_at.size == 0:
        return [(vs, es)]
    k = len(vs)
    sides = []
    for i, start in enumerate(corner_at.tolist()):
        stop = corner_at[(i + 1) % len(corner_at)]
        n = (stop - start) % k or k
        idx = (start + np.arange(n)) % k
        sides.append((np.append(vs[idx], vs[(start + n) % k]), es[idx]))
    return sides


def border_pieces(vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray,
                  topo: EdgeTopology, extent: str, corner_angle: float
                  ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Border loops ("loop") or their sides ("side": runs between corners where the border turns
    by more than ``corner_angle`` degrees; an evenly turning loop, like a tube's rim, is a single
    side). Each item is (vertices (k+1,) for a side or (k,) for a loop, edges (k,))."""
    pieces = []
    for vs, es in boundary_loops(offsets, corners, topo):
        if extent == "loop":
            pieces.append((vs, es))
        else:
            pieces.extend(split_at_corners(vs, es, loop_corners(vertices[vs], corner_angle)))
    return pieces
