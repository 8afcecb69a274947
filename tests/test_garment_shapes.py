"""numerics.garment_shapes (issue 29's suite of garment meshes): each shape is a manifold,
consistently oriented polygon mesh facing outwards, with the genus, borders and pieces its
docstring names (the Euler characteristic), no degenerate face, a few thousand faces at most,
and a generator a scene can name."""

from __future__ import annotations

import numpy as np
import pytest

from stitchmesh.config import _check_input
from stitchmesh.numerics import garment_shapes as gs
from stitchmesh.numerics import generators
from stitchmesh.numerics.topology import (boundary_loops, build_edges, check_faces,
                                          face_components, misoriented_edges,
                                          non_manifold_vertices)
from stitchmesh.numerics.triangles import fan_triangulate
from stitchmesh.sources import generate

NAMES = sorted(gs.GENERATORS)


@pytest.fixture(scope="module", params=NAMES)
def shape(request):
    v, o, c = gs.GENERATORS[request.param]()
    return request.param, v, o, c


def test_each_shape_is_manifold_oriented_and_of_its_topology(shape):
    name, v, o, c = shape
    check_faces(o, c, len(v))                     # >= 3 corners, no repeated vertex
    topo = build_edges(o, c, len(v))              # raises on an edge of 3+ faces
    assert non_manifold_vertices(o, c, topo, len(v)).size == 0
    assert misoriented_edges(o, c, topo).size == 0
    assert np.unique(c).size == len(v)            # every vertex used
    genus, borders, pieces = gs.TOPOLOGY[name]
    n_faces = len(o) - 1
    assert len(v) - len(topo.edges) + n_faces == 2 * pieces - 2 * genus - borders
    assert len(boundary_loops(o, c, topo)) == borders
    assert np.unique(face_components(topo, n_faces)).size == pieces
    assert 100 <= n_faces <= 5000


def test_each_shape_has_no_degenerate_face_and_faces_outwards(shape):
    name, v, o, c = shape
    T, _ = fan_triangulate(o, c)
    n = np.cross(v[T[:, 1]] - v[T[:, 0]], v[T[:, 2]] - v[T[:, 0]])
    area = 0.5 * np.linalg.norm(n, axis=1)
    assert area.min() > 0.1 * np.median(area)
    assert np.isfinite(v).all() and np.ptp(v, axis=0).max() < 1.5       # metres: garment-sized
    genus, borders, pieces = gs.TOPOLOGY[name]
    if name == "two_flat_sheets":
        assert np.allclose(v[:, 2], 0) and (n[:, 2] > 0).all()          # both face +z
    else:                                     # the signed volume of the (closed-ish) shape
        assert np.einsum("ij,ij->i", v[T[:, 0]], n).sum() / 6 > 0


def test_the_openings_are_where_the_docstrings_put_them():
    """The T-shirt's four borders: the hem on y = 0, the neck at the top, a cuff at each side;
    the jacket's front loop reaches from the hem to the neck; the cap's slot is in the band's
    front."""
    v, o, c = gs.tshirt()
    loops = [v[vs] for vs, _ in boundary_loops(o, c, build_edges(o, c, len(v)))]
    hem = [p for p in loops if np.allclose(p[:, 1], 0)]
    neck = [p for p in loops if p[:, 1].min() > 0.6]
    cuffs = [p for p in loops if np.abs(p[:, 0]).min() > 0.45]
    assert len(hem) == len(neck) == 1 and len(cuffs) == 2
    v, o, c = gs.jacket_open_front()
    loops = [v[vs] for vs, _ in boundary_loops(o, c, build_edges(o, c, len(v)))]
    front = [p for p in loops if p[:, 1].min() == 0]
    assert len(front) == 1 and front[0][:, 1].max() > 0.6 and front[0][:, 2].max() > 0.08
    v, o, c = gs.cap_with_slot()
    loops = sorted((v[vs] for vs, _ in boundary_loops(o, c, build_edges(o, c, len(v)))),
                   key=lambda p: p[:, 1].min())
    rim, slot = loops
    assert np.allclose(rim[:, 1], 0)
    assert (slot[:, 2] > 0.05).all() and 0.02 < slot[:, 1].min() < slot[:, 1].max() < 0.1


def test_sleeve_axes_leave_the_shoulders_sloping_down_and_out():
    axes = gs.shirt_sleeve_axes()
    v, _, _ = gs.tshirt()
    for (start, end), side in zip(axes, (1, -1)):
        d = end - start
        assert side * d[0] > 0 and d[1] < 0
        assert abs(side * end[0] - np.abs(v[:, 0]).max()) < 0.02    # the cuff at the far end


@pytest.mark.parametrize("name", NAMES)
def test_a_scene_can_name_each_shape(name):
    assert generators.GENERATORS[name] is gs.GENERATORS[name]
    assert _check_input({"generator": name}, "input", "pipeline.toml", ".") == {"generator": name}
    mesh = generate(name, {})
    assert mesh.vertices.shape[1] == 3 and len(mesh.vertices) > 0


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="levels"):
        gs.tshirt(levels=0)
    with pytest.raises(ValueError, match="width"):
        gs.jacket_open_front(width=-1.0)
    with pytest.raises(ValueError, match="eye slot"):
        gs.cap_with_slot(segments=8)
