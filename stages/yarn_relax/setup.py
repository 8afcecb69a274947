"""What one yarn-relax run relaxes, set up from its input file: the yarn radius, the positions
in radii, the topology with its rest lengths, the Eq. 5 border groups, the patch forces and the
kernel's model. The command (cli.py) reads the file and writes the result; this builds the
model between them, and the benches and tests build it the same way."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stitchmesh.formats.hdf5 import StageFile


@dataclass
class Setup:
    """What the relaxation of one input runs on: the yarn radius, the generated positions in
    radii (P, 3), the topology, the Eq. 5 groups and constraint, the patch forces (None: off)
    and the kernel's model (kernel.Model)."""

    radius: float
    X_gen: np.ndarray
    topo: object
    groups: list
    constraint: object
    shape: object
    model: object


def set_up(sf: StageFile, params: dict) -> Setup:
    """The model that relaxes the yarns of ``sf`` (a yarn-model stage file) with the resolved
    [yarn-relax] ``params``: positions in radii, rest lengths from the loop length, the border
    loops Eq. 5 holds and the patch forces (neither when free)."""
    import logging

    from stitchmesh.numerics import yarn_energy as ye
    from stitchmesh.stages.yarn_relax import rest
    from stitchmesh.stages.yarn_relax.kernel import Constraint, Model, border_groups

    y, mesh = sf.yarns, sf.mesh
    radius = float(np.median(y.point_radius))
    X_gen = y.point_position / radius
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X_gen, params["rest_scale"])
    if params["loop_length"] > 0:           # the knitter's loop length sets the rest lengths
        scale = rest.rest_scale_per_segment(topo.segments, X_gen, y.point_loop, radius,
                                            params["loop_length"], params["rest_scale"])
        topo = ye.topology(y.yarn_offsets, y.yarn_closed, X_gen, scale)
        units = str(sf.attrs.get("units", ""))
        generated = rest.median_loop_length(topo.segments, X_gen, y.point_loop) * radius
        logging.getLogger("stitchmesh").info(
            "loop_length: median loop length %s generated, %s at rest (rest lengths x %.4g)",
            rest.length_text(generated, units), rest.length_text(generated * scale[0], units),
            scale[0])
    border_faces = np.unique(mesh.edge_faces[mesh.edge_faces[:, 1] < 0, 0])
    held = params["border_constraint"] and not params["free"]
    groups = (border_groups(y.point_loop, y.point_face, border_faces)
              if held and len(border_faces) else [])
    constraint = Constraint(groups)
    shape = (make_shape(y, mesh, X_gen, params) if params["patches"] and not params["free"]
             else None)
    if params["free"]:
        logging.getLogger("stitchmesh").info("free = true: relaxing freely in space (no Eq. 5, "
                                             "no patch forces)")
    model = Model.build(topo, params, constraint, shape)
    return Setup(radius, X_gen, topo, groups, constraint, shape, model)


def make_shape(y, mesh, X_gen: np.ndarray, params: dict):
    """The patch forces of Eq. 6 and 7 on this yarn file's loops (kernel.Shape)."""
    import scipy.sparse as sp

    from stitchmesh.numerics import yarn_patches as yp
    from stitchmesh.numerics.face_quality import vector_areas
    from stitchmesh.stages.yarn_relax.kernel import Shape, loop_faces

    inner = mesh.edge_faces[:, 1] >= 0
    a, b = mesh.edge_faces[inner, 0], mesh.edge_faces[inner, 1]
    F = mesh.n_faces
    adjacency = sp.csr_matrix((np.ones(2 * len(a)), (np.r_[a, b], np.r_[b, a])), shape=(F, F))
    areas = vector_areas(mesh.vertices, mesh.face_offsets, mesh.face_vertices)
    normal = areas / np.maximum(np.linalg.norm(areas, axis=1, keepdims=True), 1e-300)
    patches = yp.build_patches(y.point_loop, y.point_face, loop_faces(y.point_loop, y.point_face),
                               adjacency, normal, int(params["patch_ring"]))
    return Shape(patches, X_gen)
