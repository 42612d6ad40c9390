"""One point of a study: build the bench it names, run it, return its figures.

``offline`` (the default) runs the core's lockstep loop (``core.simulation``: the same
plant, sensors, observer, controller and event detector as the nodes, no DDS); ``nodes``
runs the ROS bench (``bench`` executable) in a process of its own with a ROS domain of its
own on loopback, and reads its summary. Both score the same events the same way.
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import os
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any, Iterator

import yaml

from emva_ros.core.bench_config import load_settings, node_parameters
from emva_ros.core.events import percentile, unsettled
from emva_ros.core.faults import Faults
from emva_ros.core.flight import ControllerSettings
from emva_ros.core.observer import ObserverSettings
from emva_ros.core.params import PlantParams, to_dict
from emva_ros.core.reference import EngineSettings
from emva_ros.core.sensors import SensorSettings
from emva_ros.core.settings import field_names, from_values
from emva_ros.core.simulation import bench, cycles_duration
from emva_ros.core.spread import Design, load_design
from emva_ros.study.spec import BENCH_SPECS, STAT, Study
from emva_ros.stop import stop_process

__all__ = ['run_point', 'figures', 'PointSetup']

NODE_OF = {EngineSettings: 'reference', ControllerSettings: 'controller',
           ObserverSettings: 'controller', SensorSettings: 'plant', Faults: 'plant'}


class PointSetup:
    """What a point runs: the bench settings, node values, design and actuator."""

    def __init__(self, study: Study, inputs: dict[str, Any]) -> None:
        self.settings = load_settings(study.base)
        self.nodes = node_parameters(self.settings['parameters'])
        self.inputs = {k: v for k, v in inputs.items() if k != 'point'}
        for name, spec in BENCH_SPECS.items():  # the study's value, else the bench file's
            if name in self.inputs:
                self.settings[name] = self.inputs[name]
            self.settings.setdefault(name, spec.default)
        self.values: dict[str, Any] = {'rpm': self.settings['rpm']}
        for node in ('plant', 'reference', 'controller'):
            self.values.update(self.nodes[node])
        self.values.update({k: v for k, v in self.inputs.items() if '.' not in k or
                            k.split('.')[0] not in ('design', 'plant')})
        self.design = with_changes(load_design(self.settings['plant']), self.changes('design'))

    def changes(self, where: str) -> dict[str, dict[str, Any]]:
        """``{section: {key: value}}`` of the inputs named ``<where>.<section>.<key>``."""
        out: dict[str, dict[str, Any]] = {}
        for name, value in self.inputs.items():
            head, _, rest = name.partition('.')
            if head == where:
                section, _, key = rest.partition('.')
                out.setdefault(section, {})[key] = value
        return out

    def truth(self) -> PlantParams:
        """The actuator on the stand: the seed's instance of the design, then plant.*."""
        p = self.design.instance(self.settings['actuator_seed'])
        changes = self.changes('plant')
        return p.replace(**changes) if changes else p

    def model(self) -> PlantParams:
        """The controller's model: the design's nominal actuator, or with ``model: oracle``
        the actuator on the stand (``truth``), as the controller node's ``model``."""
        return self.truth() if self.settings['model'] == 'oracle' else self.design.nominal

    @property
    def rpm(self) -> float:
        return float(self.values['rpm'])


def with_changes(design: Design, changes: dict[str, dict[str, Any]]) -> Design:
    """The design with ``changes`` to its nominal actuator (its spread drawn around it)."""
    if not changes:
        return design
    return Design(design.source, design.nominal.replace(**changes), design.spread)


def run_point(study: Study, inputs: dict[str, Any]) -> dict[str, Any]:
    """Run one point; its inputs, figures, wall time and error (None if it ran)."""
    t0 = time.perf_counter()
    row: dict[str, Any] = dict(inputs)
    try:
        setup = PointSetup(study, inputs)
        events, row['timing_problem'] = (run_offline if study.mode == 'offline' else
                                         run_nodes)(study, setup)
        row.update(figures(events, study.warmup_cycles, study.cycles, study.keep))
        row['error'] = None
    except Exception as exc:  # recorded with the point; the study goes on
        row.update({k: None for k in study.keep}, timing_problem=None)
        last = traceback.extract_tb(exc.__traceback__)[-1]
        row['error'] = f'{type(exc).__name__}: {exc} ({Path(last.filename).name}:{last.lineno})'
    row['wall_s'] = time.perf_counter() - t0
    return row


def run_offline(study: Study, setup: PointSetup) -> tuple[list[dict[str, Any]], str | None]:
    """The point on the core's lockstep loop: its valve events (SI dicts) and why its
    law's flights cannot meet the valve timing (None if they can)."""
    v = setup.values
    engine = from_values(EngineSettings, v)
    sim = bench(setup.truth(), setup.settings['controller'], engine,
                model=setup.model(), settings=from_values(ControllerSettings, v),
                sensing=setup.settings['sensing'], sensors=from_values(SensorSettings, v),
                observer=from_values(ObserverSettings, v),
                period=float(setup.nodes['plant'].get('control_period', 1e-4)))
    sim.plant.faults = from_values(Faults, v)
    why = sim.controller.timing_problem(sim.reference.settings, engine.rpm)
    trace = sim.run(cycles_duration(study.warmup_cycles + study.cycles, setup.rpm))
    return [e.as_dict() for e in trace.events], why


