"""stitchmesh.timed (every stage's run record and log under make) and the batch report's
reading of them, on real child processes; the paper's Table 2 scene key."""

from __future__ import annotations

import json
import sys

import pytest

from stitchmesh import timed
from stitchmesh.config import parse_pipeline
from stitchmesh.errors import ConfigError


def test_a_run_record_keeps_the_exit_status_time_memory_and_stderr(tmp_path):
    rec, log = tmp_path / "s.run.json", tmp_path / "s.log"
    code = timed.main([str(rec), str(log), "--", sys.executable, "-c",
                       "import sys, time; b = bytearray(200 * 2**20); time.sleep(0.2); "
                       "print('stage: error: it broke', file=sys.stderr); sys.exit(3)"])
    assert code == 3
    record = json.loads(rec.read_text())
    assert record["exit"] == 3 and record["signal"] is None
    assert record["seconds"] >= 0.2
    assert record["peak_memory_bytes"] >= 200 * 2 ** 20          # the child's, not ours
    assert "stage: error: it broke" in log.read_text()


def test_a_command_killed_by_a_signal_and_a_missing_program_are_recorded(tmp_path):
    rec, log = tmp_path / "k.run.json", tmp_path / "k.log"
    code = timed.main([str(rec), str(log), "--", sys.executable, "-c",
                       "import os, signal; os.kill(os.getpid(), signal.SIGTERM)"])
    assert code == 143 and json.loads(rec.read_text())["exit"] == 143
    code = timed.main([str(rec), str(log), "--", str(tmp_path / "no-such-program")])
    assert code == 127 and json.loads(rec.read_text())["exit"] == 127
    assert "cannot run" in log.read_text()


def test_usage_is_refused_without_the_separator():
    assert timed.main(["a.json", "a.log", "true"]) == 2


def test_a_scene_names_a_row_of_table_2_or_is_refused():
    base = '[scenes.a]\ninput = { generator = "sheet" }\nstitch_size = 0.1\n'
    pipe = parse_pipeline(base + 'paper = "Glove (Fig.18)"\n', "p.toml")
    assert pipe.scenes["a"].paper == "Glove (Fig.18)"
    with pytest.raises(ConfigError) as err:
        parse_pipeline(base + 'paper = "Mitten (Fig.99)"\n', "p.toml")
    assert "scenes.a.paper" in str(err.value) and "Glove (Fig.18)" in str(err.value)
