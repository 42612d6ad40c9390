"""A study file: what a sweep varies, checked before anything runs, and its points.

A study (YAML, see config/studies/) names a base bench configuration and what varies::

    study: robustness          # name (the output folder's default name)
    base: bench.yaml           # bench settings: plant file, sensing, controller, rpm
    mode: offline              # offline (the core's lockstep loop) or nodes (the ROS bench)
    cycles: 30                 # engine cycles per point
    warmup_cycles: 20          # cycles run before the figures are taken (learning)
    seed: 1                    # seeds the random draws (same file + seed: same table)
    grid:                      # every combination of these
      controller: [pid, lqr]
      actuator_seed: {range: [-1, 100]}     # -1 the nominal actuator, 0..99 of the spread
      design.mechanics.k_u: {linspace: [6.0e4, 9.0e4, 4]}
    random:                    # `samples` draws per grid combination
      samples: 2
      plant.loads.disturbance_force: {uniform: [-40.0, 40.0]}
    set:                       # fixed for every point
      fault.supply_scale: 0.8
    keep: [landing_p95_m_s, seating_p95_m_s]   # figures to keep (default: all)
    external: python my_controller.py   # mode nodes, controller 'external': started per
                                        # point in the point's ROS domain, stopped after

Parameter names are those of the parameter spec (msg_docs/parameters.md): the bench's
``controller``, ``sensing``, ``actuator_seed`` and the controller's ``model``; every
reference, controller, sensor, observer and fault parameter by its ROS name (``rpm``,
``pid.bandwidth``, ``sensor.seed``, ``fault.supply_scale``); and the plant file's values
as ``design.<section>.<key>`` (the design: the controller's model and every actuator drawn
from its spread) or ``plant.<section>.<key>`` (the actuator on the stand only: the
controller does not know it unless ``model: oracle``).
"""
from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from emva_ros.core.controller import CONTROLLER_TYPE, MODELS
from emva_ros.core.faults import Faults
from emva_ros.core.flight import ControllerSettings
from emva_ros.core.observer import SENSING, ObserverSettings
from emva_ros.core.params import (ConfigError, config_dir, read_yaml, resolve_config,
                                  specs_of_section)
from emva_ros.core.reference import EngineSettings
from emva_ros.core.rig import RigSettings
from emva_ros.core.sensors import SensorSettings
from emva_ros.core.settings import Spec, spec_of, specs

__all__ = ['Study', 'StudyError', 'load_study', 'parse_study', 'parameter_spec', 'FIGURES']

MODES = ('offline', 'nodes')
TOP_KEYS = ('study', 'base', 'mode', 'cycles', 'warmup_cycles', 'seed', 'grid', 'random',
            'set', 'keep', 'external')
SETTING_CLASSES = (EngineSettings, ControllerSettings, SensorSettings, ObserverSettings, Faults)
FIXED = ('lift',)  # reference values that come from the plant file, not from a study
BENCH_SPECS = {s.name: s for s in (
    Spec('controller', 'pid', choices=CONTROLLER_TYPE.choices + ('external',),
         doc="flight law, or 'external' (mode nodes: the study's external command)"),
    Spec('sensing', 'sensors', choices=SENSING, doc='what the controller acts on'),
    Spec('model', 'nominal', choices=MODELS,
         doc="the controller's model: the design's nominal actuator, or (oracle) the "
         'actuator on the stand (its faults and sensors stay unknown)'),
    spec_of(RigSettings, 'actuator_seed'),
)}
# what the controller is, knows and reads (not what it flies on): the random draws are
# paired across these (``Study.points``)
CONTROLLER_SIDE = frozenset(('controller', 'sensing', 'model',
                             *(x.name for cls in (ControllerSettings, ObserverSettings)
                               for x in specs(cls))))
