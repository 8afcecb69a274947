"""yarn-relax's damped Newton solver (solver = "newton", issue 28) and free relaxation
(free = true).

- On a single yarn with no contact (a smooth problem) the Newton step converges
  superlinearly, where L-BFGS from the same start is still far away.
- On a real swatch every step lowers the energy, keeps the yarn length within 1 % and pulls
  no yarn through another (linking numbers of the closed row yarns unchanged: none here, so
  the pull-through detector's hits are counted instead).
- The touching stiffness of pairs just beyond contact is positive semi-definite and has no
  force.
- A run that a real SIGINT stops resumes bit for bit (the Levenberg-Marquardt factor is in
  the checkpoint), and a checkpoint whose damping_scale is not a finite number in range is
  refused by name.
- free = true drops Eq. 5 and the patch forces whatever border_constraint and patches say.
"""

from __future__ import annotations

import os
import shutil
import signal

import h5py
import numpy as np
import pytest

from stitchmesh.formats.hdf5 import read_stage_file
from stitchmesh.formats.history import HistoryWriter
from stitchmesh.numerics import yarn_contact as yc
from stitchmesh.numerics import yarn_energy as ye
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.yarn_relax import checkpoint, kernel
from test_yarn_relax_resume import relax_cli, source  # noqa: F401  (the fixture)

NEWTON = {"solver": "newton", "max_steps": 12, "checkpoint_every": 4, "tolerance": 1e-9}
STOP_AT = 5


def newton_sets(**extra) -> list[str]:
    return [a for k, v in {**NEWTON, **extra}.items() for a in ("--set", f"{k}={v}")]


def params(**extra) -> dict:
    p = dict(stage_defaults("yarn-relax"))
    p.update({"border_constraint": False, "patches": False, "pullthrough": False, **extra})
    return p


def bent_yarn(n: int = 40, seed: int = 3) -> tuple[np.ndarray, ye.YarnTopology]:
    """An open yarn of n points 2 radii apart whose rest shape is straight, started on a
    gentle random bend (radii)."""
    rng = np.random.default_rng(seed)
    straight = np.c_[2.0 * np.arange(n), np.zeros(n), np.zeros(n)]
    topo = ye.topology(np.array([0, n]), np.array([False]), straight)
    X = straight + np.c_[np.zeros(n), np.sin(np.arange(n) / 6.0), 0.3 * rng.standard_normal(n)]
    return X, topo


def test_newton_converges_superlinearly_where_lbfgs_does_not():
    X, topo = bent_yarn()
    res = {}
    for solver in ("newton", "lbfgs"):
        p = params(solver=solver, max_steps=25, tau=10.0, tolerance=1e-12, k_contact=0.0)
        res[solver] = kernel.relax(X, topo, p, kernel.Constraint([]))
    r = res["newton"].history["residual"]
    # the force falls by 1e-6 of its start within 25 steps, and faster as it goes
    assert r[-1] < 1e-6 * r[0]
    assert res["lbfgs"].history["residual"][-1] > 1e3 * r[-1]
    assert np.all(np.diff(res["newton"].history["energy"]) <= 1e-12 * r[0])


def topo_offsets(topo: ye.YarnTopology) -> np.ndarray:
    """(Y + 1,) the first point of every yarn (points of a yarn are consecutive)."""
    return np.r_[0, np.cumsum(np.bincount(topo.yarn))]


@pytest.fixture(scope="module")
def swatch_run():
    from swatch_builder import yarn_swatch

    y, _ = yarn_swatch("sheet", {"width": 0.03, "height": 0.024, "columns": 1, "rows": 1})
    radius = float(np.median(y.point_radius))
    X = y.point_position / radius
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X)
    p = params(solver="newton", pullthrough=True, max_steps=40, tau=2.0, tolerance=1e-9)
    return X, topo, kernel.relax(X, topo, p, kernel.Constraint([]))


