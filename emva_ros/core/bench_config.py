"""The bench's configuration files, checked: config/bench.yaml (the run: plant file,
actuator, sensing, speed, cycles, controller) and the nodes' parameter file
(config/nodes.yaml, the --params-file layout). Shared by the bench, the stand and the
studies; no ROS.
"""
from __future__ import annotations

import dataclasses
from typing import Any

from emva_ros.core.controller import CONTROLLER_TYPE
from emva_ros.core.observer import SENSING
from emva_ros.core.params import ConfigError, check_value, read_yaml, resolve_config
from emva_ros.core.reference import EngineSettings
from emva_ros.core.rig import RigSettings
from emva_ros.core.settings import Spec, spec_of

__all__ = ['SETTINGS', 'NODES', 'EXTERNAL', 'EXTERNAL_WAIT', 'load_settings',
           'node_parameters']

EXTERNAL = 'external'
EXTERNAL_WAIT = 120.0  # s of wall time the bench waits for an external controller
SETTINGS = {s.name: s for s in (  # config/bench.yaml's keys; ranges from what they feed
    Spec('parameters', 'nodes.yaml', doc="the nodes' ROS parameters (a --params-file)"),
    dataclasses.replace(spec_of(RigSettings, 'config'), name='plant'),
    spec_of(RigSettings, 'actuator_seed'),
    Spec('sensing', 'sensors', choices=SENSING, doc='what the controller acts on'),
    spec_of(EngineSettings, 'rpm'),
    Spec('cycles', 20, '1', 1, 1_000_000, doc='four-stroke cycles to run'),
    dataclasses.replace(CONTROLLER_TYPE, name='controller',
                        choices=CONTROLLER_TYPE.choices + (EXTERNAL,),
                        doc="a flight law, or 'external': a controller node you start "
                        '(msg_docs/controller_interface.md)'),
    Spec('out', 'runs', doc='results go to <out>/<run name>/'),
    spec_of(RigSettings, 'real_time_factor'),
    Spec('recorder', 'node', choices=('node', 'process'),
         doc="the logger as a node in the bench's process, or in a process of its own"),
)}
NODES = ('plant', 'reference', 'controller', 'logger')


def load_settings(name: str) -> dict[str, Any]:
    """config/bench.yaml, checked: unknown, missing or bad keys name the file and key."""
    path = resolve_config(name)
    raw = read_yaml(path)
    src = str(path)
    if not isinstance(raw, dict):
        raise ConfigError(src, '<top>', 'expected a mapping')
    for key in raw:
        if key not in SETTINGS:
            raise ConfigError(src, key, f'unknown key; allowed: {sorted(SETTINGS)}')
    for key, spec in SETTINGS.items():
        if key not in raw:
            raise ConfigError(src, key, 'missing key')
        raw[key] = check_value(spec, raw[key], src, key)
    raw['source'] = src
    return raw


def node_parameters(name: str) -> dict[str, dict[str, Any]]:
    """The ros__parameters of each bench node from a --params-file style YAML."""
    path = resolve_config(name)
    raw = read_yaml(path)
    out: dict[str, dict[str, Any]] = {n: {} for n in NODES}
    if not isinstance(raw, dict):
        raise ConfigError(str(path), '<top>', 'expected node names at the top')
    for node, body in raw.items():
        if node not in NODES:
            raise ConfigError(str(path), node, f'unknown node; allowed: {list(NODES)}')
        if not isinstance(body, dict) or not isinstance(body.get('ros__parameters'), dict):
            raise ConfigError(str(path), f'{node}.ros__parameters', 'missing mapping')
        out[node] = dict(body['ros__parameters'])
    return out
