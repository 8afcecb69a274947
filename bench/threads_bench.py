"""Two yarn relaxations side by side, as ``make -j2`` starts them (numerics/threads.py).

Each run measures the free cores once at its start; two runs started at the same moment
both see every core free and both take them all, and then each parallel region waits for a
descheduled thread. The thread governor looks again between steps and gives back what other
work uses. Printed: the wall time of the pair with every core taken by each (the start-up
race, STITCHMESH_THREADS set to the core count), with the governor (nothing set), and with
one thread each (the floor for two runs on two cores), and the ratios to that floor.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

CONFIG = """
[pipeline]
default_scene = "tube"

[scenes.tube]
input = { generator = "tube", radius = 0.0319, height = 0.064, segments = 20, rings = 4 }
units = "m"
stitch_size = [0.005, 0.004]
stages = ["label", "tessellate", "yarn-gen", "yarn-relax"]
outputs = []
"""


def _tool(name: str) -> str:
    return os.path.join(os.path.dirname(sys.executable), name)


def _prepare(folder: str) -> tuple[str, str]:
    """A tube's yarns (label, tessellate, yarn-gen); returns (config, yarn file)."""
    config = os.path.join(folder, "pipeline.toml")
    with open(config, "w", encoding="utf-8") as fh:
        fh.write(CONFIG)
    files = {s: os.path.join(folder, f"{s}.h5") for s in ("label", "tessellate", "yarn-gen")}
    subprocess.run([_tool("stitchmesh-label"), "--config", config, "-o", files["label"]],
                   check=True, capture_output=True)
    subprocess.run([_tool("stitchmesh-tessellate"), files["label"], "--config", config, "-o",
                    files["tessellate"]], check=True, capture_output=True)
    subprocess.run([_tool("stitchmesh-yarn-gen"), files["tessellate"], "--config", config,
                    "-o", files["yarn-gen"]], check=True, capture_output=True)
    return config, files["yarn-gen"]


def _pair(config: str, yarns: str, folder: str, threads: str | None) -> float:
    """Wall seconds of two yarn-relax runs started together."""
    env = dict(os.environ)
    env.pop("STITCHMESH_THREADS", None)
    if threads is not None:
        env["STITCHMESH_THREADS"] = threads
    t0 = time.perf_counter()
    runs = [subprocess.Popen([_tool("stitchmesh-yarn-relax"), yarns, "--config", config,
                              "--set", "history=false", "-o",
                              os.path.join(folder, f"relaxed-{threads}-{i}.h5")],
                             env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for i in range(2)]
    for r in runs:
        if r.wait() != 0:
            raise RuntimeError("a yarn-relax run failed")
    return time.perf_counter() - t0


def report() -> None:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"two yarn relaxations side by side on {cores} cores (wall seconds of the pair)")
    with tempfile.TemporaryDirectory() as folder:
        config, yarns = _prepare(folder)
        floor = _pair(config, yarns, folder, "1")
        rows = [(f"each takes all {cores} cores (the start-up race)", _pair(config, yarns, folder,
                                                                       str(cores))),
                ("the thread governor (nothing set)", _pair(config, yarns, folder, None)),
                ("one thread each (the floor)", floor)]
    print(f"{'threads':<46} {'seconds':>8} {'x floor':>8}")
    for name, seconds in rows:
        print(f"{name:<46} {seconds:>8.1f} {seconds / floor:>8.2f}")


if __name__ == "__main__":
    report()