STAT = ('median', 'p95', 'max')
FIGURES = tuple(  # per point; landing/seating in m/s, transition in ms, timing in deg
    [f'{k}_{s}_{u}' for k, u in (('landing', 'm_s'), ('seating', 'm_s'),
                                 ('transition', 'ms'), ('timing', 'deg')) for s in STAT]
    + ['energy_per_cycle_j', 'failed_catches', 'events', 'face_bounces', 'seat_bounces',
       'face_bounce_p95_mm', 'face_bounce_velocity_p95_m_s', 'face_bounce_velocity_max_m_s',
       'unsettled'])


class StudyError(ValueError):
    """A study file refused before anything runs: ``file: key: reason``."""

    def __init__(self, source: str, key: str, reason: str) -> None:
        super().__init__(f'{source}: {key}: {reason}')
        self.source, self.key, self.reason = source, key, reason


def parameter_spec(name: str) -> Spec | None:
    """The spec of a study parameter name, or None if there is no such parameter."""
    if name in BENCH_SPECS:
        return BENCH_SPECS[name]
    head, _, rest = name.partition('.')
    if head in ('design', 'plant'):
        section, _, key = rest.partition('.')
        section_specs = specs_of_section(section)
        return None if section_specs is None else section_specs.get(key)
    for cls in SETTING_CLASSES:
        for s in specs(cls):
            if s.name == name and name not in FIXED:
                return s
    return None


def known_names() -> list[str]:
    """Every study parameter name (for suggestions)."""
    names = list(BENCH_SPECS)
    for cls in SETTING_CLASSES:
        names += [s.name for s in specs(cls) if s.name not in FIXED]
    for section in ('mechanics', 'contact', 'coil', 'magnet', 'loads', 'solver'):
        names += [f'{w}.{section}.{k}' for w in ('design', 'plant')
                  for k in specs_of_section(section) or {}]
    return names


@dataclass(frozen=True)
class Study:
    """A checked study: its grid axes, random draws and fixed values."""

    name: str
    source: str
    base: str
    mode: str = 'offline'
    cycles: int = 20
    warmup_cycles: int = 0
    seed: int = 0
    grid: dict[str, list[Any]] = field(default_factory=dict)
    random: dict[str, tuple[str, list[Any]]] = field(default_factory=dict)
    samples: int = 1
    fixed: dict[str, Any] = field(default_factory=dict)
    keep: tuple[str, ...] = FIGURES
    external: tuple[str, ...] = ()  # the command that starts an external controller

    @property
    def varied(self) -> list[str]:
        """The names that vary from point to point, grid first."""
        return list(self.grid) + list(self.random)

    def size(self) -> int:
        """Number of points."""
        n = self.samples
        for values in self.grid.values():
            n *= len(values)
        return n

    def points(self) -> list[dict[str, Any]]:
        """Every point's inputs, in a fixed order. The random draws depend only on the
        study seed, the point's inputs other than the controller's (``CONTROLLER_SIDE``:
        its law, settings, observer, sensing and model), and its sample: a rerun or
        another cluster draws the same, and every controller meets the same draws (a
        paired comparison: the same actuator gets the same force whichever law, or gain,
        flies it)."""
        out = []
        combos = itertools.product(*self.grid.values()) if self.grid else [()]
        paired: dict[tuple[Any, ...], int] = {}  # the inputs but the controller's -> key
        for combo in combos:
            others = tuple(v for k, v in zip(self.grid, combo) if k not in CONTROLLER_SIDE)
            key = paired.setdefault(others, len(paired))
            for sample in range(self.samples):
                index = len(out)
                rng = np.random.Generator(np.random.PCG64([self.seed, key, sample]))
                inputs = dict(zip(self.grid, combo))
                for name, (kind, args) in self.random.items():
                    inputs[name] = draw(kind, args, rng, parameter_spec(name))
                out.append({'point': index, **self.fixed, **inputs})
        return out

    def fingerprint(self) -> str:
        """A hash of what determines the results (not the name or the figures kept)."""
        what = {'base': self.base, 'mode': self.mode, 'cycles': self.cycles,
                'external': list(self.external),
                'warmup': self.warmup_cycles, 'seed': self.seed, 'grid': self.grid,
                'random': self.random, 'samples': self.samples, 'fixed': self.fixed}
        if self.random:  # the draws paired across controllers (unpaired folders differ)
            what['draws'] = 'paired'
        return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]


