"""Shared fixtures. Every test process keeps DDS on loopback with its own domain id."""
import os
import random

import pytest

# Set before any rclpy import (the ROS tests import rclpy lazily).
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random(os.getpid()).randint(1, 100)))

from emva_ros.core.params import load_plant_params  # noqa: E402


@pytest.fixture(scope='session')
def paper():
    """The default plant parameters (config/paper.yaml)."""
    return load_plant_params('paper.yaml')
