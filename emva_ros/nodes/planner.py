"""Where a controller node makes its laws' flight plans: in a worker process.

A law's slow set-up (``FlightLaw.prepare``: the plan search and the supply maps, a few
thousand model flights, seconds) is pure Python; made in a thread beside the control loop
it holds the interpreter most of the time, and the loop steps at a fraction of its speed
meanwhile. A ``Planner`` has it made by one worker process (a ``ProcessPoolExecutor`` of
one, spawned: nothing of this process's ROS or thread state is copied) and takes the
result back (``FlightLaw.setup``/``take_setup``: plain data, the same plans to the bit).
One worker serves every node of the interpreter, so its plan caches stay warm between
them as one process's do (a swap to another law of the same settings takes milliseconds).
If the worker dies, the set-up is made here instead, with a warning, and the next one
starts a new worker.

As with every spawned process (Dask's too), the worker imports the main module again: a
script that builds nodes must start them under ``if __name__ == '__main__':`` (the
``ros2 run`` launchers and the tools do). ``mode='thread'`` keeps everything in this
process. Imports no rclpy.
"""
from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from emva_ros.core.flight import FlightLaw

MODES = ('process', 'thread')
ORPHAN_POLL = 0.2  # s: how often the worker checks that its parent lives

_pool: ProcessPoolExecutor | None = None
_pool_lock = threading.Lock()


def set_up(law: FlightLaw) -> dict[str, Any]:
    """(In the worker.) ``law``'s slow set-up, made on this copy of it."""
    law.prepare()
    return law.setup()


def _watch(parent: int) -> None:
    """(The worker's initializer.) End the worker soon after its parent is gone: a parent
    killed (SIGKILL) leaves its workers running, idle for ever, holding the parent's
    stdout and stderr open (a caller that waits for their end would hang)."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(ORPHAN_POLL)
        os._exit(0)
    threading.Thread(target=watch, name='orphan_watch', daemon=True).start()
    import emva_ros.core.laws  # noqa: F401 - what every set-up needs, loaded at the start


def _started() -> None:
    """(In the worker.) Nothing: the worker's start-up (its imports) is what was asked."""


def start() -> None:
    """Start the worker now, without waiting (its start-up, a couple of seconds of
    imports, then overlaps with the caller's own)."""
    _worker().submit(_started)


def _worker() -> ProcessPoolExecutor:
    """The interpreter's planning worker (started by its first task)."""
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ProcessPoolExecutor(max_workers=1,
                                        mp_context=multiprocessing.get_context('spawn'),
                                        initializer=_watch, initargs=(os.getpid(),))
        return _pool


def _drop(pool: ProcessPoolExecutor | None = None) -> ProcessPoolExecutor | None:
    """Forget the worker (``pool``, if it is still the one); return it."""
    global _pool
    with _pool_lock:
        if pool is None or _pool is pool:
            pool, _pool = _pool, None
            return pool
    return None


def stop() -> None:
    """End the worker now, a set-up in progress dropped (at a process's end: exit would
    otherwise wait for it)."""
    pool = _drop()
    if pool is None:
        return
    # no public way to end a busy worker before Python 3.14's terminate_workers
    processes = getattr(pool, '_processes', None) or {}
    for proc in list(processes.values()):
        proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


class Planner:
    """Makes laws' slow set-up, blocking the caller (a node's set-up thread, or its
    constructor) until it is done; a ``ValueError`` of the law's own checks passes on."""

    def __init__(self, mode: str = 'process',
                 warn: Callable[[str], None] | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f'planner: {mode!r} is not one of {list(MODES)}')
        self.mode, self.warn = mode, warn or (lambda _: None)

    def prepare(self, law: FlightLaw) -> None:
        """Do ``law``'s slow set-up (a ``ValveController``'s ``setup``)."""
        if self.mode == 'thread':
            law.prepare()
            return
        pool = _worker()
        try:
            law.take_setup(pool.submit(set_up, law).result())
        except BrokenProcessPool as exc:
            broken = _drop(pool)
            if broken is not None:
                broken.shutdown(wait=False, cancel_futures=True)
            self.warn(f'planner: the planning process ended ({exc}); planning here')
            law.prepare()
