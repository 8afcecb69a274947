"""The thread count of compiled kernels follows the cores other work leaves free."""

from __future__ import annotations

import subprocess
import sys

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
    spin = "print('spinning', flush=True)\nwhile True: pass"
    busy = subprocess.Popen([sys.executable, "-c", spin], stdout=subprocess.PIPE, text=True)
    try:
        assert busy.stdout.readline().strip() == "spinning"      # it runs: now measure
        seen = threads.busy_cores(cpus, 0.3)
        picked = threads.free_cores()
    finally:
        busy.kill()
        busy.wait()
    assert seen >= 0.6                             # one process keeps about one core busy
    assert picked <= max(1, len(cpus) - 1)


class FakeMachine:
    """Two cores; ``others`` of them busy with other processes, ``mine`` with this one."""

    def __init__(self):
        self.t, self.cpu, self.others, self.mine, self.ticks = 0.0, 0.0, 0.0, 2.0, [0, 0]

    def advance(self, seconds: float) -> None:
        self.t += seconds
        self.cpu += self.mine * seconds
        self.ticks[0] += 2 * 100 * seconds * (1 - min(2.0, self.others + self.mine) / 2)
        self.ticks[1] += 2 * 100 * seconds

    def busy_ticks(self):
        return {0: (self.ticks[0] / 2, self.ticks[1] / 2), 1: (self.ticks[0] / 2,
                                                              self.ticks[1] / 2)}


def test_a_run_gives_back_a_core_another_run_took_and_takes_it_again_when_free(monkeypatch):
    """Two relaxations started at once both took both cores: the governor sees the other's
    load and drops to one thread; when the other ends it goes back to two. Between looks, and
    with STITCHMESH_THREADS set, it leaves the count alone."""
    monkeypatch.delenv(threads.ENV_VAR, raising=False)
    monkeypatch.setattr(threads, "allowed_cpus", lambda: [0, 1])
    m, set_to = FakeMachine(), []
    gov = threads.ThreadGovernor(2, interval=2.0, clock=lambda: m.t, cpu_time=lambda: m.cpu,
                                 busy_ticks=m.busy_ticks, set_threads=set_to.append, maximum=8)
    m.others, m.mine = 1.0, 1.0           # the other run keeps a core: we get one of two
    m.advance(1.0)
    assert gov.update() is None           # not yet time to look
    m.advance(1.5)
    assert gov.update() == 1 and set_to == [1]
    m.advance(3.0)
    assert gov.update() is None           # still one: nothing set again
    m.others = 0.0                        # the other run ended
    m.advance(3.0)
    assert gov.update() == 2 and set_to == [1, 2]
    monkeypatch.setenv(threads.ENV_VAR, "2")
    fixed = threads.ThreadGovernor(2, clock=lambda: m.t, cpu_time=lambda: m.cpu,
                                   busy_ticks=m.busy_ticks, set_threads=set_to.append, maximum=8)
    m.others = 1.0
    m.advance(5.0)
    assert fixed.update() is None and set_to == [1, 2]


@pytest.mark.skipif(not sys.platform.startswith("linux"),
                    reason="finds OpenBLAS in /proc/self/maps")
def test_the_stages_hold_openblas_to_one_thread_and_a_block_restores_it():
    import numba
    import scipy.linalg  # noqa: F401  (scipy's own OpenBLAS, loaded)

    before, kept = threads.blas_threads(), numba.get_num_threads()
    assert before                                  # numpy's (and scipy's) OpenBLAS found
    one = [1] * len(before)
    try:
        threads.set_blas_threads(2)
        outside = threads.blas_threads()
        with threads.single_blas_thread():
            assert threads.blas_threads() == one
        assert threads.blas_threads() == outside
        threads.use_free_cores()
        assert threads.blas_threads() == one
    finally:
        for (setter, _), n in zip(threads._blas_libraries(), before):
            setter(n)
        numba.set_num_threads(kept)