def test_every_newton_step_lowers_the_energy_and_keeps_the_yarn_length(swatch_run):
    X, topo, res = swatch_run
    E = res.history["energy"]
    assert E[-1] < 0.9 * E[0]
    assert np.all(np.diff(E) <= 1e-9 * E[0])
    # inextensible to 1 %: every segment at the end, every yarn's whole length throughout
    assert res.history["length_drift"][-1] < 0.01
    seg = np.linalg.norm(res.X[topo.segments[:, 1]] - res.X[topo.segments[:, 0]], axis=1)
    length = np.bincount(topo.yarn[topo.segments[:, 0]], seg)
    assert np.abs(length / np.bincount(topo.yarn[topo.segments[:, 0]], topo.rest) - 1).max() < 0.01
    # no crossing flipped between the generated and the relaxed yarns (the independent check
    # of stitchmesh.checks: chords in contact at the end, within CROSSING_REACH at the start)
    from stitchmesh.checks.crossings import chords, sign_flips
    from stitchmesh.checks.yarns import CROSSING_REACH

    segs = chords(topo_offsets(topo), topo.closed)
    checked, flipped = sign_flips(X, res.X, segs, ye.DIAMETER, start_reach=CROSSING_REACH)
    assert checked >= 5 and flipped == 0      # 40 steps bring few chords into contact
    # a whole Newton step may press yarns 12 % of a diameter into each other (measured at
    # step 3); the contact pushes them out again within steps
    pen = res.history["deepest_penetration"]
    assert pen.max() < 0.15 and pen[-1] < 0.02
    # the Levenberg-Marquardt factor left its start: it adapts
    assert len(set(res.history["damping_scale"].round(12))) > 3


def test_the_touching_stiffness_keeps_a_newton_step_from_overshooting_into_contact():
    """Ten steps into a free swatch, a lightly damped Newton step without the stiffness of
    the pairs about to touch drives yarns into each other and raises the energy by orders of
    magnitude; with it the same step lowers the energy (the energy measured afresh at the
    trial state, every pair in contact there)."""
    from swatch_builder import yarn_swatch

    y, _ = yarn_swatch("sheet", {"width": 0.03, "height": 0.024, "columns": 1, "rows": 1})
    X0 = y.point_position / float(np.median(y.point_radius))
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X0)
    p = params(solver="newton", tau=2.0)
    X = kernel.relax(X0, topo, {**p, "max_steps": 10, "tolerance": 1e-12},
                     kernel.Constraint([])).X
    model = kernel.Model.build(topo, p, kernel.Constraint([]))
    near, dist = model.neighbours.near(X, 2.0)
    _, grad, contact, _ = kernel.energy_terms(X, model, near[dist < ye.DIAMETER])
    coming = near[(dist >= ye.DIAMETER) & (dist < ye.DIAMETER + kernel.NEWTON_ONSET_MARGIN)]
    assert len(coming) > 100
    onset = yc.onset_hessian(X, model.samples, p["k_contact"], coming)
    H = onset.to_sparse().toarray()
    assert np.allclose(H, H.T) and np.linalg.eigvalsh(H).min() > -1e-9 * np.abs(H).max()

    def energy(Z):
        pairs = yc.contact_pairs(Z, topo, model.samples, p["contact_exclusion"])
        return kernel.total_energy(Z, model, pairs)

    E = energy(X)
    for scale in (1e-4, 1e-3, 1e-2):
        A = model.along.matrix(X, p["k_stretch"], np.repeat(topo.mass * scale, 3))
        plain, _ = kernel.newton_direction(grad, A, (contact,), kernel.Constraint([]))
        touching, _ = kernel.newton_direction(
            grad, A, (contact, kernel.Operator(onset.matvec, onset.diagonal(), onset)),
            kernel.Constraint([]))
        assert energy(X + plain) > E + 10.0
        assert energy(X + touching) < E


def interrupted_run(source: str, folder, stop_at: int, **extra) -> None:
    """A newton run in ``folder`` that a real SIGINT stops once step ``stop_at``'s record is
    written (exit 130, its checkpoint kept)."""
    append = HistoryWriter.append

    def append_then_signal(self, record):
        append(self, record)
        if record["step"] == stop_at:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(HistoryWriter, "append", append_then_signal)
        code, err = relax_cli(source, "-o", folder / "r.h5", *newton_sets(**extra))
    assert code == 130, err


