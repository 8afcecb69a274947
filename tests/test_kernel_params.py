"""yarn-relax's kernel reads its settings only as declared: every key it reads is a declared
parameter, none through a fallback (``params.get(key, default)``), and it runs on the bare
declared defaults, with each solver (issue 30 item 2, for this stage)."""

from __future__ import annotations

import numpy as np
import pytest

from stitchmesh.numerics import yarn_energy as ye
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.yarn_relax import kernel
from stitchmesh.stages.yarn_relax.spec import STAGE


class Declared(dict):
    """The declared defaults; records the keys read and refuses a fallback read."""

    def __init__(self, values):
        super().__init__(values)
        self.read = set()

    def __getitem__(self, key):
        self.read.add(key)
        return super().__getitem__(key)

    def get(self, key, default=None):
        raise AssertionError(f"params.get({key!r}, {default!r}): a fallback beside the "
                             "declaration")


@pytest.fixture(scope="module")
def yarn():
    from swatch_builder import yarn_swatch

    y, _ = yarn_swatch("sheet", {"width": 0.03, "height": 0.024, "columns": 1, "rows": 1})
    X = y.point_position / float(np.median(y.point_radius))
    return X, ye.topology(y.yarn_offsets, y.yarn_closed, X)


@pytest.mark.parametrize("solver", STAGE.parameters[[p.name for p in STAGE.parameters]
                                                    .index("solver")].choices)
def test_the_kernel_runs_on_the_declared_defaults_and_reads_only_them(yarn, solver):
    X, topo = yarn
    params = Declared({**stage_defaults("yarn-relax"), "solver": solver, "max_steps": 3})
    res = kernel.relax(X, topo, params, kernel.Constraint([]))
    assert res.steps == 3 and np.isfinite(res.X).all()
    declared = {p.name for p in STAGE.parameters}
    assert params.read <= declared
    assert {"solver", "tau", "tolerance", "patience", "max_steps"} <= params.read
