"""Interruption at safe points. SIGINT and SIGTERM only set a flag; long loops and every
atomic write call :func:`check`, which raises :class:`Interrupted` there, so compiled kernels
are never torn by an exception raised inside them and no half-written file is renamed into
place. A second signal interrupts at once. Imports nothing of stitchmesh."""

from __future__ import annotations

import signal

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_pending: int | None = None


class Interrupted(BaseException):
    """A run stopped by a signal; ``exit_code`` is 128 + the signal number (130, 143)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.exit_code = 128 + signum


def _handler(signum, frame) -> None:
    global _pending
    if _pending is not None:
        raise Interrupted(signum)
    _pending = signum


def install() -> None:
    """Route SIGINT and SIGTERM to the flag (main thread only). Installing again keeps a signal
    that already arrived (one sent while the stage's modules were still being imported)."""
    for sig in SIGNALS:
        signal.signal(sig, _handler)


def uninstall() -> None:
    """Back to Python's default handlers, the flag cleared."""
    global _pending
    _pending = None
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def ignore_further() -> None:
    """Ignore SIGINT and SIGTERM from now on: a run that has stopped and cleaned up exits with
    its code even if another signal arrives while the interpreter shuts down."""
    for sig in SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def pending() -> int | None:
    """The signal number that arrived, or None."""
    return _pending


def pending_name() -> str:
    return signal.Signals(_pending).name if _pending is not None else ""


def check() -> None:
    """Raise Interrupted if a signal arrived since install()."""
    if _pending is not None:
        raise Interrupted(_pending)
