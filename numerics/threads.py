"""How many threads a compiled kernel should use: the cores that are actually free.

``make -j`` runs stages side by side, and a parallel region whose threads outnumber the free
cores waits at every barrier for the thread that was descheduled (measured: 9.3 ms per step
quiet with two threads, 43 ms beside one busy process; one thread there: 12.6 ms). So the count
is the cores this process may run on, less the ones other processes keep busy, measured over a
short window from /proc/stat (Linux; elsewhere the cores it may run on), and at least 1.
STITCHMESH_THREADS overrides it.

The count changes nothing but the speed: every parallel sum in the compiled kernels is taken
over fixed chunks in a fixed order (docs/DETERMINISM.md). OpenBLAS, which numpy and scipy call,
splits a dot product among its threads, so its sums do depend on its thread count:
use_free_cores() and single_blas_thread() hold it to one thread (the stages' BLAS calls are
small vector operations, no slower on one thread).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import time
from collections.abc import Iterator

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
    """Set numba's thread count to free_cores() (within its maximum) and return it; hold the
    BLAS libraries to one thread (set_blas_threads), so results do not depend on either."""
    import numba
    import scipy.linalg  # noqa: F401  (loads scipy's own OpenBLAS, so it is held too)

    set_blas_threads(1)
    n = min(free_cores(), numba.config.NUMBA_NUM_THREADS)
    numba.set_num_threads(n)
    return n


# the thread-count functions of the OpenBLAS builds numpy and scipy bundle (and plain ones)
_BLAS_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                 "openblas_set_num_threads64_", "openblas_set_num_threads")
_BLAS_GETTERS = ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads",
                 "openblas_get_num_threads64_", "openblas_get_num_threads")


def _blas_libraries() -> list[tuple]:
    """(set, get) thread-count functions of every OpenBLAS library this process has loaded
    (from /proc/self/maps: Linux; elsewhere none are found and nothing is changed)."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as fh:
            paths = sorted({line.split(None, 5)[-1].strip() for line in fh
                            if "openblas" in os.path.basename(line.strip()).lower()})
    except OSError:
        return []
    found = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        setter = next((getattr(lib, n) for n in _BLAS_SETTERS if hasattr(lib, n)), None)
        getter = next((getattr(lib, n) for n in _BLAS_GETTERS if hasattr(lib, n)), None)
        if setter is not None and getter is not None:
            setter.restype, getter.restype = None, ctypes.c_int
            found.append((setter, getter))
    return found


def blas_threads() -> list[int]:
    """The thread count of each loaded OpenBLAS library (empty where none is found)."""
    return [int(get()) for _, get in _blas_libraries()]


def set_blas_threads(n: int) -> list[int]:
    """Set every loaded OpenBLAS library to ``n`` threads; returns their former counts."""
    before = []
    for setter, getter in _blas_libraries():
        before.append(int(getter()))
        setter(ctypes.c_int(int(n)))
    return before


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Hold every loaded OpenBLAS library to one thread inside the block (then restore)."""
    libs = _blas_libraries()
    before = [int(get()) for _, get in libs]
    for setter, _ in libs:
        setter(ctypes.c_int(1))
    try:
        yield
    finally:
        for (setter, _), n in zip(libs, before):
            setter(ctypes.c_int(n))


class ThreadGovernor:
    """Keeps a long run's numba thread count at the cores other work leaves free.

    free_cores() is measured once, at the start: two relaxations that ``make -j2`` starts at
    the same moment each see both cores free and take both, and then every parallel region
    waits for a descheduled thread (the collapse measured above). update(), called between
    steps, looks again every ``interval`` seconds: the cores busy over that time, less what
    this process used itself, are other work's; it sets the thread count to the rest (at least
    1, at most numba's maximum) and returns the new count when it changed. It does nothing
    where STITCHMESH_THREADS is set.

    clock, cpu_time, busy_ticks, set_threads: injectable for tests (seconds, this process's
    CPU seconds, {cpu: (idle, total)} ticks, numba.set_num_threads)."""

    def __init__(self, threads: int, interval: float = 2.0, clock=time.monotonic,
                 cpu_time=time.process_time, busy_ticks=None, set_threads=None,
                 maximum: int | None = None) -> None:
        self.threads = threads
        self.interval = interval
        self.clock, self.cpu_time = clock, cpu_time
        self.busy_ticks = busy_ticks or _cpu_times
        self.cpus = allowed_cpus()
        self.enabled = not os.environ.get(ENV_VAR, "").strip()
        if set_threads is None or maximum is None:
            import numba
            set_threads = set_threads or numba.set_num_threads
            maximum = maximum or numba.config.NUMBA_NUM_THREADS
        self.set_threads, self.maximum = set_threads, maximum
        self._mark()

    def _mark(self) -> None:
        self.t, self.cpu = self.clock(), self.cpu_time()
        try:
            self.ticks = self.busy_ticks()
        except (OSError, ValueError, IndexError):
            self.ticks = {}

    def others_busy(self) -> float | None:
        """Cores other processes kept busy since the last look (None: nothing to measure)."""
        wall = self.clock() - self.t
        try:
            now = self.busy_ticks()
        except (OSError, ValueError, IndexError):
            return None
        if wall <= 0 or not now or not self.ticks:
            return None
        busy = 0.0
        for c in self.cpus:
            if c in now and c in self.ticks:
                total = now[c][1] - self.ticks[c][1]
                if total > 0:
                    busy += 1.0 - (now[c][0] - self.ticks[c][0]) / total
        own = (self.cpu_time() - self.cpu) / wall
        return max(0.0, busy - own)

    def update(self) -> int | None:
        if not self.enabled or self.clock() - self.t < self.interval:
            return None
        others = self.others_busy()
        self._mark()
        if others is None:
            return None
        n = max(1, min(self.maximum, len(self.cpus), int(round(len(self.cpus) - others))))
        if n == self.threads:
            return None
        self.threads = n
        self.set_threads(n)
        return n
