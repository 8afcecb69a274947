"""How many threads a compiled kernel should use: the cores that are actually free.

``make -j`` runs stages side by side, and a parallel region whose threads outnumber the free
cores waits at every barrier for the thread that was descheduled (measured: 9.3 ms per step
quiet with two threads, 43 ms beside one busy process; one thread there: 12.6 ms). So the count
is the cores this process may run on, less the ones other processes keep busy, measured over a
short window from /proc/stat (Linux; elsewhere the cores it may run on), and at least 1.
STITCHMESH_THREADS overrides it.
"""

from __future__ import annotations

import os
import time

ENV_VAR = "STITCHMESH_THREADS"
SAMPLE_SECONDS = 0.1


def allowed_cpus() -> list[int]:
    """The CPU ids this process may run on."""
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return list(range(os.cpu_count() or 1))


def _cpu_times() -> dict[int, tuple[int, int]]:
    """cpu id -> (idle ticks, total ticks) from /proc/stat."""
    out = {}
    with open("/proc/stat", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("cpu") and line[3].isdigit():
                name, *ticks = line.split()
                values = [int(t) for t in ticks[:8]]
                out[int(name[3:])] = (values[3] + values[4], sum(values))
    return out


def busy_cores(cpus: list[int], seconds: float = SAMPLE_SECONDS) -> float:
    """How many of ``cpus`` other work keeps busy, summed over a window of ``seconds``
    (this process sleeps meanwhile, so it is not counted)."""
    try:
        before = _cpu_times()
        time.sleep(seconds)
        after = _cpu_times()
    except (OSError, ValueError, IndexError):
        return 0.0
    busy = 0.0
    for c in cpus:
        if c in before and c in after:
            idle = after[c][0] - before[c][0]
            total = after[c][1] - before[c][1]
            if total > 0:
                busy += 1.0 - idle / total
    return busy


def free_cores() -> int:
    """The thread count for compiled kernels: STITCHMESH_THREADS if set, else the allowed
    cores less those busy with other work (rounded), at least 1."""
    if os.environ.get(ENV_VAR, "").strip():
        try:
            return max(1, int(os.environ[ENV_VAR]))
        except ValueError:
            pass
    cpus = allowed_cpus()
    return max(1, min(len(cpus), int(round(len(cpus) - busy_cores(cpus)))))


def use_free_cores() -> int:
    """Set numba's thread count to free_cores() (within its maximum) and return it."""
    import numba

    n = min(free_cores(), numba.config.NUMBA_NUM_THREADS)
    numba.set_num_threads(n)
    return n
