"""The thread count of compiled kernels follows the cores other work leaves free."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from stitchmesh.numerics import threads


def test_override_and_bounds(monkeypatch):
    monkeypatch.setenv(threads.ENV_VAR, "3")
    assert threads.free_cores() == 3
    monkeypatch.setenv(threads.ENV_VAR, "0")
    assert threads.free_cores() == 1
    monkeypatch.delenv(threads.ENV_VAR)
    assert 1 <= threads.free_cores() <= len(threads.allowed_cpus())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="measures /proc/stat (Linux)")
def test_a_busy_process_is_seen_and_left_its_core():
    cpus = threads.allowed_cpus()
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.3)
        seen = threads.busy_cores(cpus, 0.3)
        picked = threads.free_cores()
    finally:
        busy.kill()
        busy.wait()
    assert seen >= 0.6                             # one process keeps about one core busy
    assert picked <= max(1, len(cpus) - 1)
