"""yarn-relax: a stretched yarn returns to its rest length; the border constraint of Eq. 5
holds at every step; the energy does not grow at small steps; no point moves more than tau;
stiff and extreme cases stay finite; an interrupted and resumed run ends where an
uninterrupted one does; bad input is refused."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest

import swatch_builder
from conftest import run_tool, swatch_yarns, tool
from stitchmesh.errors import RelaxError
from stitchmesh.formats.hdf5 import read_stage_file
from stitchmesh.numerics import yarn_energy as ye
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.yarn_relax.kernel import Constraint, border_groups, relax

LENGTH_TOLERANCE = 1e-3     # a relaxed spring's relative length error (documented)


def params(**kw) -> dict:
    out = dict(stage_defaults("yarn-relax"))
    out.update(kw)
    return out


@pytest.fixture(scope="module")
def swatch(tmp_path_factory):
    """A small stockinette sheet made into yarn by the stage commands."""
    return swatch_yarns(tmp_path_factory.mktemp("swatch"))


def load(path):
    sf = read_stage_file(path)
    y = sf.yarns
    r = float(np.median(y.point_radius))
    X = y.point_position / r
    return sf, X, r


def test_a_stretched_yarn_returns_to_its_rest_length():
    rest = np.column_stack([np.arange(12) * 1.5, np.zeros(12), np.zeros(12)])
    topo = ye.topology(np.array([0, 12]), np.array([False]), rest)
    X0 = rest * 1.2
    res = relax(X0, topo, params(k_bend=0.0, k_contact=0.0, step=10.0, tau=0.5, max_steps=400,
                                 tolerance=1e-6), Constraint([]))
    assert res.converged
    length = np.linalg.norm(np.diff(res.X, axis=0), axis=1)
    assert np.abs(length / 1.5 - 1).max() < LENGTH_TOLERANCE


def test_one_point_far_from_rest_is_not_rest_though_the_rms_motion_is_small():
    """A straight yarn with one point pulled 20 radii aside: tau scales every step down to
    0.25 radii at that point, so the RMS of the proposed motions is under the tolerance from
    the first step (0.25 sqrt(3 / 40) = 0.07 < 0.1). That is not rest: the run goes on until
    its springs are back at rest, and the steps tau scaled down are marked in the history."""
    rest = np.column_stack([np.arange(40) * 1.5, np.zeros(40), np.zeros(40)])
    topo = ye.topology(np.array([0, 40]), np.array([False]), rest)
    X0 = rest.copy()
    X0[20, 1] = 20.0
    res = relax(X0, topo, params(k_bend=0.0, k_contact=0.0, step=10.0, tau=0.25, max_steps=2000,
                                 tolerance=0.1), Constraint([]))
    assert res.converged
    assert res.history["rms_proposed_motion"][0] < 0.1 and res.history["rate_limited"][0] == 1
    assert res.steps > 20 / 0.25 * 0.5                # the point travels at most tau a step
    length = np.linalg.norm(np.diff(res.X, axis=0), axis=1)
    assert np.abs(length / 1.5 - 1).max() < 0.01      # its springs back at rest (no bending
                                                      # here: a kink is free)


def test_the_border_constraint_holds_at_every_step_and_no_point_moves_more_than_tau(swatch):
    sf, X, _ = load(swatch[1])
    y, mesh = sf.yarns, sf.mesh
    border = np.unique(mesh.edge_faces[mesh.edge_faces[:, 1] < 0, 0])
    groups = border_groups(y.point_loop, y.point_face, border)
    assert len(groups) > 10
    c = Constraint(groups)
    start = c.sums(X)
    scale = np.abs(start).max()
    worst, moved = [0.0], [0.0]
    last = [X]
    p = params(rest_scale=0.85, step=5.0, tau=0.2, max_steps=12)

    def check(step, record, Xs):
        worst[0] = max(worst[0], np.abs(c.sums(Xs) - start).max() / scale)
        moved[0] = max(moved[0], np.linalg.norm(Xs - last[0], axis=1).max())
        last[0] = Xs.copy()

    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X, p["rest_scale"])
    relax(X, topo, p, c, on_step=check)
    assert worst[0] < 1e-9
    assert moved[0] <= p["tau"] * (1 + 1e-12)


@pytest.mark.parametrize("solver, small", [("implicit", dict(step=0.05)),
                                           ("lbfgs", dict(tau=0.005))])
def test_energy_does_not_grow_at_small_steps(swatch, solver, small):
    """No line search: a small implicit step, or an L-BFGS step bounded by a small tau, lowers
    the energy by itself."""
    sf, X, _ = load(swatch[1])
    y = sf.yarns
    p = params(rest_scale=0.85, line_search=False, max_steps=8, solver=solver, **small)
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X, p["rest_scale"])
    res = relax(X, topo, p, Constraint([]))
    e = res.history["energy"]
    assert (np.diff(e) <= 1e-9 * np.abs(e[:-1])).all()


@pytest.mark.parametrize("solver", ["lbfgs", "implicit"])
@pytest.mark.parametrize("case", ["stiff 1e2", "stiff 1e6", "deep overlap", "huge radius",
                                  "step 0.01", "step 100", "tau 0.01", "tau 5"])
def test_stiff_and_extreme_cases_stay_finite(swatch, case, solver):
    sf, X, _ = load(swatch[1])
    y = sf.yarns
    p = params(max_steps=6, solver=solver)
    if case.startswith("stiff"):
        p["k_stretch"] = float(case.split()[1])
    elif case == "deep overlap":        # two copies of the yarns, centre lines 0.3 diameters apart
        X = np.vstack([X, X + [0.0, 0.0, 0.3 * ye.DIAMETER]])
        off = np.concatenate([y.yarn_offsets, y.yarn_offsets[1:] + len(y.point_position)])
        closed = np.concatenate([y.yarn_closed, y.yarn_closed])
        topo = ye.topology(off, closed, X)
        res = relax(X, topo, dict(p, k_contact=10.0), Constraint([]))
        assert np.isfinite(res.X).all() and res.history["deepest_penetration"][0] > 0.6
        return
    elif case == "huge radius":         # every neighbour overlaps: the yarn 4 times thicker
        X = X / 4.0
    else:
        p[case.split()[0]] = float(case.split()[1])
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X, p["rest_scale"])
    try:
        res = relax(X, topo, p, Constraint([]))
    except RelaxError as err:           # allowed: a clear stop, never NaN
        assert "step" in str(err)
        return
    assert np.isfinite(res.X).all() and np.isfinite(res.history["energy"]).all()
    if case == "huge radius":
        assert res.history["contacts"][0] > len(X)


@pytest.mark.parametrize("solver", ["implicit", "lbfgs"])
def test_an_interrupted_and_resumed_run_ends_where_an_uninterrupted_one_does(swatch, tmp_path,
                                                                             solver):
    _, src = swatch
    # 80 steps and a checkpoint every 5: the signal, sent once the first checkpoint exists,
    # always arrives with most of the run still to go (L-BFGS: the checkpoint carries its memory)
    settings = ["--set", "max_steps=80", "--set", "checkpoint_every=5", "--set", "rest_scale=0.9",
                "--set", "tolerance=1e-9", "--set", f"solver={solver}"]
    whole = tmp_path / "whole.h5"
    res = run_tool("stitchmesh-yarn-relax", src, "-o", str(whole), *settings)
    assert res.returncode == 0, res.stderr
    part = tmp_path / "part.h5"
    proc = subprocess.Popen([tool("stitchmesh-yarn-relax"), src, "-o", str(part), *settings],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ck = tmp_path / "part-checkpoint.h5"
    while not ck.exists() and proc.poll() is None:     # the event, however long setup takes
        time.sleep(0.05)
    assert ck.exists(), "the run ended before its first checkpoint"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "--resume" in err, err
    assert not part.exists() and ck.exists()
    res = run_tool("stitchmesh-yarn-relax", src, "-o", str(part), *settings, "--resume")
    assert res.returncode == 0, res.stderr
    a = read_stage_file(str(whole)).yarns.point_position
    b = read_stage_file(str(part)).yarns.point_position
    assert np.abs(a - b).max() <= 1e-9 * np.abs(a).max()
    assert not ck.exists()
    from stitchmesh.formats.history import read_history

    h, _ = read_history(str(tmp_path / "part-history.nc"))
    assert list(h["step"]) == list(range(1, len(h["step"]) + 1))


def test_bad_input_is_refused_and_nothing_is_overwritten(swatch, tmp_path):
    cfg, src = swatch
    stitch = os.path.join(os.path.dirname(src), "tessellate.h5")
    out = tmp_path / "r.h5"
    res = run_tool("stitchmesh-yarn-relax", stitch, "-o", str(out))
    assert res.returncode == 2 and "stitch-mesh file; expected yarn-model" in res.stderr
    assert not out.exists()
    # a checkpoint of other settings is refused with --resume, and the old output stays
    out.write_bytes(b"old output")
    res = run_tool("stitchmesh-yarn-relax", src, "-o", str(out), "--set", "max_steps=3")
    assert res.returncode == 0, res.stderr
    kept = out.read_bytes()
    shutil.copy(str(out), str(tmp_path / "r-checkpoint.h5"))   # not a checkpoint at all
    res = run_tool("stitchmesh-yarn-relax", src, "-o", str(out), "--resume")
    assert res.returncode == 2 and "checkpoint" in res.stderr and out.read_bytes() == kept
    from stitchmesh.stages.yarn_relax.cli import write_checkpoint

    sf = read_stage_file(src)
    write_checkpoint(str(tmp_path / "r-checkpoint.h5"), sf.yarns.point_position, 2, 0, "other")
    res = run_tool("stitchmesh-yarn-relax", src, "-o", str(out), "--resume")
    assert res.returncode == 2 and "other settings or another input" in res.stderr
    assert out.read_bytes() == kept
    res = run_tool("stitchmesh-yarn-relax", src, "-o", str(out), "--set", "max_steps=2",
                   "--auto-resume")                       # make: starts afresh instead
    assert res.returncode == 0 and "starting afresh" in res.stderr, res.stderr
    assert "pull-through detection: " in res.stderr and "skipped through safe bounds" in res.stderr


def _relaxed(pattern: str | None, generator: str, **kw):
    """Relax a small swatch made by the stage kernels; (result, yarns before, topology)."""
    y, mesh = swatch_builder.swatch(pattern, generator, **kw)
    res, topo = swatch_builder.relax_swatch(y, mesh, max_steps=600)
    return res, y, topo


@pytest.mark.parametrize("name, pattern, generator, kw", [
    ("stockinette", None, "sheet", dict(width=0.03, height=0.024, columns=2, rows=2)),
    ("2x2 rib", "rib-2x2", "sheet", dict(width=0.04, height=0.024, columns=2, rows=2)),
    ("braid cable", "braid-cable", "sheet", dict(width=0.05, height=0.032, columns=2, rows=2)),
    ("decreases", None, "tapered_tube", dict(radius_bottom=0.016, radius_top=0.011, height=0.024,
                                             segments=6, rings=2)),
    ("flame ribbing", "flame-ribbing", "sheet", dict(width=0.04, height=0.032, columns=2,
                                                     rows=2)),
])
def test_small_swatches_relax_to_convergence_keeping_their_yarns(name, pattern, generator, kw):
    """Each converges by the default rule, its yarns stay whole and apart, and the independent
    sign check (pullthrough_checks) sees no pull-through between any two consecutive saved
    states: a state is saved once the steps since the last have moved points by tau in all
    (so no point moves more than 2 tau = 0.5 radii, a quarter of a diameter, between two),
    which is every step or two early on and every few in the slow tail, and the last state."""
    from stitchmesh.checks.crossings import chords, polylines, sign_flips

    y, mesh = swatch_builder.swatch(pattern, generator, **kw)
    radius = float(np.median(y.point_radius))
    lines, offsets = polylines(y.point_position / radius, y.yarn_offsets, y.yarn_closed)
    segs = chords(offsets, y.yarn_closed)
    state = {"lines": lines, "moved": 0.0}
    flips = [0, 0]
    p = stage_defaults("yarn-relax")

    def on_step(step, record, X):
        state["moved"] += record["max_motion"]
        if state["moved"] < p["tau"] and record["quiet_steps"] < p["patience"]:
            return                  # the next saved state is still within 2 tau of this one
        lines = polylines(X, y.yarn_offsets, y.yarn_closed)[0]
        checked, flipped = sign_flips(state["lines"], lines, segs, ye.DIAMETER)
        flips[0] += checked
        flips[1] += flipped
        state["lines"], state["moved"] = lines, 0.0

    res, topo = swatch_builder.relax_swatch(y, mesh, on_step, max_steps=1500)
    assert res.converged, res.stop_reason
    assert flips[0] > 100 and flips[1] == 0, flips
    assert np.isfinite(res.X).all()
    # the yarns stay whole: every segment near its rest length, no deep overlap
    seg = np.linalg.norm(res.X[topo.segments[:, 1]] - res.X[topo.segments[:, 0]], axis=1)
    assert np.abs(seg / topo.rest - 1).max() < 0.15
    assert res.history["deepest_penetration"][-1] < 0.5
    assert res.history["energy"][-1] < res.history["energy"][0]


def test_relaxing_a_tube_keeps_the_linking_numbers_of_its_rows():
    """The Gauss linking number of consecutive closed row yarns is a topological invariant: a
    yarn pulled through another changes it (../shared/NOTES.md). With the default contact
    stiffness a small tube's rows keep theirs through 120 steps (with k_contact = 1 the first
    pair's changed from 0 to 6)."""
    from stitchmesh.catalog import load_catalog
    from stitchmesh.numerics import generators
    from stitchmesh.numerics.linking import linking_number
    from stitchmesh.stages.label.kernel import label_mesh
    from stitchmesh.stages.tessellate.kernel import tessellate
    from stitchmesh.stages.yarn_gen.kernel import auto_radius
    from stitchmesh.stages.yarn_gen.kernel import face_models, generate
    from stitchmesh.stages.yarn_relax.setup import make_shape

    v, o, c = generators.tube(0.015, 0.016, segments=6, rings=2)
    lm = label_mesh(v, o, c, stage_defaults("label")).mesh
    mesh = tessellate(lm, (0.005, 0.004), stage_defaults("tessellate")).mesh
    models, fm = face_models(mesh, load_catalog())
    y = generate(mesh, models, fm, auto_radius(mesh))
    assert y.yarn_closed.all() and y.n_yarns >= 4
    X = y.point_position / float(np.median(y.point_radius))
    off = y.yarn_offsets

    def links(P):
        return [linking_number(P[off[k]:off[k + 1]], P[off[k + 1]:off[k + 2]])
                for k in range(y.n_yarns - 1)]

    before = np.round(links(X))
    p = params(max_steps=120, tolerance=1e-9)
    topo = ye.topology(off, y.yarn_closed, X, p["rest_scale"])
    border = np.unique(mesh.edge_faces[mesh.edge_faces[:, 1] < 0, 0])
    res = relax(X, topo, p, Constraint(border_groups(y.point_loop, y.point_face, border)),
                shape=make_shape(y, mesh, X, p))
    after = np.array(links(res.X))
    assert np.allclose(after, before, atol=1e-3), (before, after)


