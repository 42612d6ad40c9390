"""Shared fixtures. Every test process keeps DDS on loopback with its own domain id."""
import fcntl
import os
import random
from pathlib import Path

import pytest

# Set before any rclpy import (the ROS tests import rclpy lazily).
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random(os.getpid()).randint(1, 100)))

from emva_ros.core.params import load_plant_params  # noqa: E402


@pytest.fixture(scope='session')
def paper():
    """The default plant parameters (config/paper.yaml)."""
    return load_plant_params('paper.yaml')


SHM = Path('/dev/shm')


def _fastdds_files() -> set[str]:
    return {p.name for p in SHM.glob('*fastdds_*')} if SHM.is_dir() else set()


def _unheld(lock: Path) -> bool:
    """True if no live process holds the Fast DDS liveness lock (an ``_el`` file): its
    owner flock()s it for as long as it lives."""
    try:
        fd = os.open(lock, os.O_RDWR)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


@pytest.fixture(scope='session', autouse=True)
def fastdds_shm_cleanup():
    """Processes the tests kill (SIGKILL, timeouts) leave Fast DDS shared memory behind.
    After the session, remove what the session created and no live process holds (as
    ``fastdds shm clean`` does), so test runs do not fill /dev/shm."""
    before = _fastdds_files()
    yield
    for name in sorted(_fastdds_files() - before):
        if not name.endswith('_el') or not _unheld(SHM / name):
            continue
        base = name[:-3]
        for leftover in (name, base, f'sem.{base}_mutex'):
            if leftover in before:
                continue
            try:
                (SHM / leftover).unlink()
            except OSError:
                pass
