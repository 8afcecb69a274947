"""Run one stage command and keep its run record: ``python -m stitchmesh.timed RECORD LOG --
COMMAND ...`` runs COMMAND, copies its stderr to the terminal and to LOG, and writes RECORD
(JSON: the command, exit status, wall seconds, the child's peak resident memory in bytes, when
it started), whatever the outcome, so a batch report can say what each stage cost and why one
failed. It exits with the command's status. SIGINT and SIGTERM sent to the process group
reach the command itself (which removes its partial outputs); this wrapper waits for it and
notes the signal in the record.

Works for any program that stands in for a stage: it measures the process, not our code.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time


def _peak_child_bytes() -> int:
    """The peak resident set of the largest finished child (Linux reports KiB)."""
    kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return int(kib) * (1 if sys.platform == "darwin" else 1024)


def write_record(path: str, record: dict) -> None:
    """Write ``record`` as JSON to ``path`` atomically."""
    # (not formats.atomic: importing stitchmesh.formats loads h5py, a second per stage run)
    folder = os.path.dirname(path) or "."
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.{os.getpid()}.",
                               suffix=".tmp", dir=folder)   # two runs of one folder at once
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(record, fh, indent=1, sort_keys=True)
            fh.write("\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


def run(record_path: str, log_path: str, command: list[str]) -> int:
    """Run ``command`` (argv), teeing its stderr into ``log_path``; returns its exit status."""
    os.makedirs(os.path.dirname(log_path) or ".", exist_ok=True)
    started = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    t0 = time.perf_counter()
    received: list[int] = []
    with open(log_path, "wb") as log:
        try:
            child = subprocess.Popen(command, stderr=subprocess.PIPE)
        except OSError as exc:
            message = f"stitchmesh.timed: cannot run {command[0]}: {exc.strerror}\n"
            log.write(message.encode())
            sys.stderr.write(message)
            write_record(record_path, {"command": command, "exit": 127, "seconds": 0.0,
                                       "peak_memory_bytes": 0, "started": started,
                                       "signal": None})
            return 127

        def note(signum, _frame):
            # the command shares our process group, so Ctrl-C and make's signals reach it
            # too; passing them on would be a second signal, which stops it without cleaning up
            received.append(signum)

        old = {s: signal.signal(s, note) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            assert child.stderr is not None
            for chunk in iter(lambda: child.stderr.read1(65536), b""):
                log.write(chunk)
                log.flush()
                sys.stderr.buffer.write(chunk)
                sys.stderr.buffer.flush()
            code = child.wait()
        finally:
            for s, h in old.items():
                signal.signal(s, h)
    write_record(record_path, {"command": command, "exit": code if code >= 0 else 128 - code,
                               "seconds": round(time.perf_counter() - t0, 3),
                               "peak_memory_bytes": _peak_child_bytes(), "started": started,
                               "signal": signal.Signals(received[0]).name if received else None})
    return code if code >= 0 else 128 - code


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) < 4 or argv[2] != "--" or argv[0] in ("-h", "--help"):
        print("usage: python -m stitchmesh.timed RECORD.json LOG -- COMMAND [ARG ...]\n"
              "runs COMMAND, its stderr copied to LOG, and writes its run record (exit status, "
              "seconds, peak memory) to RECORD.json", file=sys.stderr)
        return 0 if argv[:1] in (["-h"], ["--help"]) else 2
    return run(argv[0], argv[1], argv[3:])


if __name__ == "__main__":
    sys.exit(main())
