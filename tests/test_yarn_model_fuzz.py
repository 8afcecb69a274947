"""Hostile yarn tables (a stitch type's hand-made yarn model): random strands, ports, points
and orders are either made into a model whose every crossing is ordered, or refused with a
ConfigError naming the entry; nothing else escapes, and sizes are bounded before any work."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stitchmesh.catalog import StitchType
from stitchmesh.errors import ConfigError
from stitchmesh.stages.yarn_gen.models import MAX_STRANDS, model_for, polyline_crossings, sample_polyline

PORTS = ["left", "right", "bottom0.left", "bottom0.right", "top0.left", "top0.right",
         "top1.left", "bottom3.right", "middle", 7, None]
number = st.one_of(st.floats(-2, 3), st.sampled_from([float("nan"), float("inf")]), st.integers(-3, 3),
                   st.booleans(), st.text(max_size=3))
point = st.lists(number, min_size=0, max_size=4)
strand = st.dictionaries(st.sampled_from(["from", "to", "points", "role", "colour"]),
                         st.one_of(st.sampled_from(PORTS), st.lists(point, max_size=6),
                                   st.sampled_from(["row", "head", "loop"])), max_size=4)
table = st.dictionaries(st.sampled_from(["strands", "over", "extra"]),
                        st.one_of(st.lists(strand, max_size=5),
                                  st.lists(st.lists(st.integers(-1, 5), max_size=4), max_size=6),
                                  st.integers()), max_size=3)


def stitch(yarn) -> StitchType:
    return StitchType("hand", ((1, 1),), "#000000", yarn=yarn, source="fuzz.toml")


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(table)
def test_hostile_yarn_tables_are_modelled_or_refused(yarn):
    try:
        model = model_for(stitch(yarn), 1, 1)
    except ConfigError as err:
        assert err.path == "fuzz.toml" and "yarn" in str(err)
        return
    # accepted: every crossing of two strands is declared, with the ports all used once
    geo = [sample_polyline(s.points)[0] for s in model.strands]
    n_cross = sum(len(polyline_crossings(geo[a], geo[b])) for a in range(len(geo))
                  for b in range(a + 1, len(geo)))
    assert n_cross == len(model.crossings)
    assert all(np.isfinite(s.z).all() for s in model.strands)


def test_sizes_are_bounded_before_any_work():
    many = {"strands": [{"from": "left", "to": "right", "points": [[0.5, 0.5]]}] * (MAX_STRANDS + 1)}
    try:
        model_for(stitch(many), 1, 1)
    except ConfigError as err:
        assert "at most" in str(err)
    else:
        raise AssertionError("accepted too many strands")
    long = {"strands": [{"from": "left", "to": "right", "points": [[0.5, 0.5]] * 10_000}]}
    try:
        model_for(stitch(long), 1, 1)
    except ConfigError as err:
        assert "at most" in str(err)
    else:
        raise AssertionError("accepted a strand of 10,000 points")


def test_random_well_formed_tables_are_accepted_with_every_crossing_ordered():
    """Tables that use each port once, with random points and the strands stacked in a random
    order (every pair ordered, no cycle), are all accepted, and the offsets put every over
    strand above its under one. (Orders with a cycle can ask for the impossible where three
    strands cross close together; those are refused.)"""
    rng = np.random.default_rng(7)
    ports = ["left", "right", "bottom0.left", "bottom0.right", "top0.left", "top0.right"]
    accepted = 0
    for _ in range(150):
        perm = rng.permutation(ports)
        strands = [{"from": str(perm[2 * k]), "to": str(perm[2 * k + 1]),
                    "points": rng.uniform(0.1, 0.9, (int(rng.integers(1, 4)), 2)).tolist()}
                   for k in range(3)]
        depth = rng.permutation(3)
        over = [[a, b] if depth[a] < depth[b] else [b, a] for a in range(3) for b in range(a + 1, 3)]
        model = model_for(stitch({"strands": strands, "over": over}), 1, 1)
        accepted += 1
        for c in model.crossings:
            zs = []
            for idx in (c.over, c.under):
                pts, par = sample_polyline(np.column_stack([model.strands[idx].points,
                                                            model.strands[idx].z]))
                k = int(np.argmin(np.hypot(pts[:, 0] - c.u, pts[:, 1] - c.v)))
                zs.append(pts[k, 2])
            assert zs[0] > zs[1]
    assert accepted == 150