def test_the_line_search_energy_equals_the_energy_at_each_trial_point(swatch):
    """energy_line (gathers made once per step) gives total_energy at X + f dX for every f,
    patch forces and contact included."""
    from stitchmesh.stages.yarn_relax.setup import make_shape
    from stitchmesh.stages.yarn_relax.kernel import Model, energy_line, total_energy

    sf, X, _ = load(swatch[1])
    y = sf.yarns
    p = params(rest_scale=0.9)
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X, p["rest_scale"])
    model = Model.build(topo, p, Constraint([]), make_shape(y, sf.mesh, X, p))
    rng = np.random.default_rng(0)
    Xs = X + 0.3 * rng.normal(size=X.shape)
    dX = rng.normal(size=X.shape)
    near, _ = model.neighbours.near(Xs, 2 * 1.25 * float(np.abs(dX).max() * 2))
    assert len(near) > 100
    along = energy_line(Xs, dX, model, near)
    for f in (0.0, 0.03125, 0.25, 1.0):
        want = total_energy(Xs + f * dX, model, near)
        assert abs(along(f) - want) <= 1e-11 * abs(want)


def test_a_relaxation_locked_by_the_pull_through_detector_stops_and_says_so(monkeypatch):
    """A state where the detector cuts every step to nothing (seen on a tea cozy's crown,
    which went on for 2,000 steps at 1e-12 of a step) ends after STUCK_STEPS such steps, not
    converged, saying it stalled, not at max_steps as if it were merely slow."""
    from stitchmesh.registry import stage_defaults
    from stitchmesh.stages.yarn_relax import kernel as yk

    calls = []

    def locked(X, model):
        calls.append(1)
        record = {k: 0.0 for k in yk.HISTORY_KEYS}
        record.update(energy=1.0, pullthrough_hits=1, step_fraction=1e-9,
                      pullthrough_fraction=1e-9, max_proposed_motion=1.0,
                      rms_proposed_motion=1.0)
        return X, record

    monkeypatch.setattr(yk, "step_once", locked)
    params = dict(stage_defaults("yarn-relax"), max_steps=1000)
    res = yk.relax(np.zeros((4, 3)), None, params, None, model=object())
    assert not res.converged and "stalled at step 25" in res.stop_reason
    assert len(calls) == yk.STUCK_STEPS == len(res.history["step"])