def draw(kind: str, args: list[Any], rng: np.random.Generator, spec: Spec | None) -> Any:
    """One random value of ``kind`` (uniform, normal, choice), typed as ``spec``."""
    if kind == 'choice':
        return args[int(rng.integers(len(args)))]
    value = float(rng.uniform(*args)) if kind == 'uniform' else float(rng.normal(*args))
    if spec is not None and spec.kind is int:
        return int(round(value))
    return value


def load_study(path: str | Path) -> Study:
    """Read and check a study file (a bare name also looks in ``config/studies/``)."""
    p = Path(path)
    if not p.exists() and p.parent == Path('.'):
        p = config_dir() / 'studies' / p
    if not p.exists():
        raise StudyError(str(path), '<file>', 'no such study file')
    try:
        raw = read_yaml(p)
    except ConfigError as exc:
        raise StudyError(str(p), exc.key, exc.reason) from None
    return parse_study(raw, str(p))


def parse_study(raw: Any, source: str = '<study>') -> Study:
    """Check a study mapping; the first problem is raised as ``StudyError``."""
    if not isinstance(raw, dict):
        raise StudyError(source, '<top>', 'expected a mapping')
    for key in raw:
        if key not in TOP_KEYS:
            raise StudyError(source, key, f'unknown key; allowed: {list(TOP_KEYS)}')
    name = raw.get('study', Path(source).stem)
    base = raw.get('base', 'bench.yaml')
    mode = raw.get('mode', 'offline')
    if mode not in MODES:
        raise StudyError(source, 'mode', f'{mode!r} is not one of {list(MODES)}')
    for key, val in (('study', name), ('base', base)):
        if not isinstance(val, str) or not val:
            raise StudyError(source, key, f'expected a non-empty string, got {val!r}')
    cycles = _whole(raw.get('cycles', 20), source, 'cycles', 1)
    warmup = _whole(raw.get('warmup_cycles', 0), source, 'warmup_cycles', 0)
    seed = _whole(raw.get('seed', 0), source, 'seed', 0)
    grid = {k: _grid_values(k, v, source) for k, v in _mapping(raw, 'grid', source).items()}
    rnd = dict(_mapping(raw, 'random', source))
    samples = _whole(rnd.pop('samples', 1), source, 'random.samples', 1)
    random = {k: _random_law(k, v, source) for k, v in rnd.items()}
    fixed = {k: _value(k, v, source, f'set.{k}') for k, v in _mapping(raw, 'set', source).items()}
    for k in fixed:
        if k in grid or k in random:
            raise StudyError(source, f'set.{k}', 'also varied in grid or random')
    both = sorted(set(grid) & set(random))
    if both:
        raise StudyError(source, f'random.{both[0]}', 'also a grid axis')
    keep = raw.get('keep', list(FIGURES))
    if not isinstance(keep, list) or not keep:
        raise StudyError(source, 'keep', f'expected a non-empty list of figures from {FIGURES}')
    for k in keep:
        if k not in FIGURES:
            raise StudyError(source, 'keep', f'unknown figure {k!r}; allowed: {list(FIGURES)}')
    if not resolve_config(base).is_file():
        raise StudyError(source, 'base', f'no such bench settings file {base!r}')
    if mode == 'nodes':
        stand_only = sorted(k for k in [*grid, *random, *fixed] if k.startswith('plant.'))
        if stand_only:
            raise StudyError(source, stand_only[0], 'mode nodes runs the bench from one '
                             'plant file: plant.* values need mode offline (use design.*)')
    external = raw.get('external', '')
    if not isinstance(external, str):
        raise StudyError(source, 'external', f'expected a command line, got {external!r}')
    uses_external = 'external' in grid.get('controller', []) or \
        fixed.get('controller') == 'external' or 'external' in (
            random.get('controller', ('', []))[1])
    if uses_external and (mode != 'nodes' or not external):
        raise StudyError(source, 'external', "controller 'external' needs mode: nodes and "
                         "the command that starts your controller (external: 'python "
                         "my_controller.py'), run in each point's ROS domain")
    return Study(name, source, base, mode, cycles, warmup, seed, grid, random, samples,
                 fixed, tuple(keep), tuple(shlex.split(external)))