def run_nodes(study: Study, setup: PointSetup) -> tuple[list[dict[str, Any]], str | None]:
    """The point on the ROS bench in a process of its own: its valve events (SI dicts)
    and the bench's timing problem."""
    if setup.changes('plant'):
        raise ValueError('mode nodes: plant.* values (the stand only) need the offline '
                         'mode; use design.* or fault.*')
    with tempfile.TemporaryDirectory(prefix='emva_point_') as tmp:
        d = Path(tmp)
        nodes = {n: {'ros__parameters': dict(p)} for n, p in setup.nodes.items()}
        nodes['controller']['ros__parameters']['model'] = setup.settings['model']
        for cls, node in NODE_OF.items():
            names = set(field_names(cls))
            for k, val in setup.values.items():
                if k in names and k in setup.inputs:
                    nodes[node]['ros__parameters'][k] = val
        plant_file = d / 'plant.yaml'
        raw = to_dict(setup.design.nominal)
        if setup.design.spread.entries:
            raw['spread'] = setup.design.spread.as_dict()
        plant_file.write_text(yaml.safe_dump(raw))
        (d / 'nodes.yaml').write_text(yaml.safe_dump(nodes))
        bench_cfg = {**{k: setup.settings[k] for k in (
            'actuator_seed', 'sensing', 'controller', 'real_time_factor', 'recorder')},
            'parameters': str(d / 'nodes.yaml'), 'plant': str(plant_file),
            'rpm': setup.rpm, 'cycles': study.warmup_cycles + study.cycles, 'out': str(d)}
        (d / 'bench.yaml').write_text(yaml.safe_dump(bench_cfg))
        with ros_domain() as domain:
            env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                       ROS_DOMAIN_ID=str(domain))
            own = None
            if setup.settings['controller'] == 'external':  # the user's controller node
                own = subprocess.Popen(list(study.external), env=env, cwd=Path.cwd(),
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            try:
                done = subprocess.run([sys.executable, '-m', 'emva_ros.tools.bench',
                                       '--config', str(d / 'bench.yaml'), '--name', 'run',
                                       '--quiet'], env=env, capture_output=True, text=True,
                                      timeout=3600)
            finally:
                if own is not None:
                    stop_process(own)
        if done.returncode != 0:
            tail = (done.stderr.strip().splitlines() or ['(no output)'])[-1]
            raise RuntimeError(f'bench exited {done.returncode}: {tail}')
        summary = json.loads((d / 'run' / 'summary.json').read_text())
    return [from_row(e) for e in summary['events']], summary.get('timing_problem')


@contextlib.contextmanager
def ros_domain() -> Iterator[int]:
    """A ROS domain id (1-100) no other point on this machine holds: a lock file per id,
    released when the point ends (or its process dies)."""
    for domain in range(1, 101):
        f = open(Path(tempfile.gettempdir()) / f'emva_ros_domain_{domain}.lock', 'w')
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        try:
            yield domain
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
            f.close()
        return
    raise RuntimeError('no free ROS domain id in 1-100 on this machine')


def from_row(e: dict[str, Any]) -> dict[str, Any]:
    """A bench summary's event row (units in the keys) as the event's SI dict."""
    ms = e['transition_time_ms']
    return {'cycle': e['cycle'], 'kind': e['kind'], 'timing_error_deg': e['timing_error_deg'],
            'transition_time': None if ms is None else ms * 1e-3,
            'landing_velocity': e['landing_velocity_m_s'],
            'seating_velocity': e['seating_velocity_m_s'], 'face_bounces': e['face_bounces'],
            'seat_bounces': e['seat_bounces'], 'energy': e['energy_j'], 'missed': e['missed'],
            'face_bounce_height': e['face_bounce_height_m'],
            'face_bounce_velocity': e['face_bounce_velocity_m_s'], 'settled': e['settled']}


def figures(events: list[dict[str, Any]], warmup: int, cycles: int,
            keep: tuple[str, ...]) -> dict[str, Any]:
    """A point's figures from its valve events after ``warmup`` cycles: median, p95 and
    max of landing and seating speed [m/s], 5-95 % time [ms] and |timing error| [deg];
    energy per cycle [J], failed catches, events and bounces, the p95 of the events'
    face bounce height [mm] (a hold that chatters shows there, not in the count), p95 and
    max of their hardest re-contact with the face [m/s] (0 for an event without), and
    the caught transitions that never came to rest (``unsettled``)."""
    first = min((e['cycle'] for e in events), default=0) + warmup
    scored = [e for e in events if e['cycle'] >= first]

    def values(key: str, scale: float = 1.0, absolute: bool = False) -> list[float]:
        xs = [e[key] * scale for e in scored if e.get(key) is not None]
        return [abs(x) for x in xs] if absolute else xs
    out: dict[str, Any] = {}
    for name, xs in (('landing_{}_m_s', values('landing_velocity')),
                     ('seating_{}_m_s', values('seating_velocity')),
                     ('transition_{}_ms', values('transition_time', 1e3)),
                     ('timing_{}_deg', values('timing_error_deg', absolute=True))):
        for stat, q in zip(STAT, (50, 95, 100)):
            out[name.format(stat)] = percentile(xs, q)
    out['energy_per_cycle_j'] = sum(e['energy'] or 0.0 for e in scored) / cycles
    out['failed_catches'] = sum(bool(e['missed']) for e in scored)
    out['events'] = len(scored)
    out['face_bounces'] = sum(e.get('face_bounces') or 0 for e in scored)
    out['seat_bounces'] = sum(e.get('seat_bounces') or 0 for e in scored)
    out['face_bounce_p95_mm'] = percentile(values('face_bounce_height', 1e3), 95)
    rebound = values('face_bounce_velocity')
    out['face_bounce_velocity_p95_m_s'] = percentile(rebound, 95)
    out['face_bounce_velocity_max_m_s'] = max(rebound, default=None)
    out['unsettled'] = sum(unsettled(e) for e in scored)
    return {k: out[k] for k in keep}
