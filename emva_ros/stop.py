"""SIGINT and SIGTERM as a stop request, for every executable (no ROS needed).

``with StopSignals() as stop:`` replaces both signals' handlers: the first signal sets
``stop.signum`` (a spin loop checks ``stop.requested`` and winds down: bag closed, summary
written) or, with ``interrupt=True``, raises ``Stopped`` in the main thread (for loops that
block, such as a sweep waiting on Dask); a second signal raises ``Stopped`` at once, so a
stuck drain cannot hold the process. SIGHUP (the parent is gone) is a stop request too,
but repeats of it never stop at once. ``stop.exit_code`` is 128 + the signal (130 for
SIGINT, 143 for SIGTERM, 129 for SIGHUP), or 0 if none came. The old handlers come back on exit.
``stop_process`` stops a child process the same way from the parent's side.
"""
from __future__ import annotations

import signal
import subprocess
from types import FrameType
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)
# SIGHUP: the parent went away (a bench's logger process gets it from the kernel, once per
# thread of the dying parent): a stop request that repeats never turn into "at once"
GENTLE = (signal.SIGHUP,)


class Stopped(KeyboardInterrupt):
    """A stop signal asked the program to end now."""


class StopSignals:
    """SIGINT/SIGTERM as a stop request; see the module docstring."""

    def __init__(self, interrupt: bool = False) -> None:
        self.interrupt = interrupt
        self.signum: int | None = None
        self._old: dict[int, Any] = {}

    def __enter__(self) -> 'StopSignals':
        self._old = {s: signal.signal(s, self._on_signal) for s in SIGNALS + GENTLE}
        return self

    def __exit__(self, *exc: object) -> None:
        for s, handler in self._old.items():
            signal.signal(s, handler)

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        first = self.signum is None
        if first:
            self.signum = signum
        if signum in GENTLE:
            if self.interrupt and first:
                raise Stopped(signal.Signals(signum).name)
            return
        if self.interrupt or not first:
            raise Stopped(signal.Signals(signum).name)

    @property
    def requested(self) -> bool:
        """True once a stop signal has come."""
        return self.signum is not None

    @property
    def exit_code(self) -> int:
        """128 + the signal number (130 SIGINT, 143 SIGTERM), or 0."""
        return 0 if self.signum is None else 128 + self.signum


def stop_process(proc: subprocess.Popen, timeout: float = 10.0,
                 signum: int = signal.SIGINT) -> bool:
    """Stop a child as a terminal's Ctrl-C would: ``signum`` (SIGINT; it winds down: a bag
    closed), SIGKILL if it has not exited after ``timeout`` [s]. True if it stopped on the
    signal (or had already exited), False if it had to be killed."""
    if proc.poll() is not None:
        return True
    proc.send_signal(signum)
    try:
        proc.wait(timeout=timeout)
        return True
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return False
