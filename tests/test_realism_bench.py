"""bench/realism_bench.py end to end on tiny swatches (8 x 8 stitches, 5 Newton steps): the
relaxation and its 25 % continuation are made and recorded, the markdown table has every
measure and every target line, the JSON parses, the npz and contact sheets are written."""

from __future__ import annotations

import json
import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "bench"))
import realism_bench as rb  # noqa: E402

MEASURES = ["width", "height", "thickness", "wale_spacing", "course_spacing",
            "stitches_per_10cm", "rows_per_10cm", "loop_length", "k_c", "k_w", "R",
            "loop_length_over_diameter", "curl_left", "curl_right", "curl_bottom", "curl_top",
            "crossing_distance", "crossings", "diameter"]
TARGETS = ["rib-1x1 width / stockinette width", "rib-2x2 width / stockinette width",
           "garter height / stockinette height", "stockinette R", "stockinette k_c",
           "stockinette k_w", "stockinette l / d", "stockinette curl_left",
           "stockinette curl_right", "stockinette curl_bottom", "stockinette curl_top",
           "garter |curl| mean / stockinette's", "seed |curl| mean / stockinette's"]
RUN = ["stockinette", "rib-2x2", "cable"]     # cable: 10 stitches wide, refused at 8


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = str(tmp_path_factory.mktemp("realism"))
    payload = rb.bench(RUN, 8, 5, folder, pictures=True, log=lambda *a: None)
    return folder, payload


def test_relaxation_and_continuation_recorded(run):
    folder, _ = run
    with open(os.path.join(folder, "realism.json")) as fh:
        data = json.load(fh)
    by = {s["scene"]: s for s in data["scenes"]}
    assert set(by) == set(RUN)
    for name in ("stockinette", "rib-2x2"):
        s = by[name]
        assert s["steps"] == 5 and s["converged"] is False
        assert s["proof_steps"] == math.ceil(0.25 * 5)
        assert s["proof_max_motion"] > 0 and math.isfinite(s["proof_max_motion"])
        assert s["proof_pass"] == (s["proof_max_motion"] < 0.1)
        assert s["params"]["solver"] == "newton" and s["params"]["free"] is True
        assert s["params"]["force_tolerance"] > 0 and s["params"]["max_steps"] == 5
        assert set(s["generated"]) == set(MEASURES) == set(s["relaxed"])
    assert "10 stitches wide" in by["cable"]["error"]


def test_table_has_every_measure_and_target(run):
    folder, payload = run
    text = open(os.path.join(folder, "realism.md")).read()
    for key in MEASURES:
        assert f"| {key} |" in text
    for target in TARGETS + [f"{s} median crossing distance (d)" for s in RUN[:2]]:
        assert f"| {target} |" in text
    rows = {t["target"]: t for t in payload["targets"]}
    assert set(TARGETS) <= set(rows)
    assert rows["rib-1x1 width / stockinette width"]["verdict"].startswith("n/a")
    assert rows["seed |curl| mean / stockinette's"]["verdict"].startswith("n/a")
    assert rows["garter height / stockinette height"]["verdict"].startswith("n/a")
    assert "| cable | failed: ConfigError" in text
    # the verdicts of the run follow its own measures
    st = {s["scene"]: s["relaxed"] for s in payload["scenes"] if "relaxed" in s}
    ratio = st["rib-2x2"]["width"] / st["stockinette"]["width"]
    assert (rows["rib-2x2 width / stockinette width"]["verdict"] == "PASS") == (ratio <= 0.8)
    assert ((rows["stockinette l / d"]["verdict"] == "PASS")
            == (18 <= st["stockinette"]["loop_length_over_diameter"] <= 26))


def test_verdicts_follow_the_values():
    st = dict(width=100.0, height=80.0, R=1.25, k_c=5.0, k_w=4.0, loop_length_over_diameter=24.0,
              curl_left=-1.0, curl_right=-1.0, curl_bottom=1.0, curl_top=1.0,
              crossing_distance=1.0)
    rib = dict(st, width=70.0, crossing_distance=1.2)
    rows = {t["target"]: t for t in rb.targets({"stockinette": st, "rib-2x2": rib})}
    assert rows["rib-2x2 width / stockinette width"]["verdict"] == "PASS"
    assert rows["stockinette R"]["verdict"] == "PASS"
    assert rows["rib-2x2 median crossing distance (d)"]["verdict"] == "MISS by 0.15"
    wide = dict(rib, width=90.0)
    rows = {t["target"]: t for t in rb.targets({"stockinette": st, "rib-2x2": wide})}
    assert rows["rib-2x2 width / stockinette width"]["verdict"] == "MISS by 0.1"


def test_files_for_pictures(run):
    from stitchmesh.contact_sheet import read_png

    folder, _ = run
    z = np.load(os.path.join(folder, "realism-stockinette.npz"))
    assert z["generated"].shape == z["relaxed"].shape == z["continued"].shape
    assert z["generated"].shape[1] == 3 and not np.allclose(z["generated"], z["relaxed"])
    px = read_png(os.path.join(folder, "realism-stockinette.png"))
    assert px.shape[0] > 500 and px.shape[1] > 500
    assert (px.min(axis=2) < 200).mean() > 0.05          # yarn drawn, not a blank sheet
    assert not os.path.exists(os.path.join(folder, "realism-cable.png"))
