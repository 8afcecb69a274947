"""Small swatches made into yarn by the stage kernels, and their relaxation, for the
yarn-relax and pull-through tests."""

from __future__ import annotations

import os
import sys

import numpy as np

from stitchmesh.numerics import yarn_energy as ye
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.yarn_relax.kernel import Constraint, border_groups, relax

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "bench"))
from swatches import yarn_swatch  # noqa: E402  (bench/swatches.py)


def swatch(pattern: str | None, generator: str, **kw):
    """A small swatch made into yarn by the stage kernels: (yarns, stitch mesh)."""
    return yarn_swatch(generator, kw, pattern)


def relax_swatch(y, mesh, on_step=None, **settings):
    """Relax a swatch's yarns with the defaults changed by ``settings``: (result,
    topology)."""
    from stitchmesh.stages.yarn_relax.setup import make_shape

    X = y.point_position / float(np.median(y.point_radius))
    p = dict(stage_defaults("yarn-relax"), **settings)
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X, p["rest_scale"])
    border = np.unique(mesh.edge_faces[mesh.edge_faces[:, 1] < 0, 0])
    c = Constraint(border_groups(y.point_loop, y.point_face, border) if len(border) else [])
    return relax(X, topo, p, c, on_step=on_step, shape=make_shape(y, mesh, X, p)), topo