def _mapping(raw: dict, key: str, source: str) -> dict:
    body = raw.get(key) or {}
    if not isinstance(body, dict):
        raise StudyError(source, key, f'expected a mapping of parameter names, got {body!r}')
    return body


def _whole(value: Any, source: str, key: str, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        raise StudyError(source, key, f'expected a whole number >= {lo}, got {value!r}')
    return value


def _spec(name: str, source: str, where: str) -> Spec:
    spec = parameter_spec(name)
    if spec is None:
        near = difflib.get_close_matches(name, known_names(), n=3)
        hint = f'; did you mean {", ".join(near)}?' if near else \
            ' (see msg_docs/parameters.md; plant values as design.<section>.<key> or ' \
            'plant.<section>.<key>)'
        raise StudyError(source, where, f'unknown parameter {name!r}{hint}')
    return spec


def _value(name: str, value: Any, source: str, where: str) -> Any:
    spec = _spec(name, source, where)
    why = spec.reason(value)
    if why is not None:
        raise StudyError(source, where, why)
    return spec.coerce(value)


def _grid_values(name: str, body: Any, source: str) -> list[Any]:
    where = f'grid.{name}'
    if isinstance(body, dict):
        if len(body) != 1 or next(iter(body)) not in ('range', 'linspace'):
            raise StudyError(source, where, 'expected a list of values, {range: [start, '
                             'stop]} or {linspace: [start, stop, count]}')
        (kind, args), = body.items()
        numbers = isinstance(args, list) and all(
            isinstance(a, (int, float)) and not isinstance(a, bool) for a in args)
        if kind == 'range':
            if not numbers or len(args) != 2 or not all(isinstance(a, int) for a in args):
                raise StudyError(source, where, f'range: expected [start, stop] whole '
                                 f'numbers, got {args!r}')
            body = list(range(args[0], args[1]))
        else:
            if not numbers or len(args) != 3 or not isinstance(args[2], int):
                raise StudyError(source, where, f'linspace: expected [start, stop, count], '
                                 f'got {args!r}')
            body = [float(v) for v in np.linspace(args[0], args[1], args[2])]
    if not isinstance(body, list):
        raise StudyError(source, where, f'expected a list of values, got {body!r}')
    if not body:
        raise StudyError(source, where, 'empty: a grid axis needs at least one value')
    return [_value(name, v, source, where) for v in body]


def _random_law(name: str, body: Any, source: str) -> tuple[str, list[Any]]:
    where = f'random.{name}'
    if not isinstance(body, dict) or len(body) != 1 or \
            next(iter(body)) not in ('uniform', 'normal', 'choice'):
        raise StudyError(source, where, 'expected {uniform: [lo, hi]}, {normal: [mean, '
                         'std]} or {choice: [values]}')
    (kind, args), = body.items()
    spec = _spec(name, source, where)
    if kind == 'choice':
        if not isinstance(args, list) or not args:
            raise StudyError(source, where, 'choice: expected a non-empty list of values')
        return kind, [_value(name, v, source, where) for v in args]
    if not (isinstance(args, list) and len(args) == 2 and all(
            isinstance(a, (int, float)) and not isinstance(a, bool) for a in args)):
        raise StudyError(source, where, f'{kind}: expected two numbers, got {args!r}')
    lo, hi = float(args[0]), float(args[1])
    if kind == 'uniform':
        if not lo < hi:
            raise StudyError(source, where, f'uniform: empty range [{lo}, {hi}]')
        for v in (lo, hi):
            why = spec.reason(v)
            if why is not None:
                raise StudyError(source, where, why)
    elif hi <= 0:
        raise StudyError(source, where, f'normal: std must be above 0, got {hi}')
    return kind, [lo, hi]