def test_a_newton_run_resumes_bit_for_bit(source, tmp_path):  # noqa: F811
    whole = tmp_path / "whole"
    whole.mkdir()
    code, err = relax_cli(source, "-o", whole / "r.h5", *newton_sets())
    assert code == 0, err
    folder = tmp_path / "cut"
    folder.mkdir()
    interrupted_run(source, folder, STOP_AT)
    ck = checkpoint.read(str(folder / "r-checkpoint.h5"))
    assert ck.damping_scale != 1.0          # adapted, and kept
    code, err = relax_cli(source, "-o", folder / "r.h5", *newton_sets(), "--resume")
    assert code == 0, err
    assert np.array_equal(read_stage_file(str(folder / "r.h5")).yarns.point_position,
                          read_stage_file(str(whole / "r.h5")).yarns.point_position)


@pytest.mark.parametrize("value", [np.nan, np.inf, -1.0, 1e300, "x"])
def test_a_bad_damping_scale_is_refused_by_name(source, tmp_path, value):  # noqa: F811
    folder = tmp_path / "cut"
    folder.mkdir()
    interrupted_run(source, folder, 2, max_steps=4)
    path = folder / "r-checkpoint.h5"
    with h5py.File(path, "r+") as fh:
        fh.attrs["damping_scale"] = value
    code, err = relax_cli(source, "-o", folder / "r.h5", *newton_sets(max_steps=4), "--resume")
    assert code == 2 and "damping_scale" in err and "r-checkpoint.h5" in err, err
    shutil.rmtree(folder)


def test_free_drops_the_border_constraint_and_the_patches(source):  # noqa: F811
    from stitchmesh.stages.yarn_relax import cli as yr
    from stitchmesh.catalog import read_checked
    from stitchmesh.formats.hdf5 import KIND_YARN

    sf = read_checked(source, expect=(KIND_YARN,))
    held = dict(stage_defaults("yarn-relax"))
    assert held["border_constraint"] and held["patches"]
    kept = yr.set_up(sf, held)
    assert kept.groups and kept.shape is not None
    free = yr.set_up(sf, {**held, "free": True})
    assert free.groups == [] and free.shape is None
    assert not free.constraint.groups


def test_force_tolerance_holds_the_stop_until_the_force_is_small():
    X, topo = bent_yarn()
    loose = params(solver="newton", max_steps=60, tau=10.0, tolerance=10.0, patience=1,
                   k_contact=0.0)
    early = kernel.relax(X, topo, loose, kernel.Constraint([]))
    held = kernel.relax(X, topo, {**loose, "force_tolerance": 1e-8}, kernel.Constraint([]))
    assert early.converged and early.steps == 1 and early.history["residual"][-1] > 1e-8
    assert held.converged and held.steps > early.steps
    r = held.history["residual"]
    assert r[-1] < 1e-8 and np.all(r[:-1] >= 1e-8)
    assert "RMS force under 1e-08" in held.stop_reason


def test_a_free_newton_step_has_no_rigid_part():
    rng = np.random.default_rng(7)
    X = rng.standard_normal((50, 3)) * 4.0
    mass = rng.uniform(0.5, 2.0, 50)
    omega, shift = np.array([0.3, -0.2, 0.5]), np.array([1.0, 2.0, -3.0])
    centre = (mass / mass.sum()) @ X
    rigid = shift + np.cross(omega, X - centre)
    bend = rng.standard_normal((50, 3)) * 0.1
    out = kernel.remove_rigid_motion(rigid + bend, X, mass)
    assert np.allclose(kernel.remove_rigid_motion(rigid, X, mass), 0.0, atol=1e-12)
    # what is left has no mean translation and no angular momentum about the centre
    w = mass / mass.sum()
    assert np.allclose(w @ out, 0.0, atol=1e-12)
    assert np.allclose(np.sum(w[:, None] * np.cross(X - centre, out), axis=0), 0.0, atol=1e-12)
    assert np.allclose(kernel.remove_rigid_motion(out, X, mass), out)
