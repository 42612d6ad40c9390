"""The bench's logger in a process of its own (``recorder: process``; the default is a node
in the bench's process).

Its writes then run on the other core, and the loop pays one delivery a millisecond to
another process (emva/batch) instead; on this 2-core machine that was not measurably
faster than the logger in the bench's process (README, Performance), so it is an option:
a logger that fails cannot take the loop down with it. The child is the ``logger``
executable with the bench's logger parameters (a params file in the run folder), in the
same ROS domain, in a session of its own (a Ctrl-C in the terminal reaches the bench,
which stops it after the last message), and told to stop if the bench dies (Linux:
parent-death signal SIGHUP).

The bench waits until it matches every topic the plant, reference and controller publish
before the loop starts (``matched``), and at the end stops it with SIGINT once every
publisher's messages are acknowledged; the logger drains what it received and closes the
bag. Its counts then come from the bag's metadata.yaml.
"""
from __future__ import annotations

import ctypes
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from emva_ros.stop import stop_process
from emva_ros.wire import schema

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child, before exec: SIGHUP when the parent (the bench) dies. (The kernel
    sends it as each of the parent's threads ends, so a signal whose second coming means
    "stop at once", as SIGINT's does, would cut the bag's closing short.)"""
    try:
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGHUP)
    except OSError:  # not Linux: the child outlives a killed bench
        pass


class RecorderProcess:
    """A logger node in a child process, with the in-process logger's ``stats``."""

    def __init__(self, run_dir: Path, parameters: dict[str, Any]) -> None:
        from emva_ros.nodes.logger_node import DEFAULT_TOPICS
        from emva_ros.tools.ros2run import resolve
        self.run_dir = run_dir
        self.parameters = dict(parameters)
        self.topics = list(self.parameters.get('topics') or DEFAULT_TOPICS)
        path = run_dir / 'logger_params.yaml'
        path.write_text(yaml.safe_dump({'logger': {'ros__parameters': self.parameters}}))
        self.log = open(run_dir / 'logger.log', 'w')  # noqa: SIM115 - closed in close()
        self.proc = subprocess.Popen(
            [str(resolve('emva_ros', 'logger')), '--ros-args', '--params-file', str(path)],
            stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True,
            preexec_fn=_die_with_parent if sys.platform.startswith('linux') else None)
        self.returncode: int | None = None
        self._stats: dict[str, Any] | None = None

    @property
    def bag(self) -> Path:
        return Path(self.parameters['output_dir']) / self.parameters['bag_name']

    def alive(self) -> bool:
        return self.proc.poll() is None

    def close(self, timeout: float = 30.0) -> None:
        """Stop it (SIGINT: the logger drains and closes the bag) and read its counts."""
        if self._stats is not None:
            return
        stop_process(self.proc, timeout)
        self.returncode = self.proc.returncode
        self.log.close()
        self._stats = self._read()

    def _read(self) -> dict[str, Any]:
        errors = []
        if self.returncode not in (0, 129, 130, -signal.SIGINT):
            errors.append(f'the logger process ended with status {self.returncode} '
                          f'(its output: {self.run_dir / "logger.log"})')
        meta_file = self.bag / 'metadata.yaml'
        if not meta_file.exists():
            errors.append(f'no {meta_file}: the bag was not closed')
            return {'bags': [str(self.bag)] if self.bag.exists() else [], 'written': 0,
                    'by_topic': {}, 'topics': self.recorded_types(), 'errors': errors}
        meta = yaml.safe_load(meta_file.read_text())['rosbag2_bagfile_information']
        by_topic = {t['topic_metadata']['name']: t['message_count']
                    for t in meta['topics_with_message_count']}
        return {'bags': [str(self.bag)], 'written': meta['message_count'],
                'by_topic': by_topic, 'topics': self.recorded_types(), 'errors': errors}

    def recorded_types(self) -> dict[str, str]:
        types = {schema.absolute(t): m for t, m in schema.TYPES.items()}
        return {t: types[t] for t in self.topics if t in types}

    def stats(self) -> dict[str, Any]:
        """As ``LoggerNode.stats`` (counts only once it has stopped; before: the topics)."""
        if self._stats is None:
            return {'bags': [str(self.bag)], 'written': 0, 'by_topic': {},
                    'topics': self.recorded_types(), 'errors': []}
        return self._stats


def matched(publishers: list[Any], topics: set[str]) -> bool:
    """True once every publisher (rclpy) on one of ``topics`` has a subscriber."""
    return all(p.get_subscription_count() > 0 for p in publishers if p.topic_name in topics)


def wait_matched(nodes: list[Any], topics: set[str], recorder: RecorderProcess,
                 timeout: float = 60.0) -> str | None:
    """Wait (without spinning: nothing is published meanwhile) until the recorder has
    matched the bench's publishers on the topics it records; None, or why not."""
    pubs = [p for n in nodes for p in n.publishers]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if not recorder.alive():
            return (f'the logger process ended at start-up with status '
                    f'{recorder.proc.returncode} (its output: {recorder.run_dir / "logger.log"})')
        if matched(pubs, topics):
            return None
        time.sleep(0.02)
    return f'the logger process did not subscribe within {timeout:.0f} s'
