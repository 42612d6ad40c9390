"""Typed, immutable plant parameters, loaded from YAML and checked.

Every field carries its SI unit and its allowed range in its ``Spec`` (core.settings);
``load_plant_params`` refuses a file with a missing, unknown, mistyped, non-finite
or out-of-range value, naming the file and the dotted key.
"""
from __future__ import annotations

import dataclasses
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import yaml

from emva_ros.core.settings import Spec, setting, specs


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads YAML 1.2 floats such as ``2e7`` (PyYAML wants ``2.0e+7``)."""


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^(?=[-+]?\.?[0-9])[-+]?(?:[0-9][0-9_]*)?(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)?$|^[-+]?\.(?:inf|Inf|INF)$'
               r'|^\.(?:nan|NaN|NAN)$'),
    list('-+0123456789.'))


class ConfigError(ValueError):
    """A configuration file or value that cannot be used; the message names file and key."""

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source, self.key, self.reason = source, key, reason
        super().__init__(f'{source}: {key}: {reason}')


def _p(unit: str, lo: float | None = None, hi: float | None = None, *,
       lo_open: bool = False, doc: str = '') -> Any:
    """A required numeric field with unit and range [lo, hi] (lo excluded when ``lo_open``);
    unit '1' marks a whole number."""
    return setting(unit=unit, lo=lo, hi=hi, lo_open=lo_open, doc=doc,
                   kind=int if unit == '1' else float)


def _choice(*choices: str, doc: str = '') -> Any:
    return setting(choices=choices, doc=doc)


def _flag(doc: str = '') -> Any:
    return setting(doc=doc, kind=bool)


@dataclass(frozen=True)
class Mechanics:
    """2-DOF mechanics, eqs (20)-(23), Tables 1-2."""

    m_a: float = _p('kg', 0, lo_open=True, doc='armature mass, Table 1')
    m_v: float = _p('kg', 0, lo_open=True, doc='valve mass, Table 1')
    k_u: float = _p('N/m', 0, lo_open=True, doc='upper (actuator) spring, Table 2')
    k_l: float = _p('N/m', 0, lo_open=True, doc='lower (valve) spring, Table 2')
    k_m: float = _p('N/m', 0, lo_open=True, doc='armature-valve stem stiffness, Table 2')
    c_m: float = _p('N s/m', 0, doc='armature-valve damping, Table 2')
    c_l: float = _p('N s/m', 0, doc='valve-guide damping, Table 2')
    lift: float = _p('m', 0, 0.05, lo_open=True, doc='valve lift, Table 2')
    lash: float = _p('m', 0, 0.002, doc='armature-valve lash with the valve seated')
    preload_force: float = _p('N', 0, lo_open=True,
                              doc='force of each spring at mid-stroke rest (eqs 15-16)')

    @property
    def moving_mass(self) -> float:
        """Armature and valve moving together in flight, m_a + m_v [kg]."""
        return self.m_a + self.m_v


@dataclass(frozen=True)
class Contact:
    """Hunt-Crossley contacts F = k p (1 + alpha dp/dt): armature on either pole face, valve
    on its seat. alpha ~ 3 (1 - e) / (2 v) for a restitution e at impact speed v."""

    face_stiffness: float = _p('N/m', 1e5, 1e10, doc='armature on a pole face: stiffness k')
    face_alpha: float = _p('s/m', 0, 100, doc='armature on a pole face: damping alpha')
    seat_stiffness: float = _p('N/m', 1e5, 1e10, doc='valve head on its seat: stiffness k')
    seat_alpha: float = _p('s/m', 0, 100, doc='valve head on its seat: damping alpha')


@dataclass(frozen=True)
class Coil:
    """Coil electrics and driver, eqs (5)-(6), Table 1. Both coils are alike."""

    resistance: float = _p('ohm', 0, lo_open=True, doc='R, Table 1')
    supply_voltage: float = _p('V', 0, 1000, lo_open=True, doc='V_app, Table 1')
    bidirectional: bool = _flag('full H-bridge (current may reverse); else half bridge')


@dataclass(frozen=True)
class Magnet:
    """Both magnetic models' constants (eqs 2, 4, 7, 8, 11); ``model`` picks one."""

    model: str = _choice('inverse_square', 'saturating', doc='magnetic model')
    k_ka: float = _p('N m^2/A^2', 0, lo_open=True, doc='eq (4) K_ka')
    k_kb: float = _p('m', 0, lo_open=True, doc='eq (4) K_kb, residual gap')
    leakage_inductance: float = _p('H', 0, doc='eq (7) leakage, gap-independent')
    lambda_s: float = _p('Wb', 0, lo_open=True, doc='eq (8) saturated flux linkage')
    c1: float = _p('m/A', 0, lo_open=True, doc='eq (8) c_1')
    c2: float = _p('m', 0, lo_open=True, doc='eq (8) c_2 (residual gap: c_2 - x = c2 + gap)')
    c3: float = _p('1/A', 0, doc='eq (8) c_3 (leakage)')
    b_s: float = _p('T', 0, lo_open=True, doc='eq (2) B_s')
    h_s: float = _p('m/A', 0, lo_open=True, doc='eq (2) h_s')
    pole_area: float = _p('m^2', 0, lo_open=True, doc='pole-face area, for eq (9)')
    pm_bias_current: float = _p('A', 0, 1000, doc='permanent-magnet MMF as coil amperes')


@dataclass(frozen=True)
class Loads:
    """Friction (eq 17), gas force (eq 18) and a disturbance on the valve."""

    oil_viscosity: float = _p('Pa s', 0, 10, doc='gamma, eq (17)')
    guide_diameter: float = _p('m', 0, lo_open=True, doc='d_g, Table 1')
    guide_length: float = _p('m', 0, lo_open=True, doc='L_g, Table 1')
    guide_clearance: float = _p('m', 0, lo_open=True, doc='h, Table 1')
    valve_face_diameter: float = _p('m', 0, 0.2, lo_open=True, doc='d_fac, eq (18)')
    port_pressure: float = _p('Pa', 0, 1e7, doc='p_v, eq (18)')
    gas_lift_scale: float = _p('m', 0, 0.05, lo_open=True,
                               doc='lift over which the pressure difference collapses')
    disturbance_force: float = _p('N', -1e4, 1e4, doc='constant force on the valve (+ opens)')


@dataclass(frozen=True)
class Solver:
    """RK4 inside each control period: ``substeps`` steps, or ``contact_substeps`` in a
    period where a pole face or the seat may close or is closed and moving."""

    substeps: int = _p('1', 1, 1000, doc='RK4 steps per control period')
    contact_substeps: int = _p('1', 1, 1000, doc='RK4 steps per period near a contact')
    near_gap: float = _p('m', 0, 1e-3, doc='a gap this close (beyond the travel at the '
                         'present speed in a period) counts as near')
    moving_speed: float = _p('m/s', 0, 10, doc='a closed contact moving faster than this '
                             'counts as an impact in progress')


@dataclass(frozen=True)
class PlantParams:
    """Everything the plant needs, with derived geometry as properties."""

    mechanics: Mechanics
    contact: Contact
    coil: Coil
    magnet: Magnet
    loads: Loads
    solver: Solver

    @property
    def stem_precompression(self) -> float:
        """Stem compression at mid-stroke rest [m]: preload / K_m."""
        m = self.mechanics
        return m.preload_force / m.k_m

    @property
    def stroke(self) -> float:
        """Armature travel between the pole faces [m] giving ``lift`` at full open.

        Closed: valve seated, stem relaxed with gap ``lash``. Open: armature on the lower
        face, valve held by the stem against the lower spring (static).
        """
        m = self.mechanics
        ratio = m.k_m / (m.k_m + m.k_l)
        return 2.0 * (m.lift + self.stem_precompression + m.lash) / (1.0 + ratio)

    @property
    def seat_position(self) -> float:
        """Valve position at the seat [m, downward from rest]."""
        return self.stem_precompression + self.mechanics.lash - 0.5 * self.stroke

    @property
    def friction_coefficient(self) -> float:
        """Viscous coefficient of eq (17) [N s/m]: gamma pi d_g L_g / h."""
        lo = self.loads
        return lo.oil_viscosity * math.pi * lo.guide_diameter * lo.guide_length / lo.guide_clearance

    @property
    def face_area(self) -> float:
        """Valve face area of eq (18) [m^2]."""
        return 0.25 * math.pi * self.loads.valve_face_diameter ** 2

    def replace(self, **sections: Mapping[str, Any]) -> 'PlantParams':
        """A copy with some fields changed, e.g. ``replace(mechanics={'c_l': 0})``; checked."""
        raw = to_dict(self)
        for name, changes in sections.items():
            if name not in raw:
                raise ConfigError('<replace>', name, f'unknown section; allowed: {sorted(raw)}')
            raw[name] = {**raw[name], **changes}
        return from_dict(raw, '<replace>')


_CLASSES = {'mechanics': Mechanics, 'contact': Contact, 'coil': Coil, 'magnet': Magnet,
            'loads': Loads, 'solver': Solver}


def check_value(spec: Spec, value: Any, source: str, key: str) -> Any:
    """Check one value against its spec; return it converted, or raise ``ConfigError``."""
    why = spec.reason(value)
    if why is not None:
        raise ConfigError(source, key, why)
    return spec.coerce(value)


def _section(cls: type, raw: Any, source: str, name: str) -> Any:
    if not isinstance(raw, Mapping):
        raise ConfigError(source, name, f'expected a mapping, got {type(raw).__name__}')
    fields = {s.name: s for s in specs(cls)}
    unknown = sorted(set(raw) - set(fields))
    if unknown:
        raise ConfigError(source, f'{name}.{unknown[0]}', f'unknown key; allowed: {sorted(fields)}')
    values = {}
    for fname, spec in fields.items():
        if fname not in raw:
            raise ConfigError(source, f'{name}.{fname}', 'missing key')
        values[fname] = check_value(spec, raw[fname], source, f'{name}.{fname}')
    return cls(**values)


def _check_consistency(p: PlantParams, source: str) -> None:
    m, s = p.mechanics, p.stroke
    if m.preload_force <= m.k_u * 0.5 * s:
        raise ConfigError(source, 'mechanics.preload_force',
                          f'must exceed k_u * stroke / 2 = {m.k_u * 0.5 * s:.1f} N so the upper '
                          'spring stays compressed at full open')
    if m.preload_force + m.k_l * p.seat_position <= 0:
        raise ConfigError(source, 'mechanics.preload_force',
                          'too small: the lower spring would not hold the valve on its seat')
    if p.magnet.pm_bias_current > 0 and not p.coil.bidirectional:
        raise ConfigError(source, 'coil.bidirectional',
                          'must be true with magnet.pm_bias_current > 0 (release needs '
                          'reverse current)')


def specs_of_section(name: str) -> dict[str, Spec] | None:
    """The specs of a plant file section by field name (None: no such section)."""
    cls = _CLASSES.get(name)
    return None if cls is None else {s.name: s for s in specs(cls)}


def from_dict(raw: Any, source: str = '<dict>') -> PlantParams:
    """Build and check ``PlantParams`` from a nested mapping (YAML layout); a ``spread``
    section is read by ``core.spread``."""
    if not isinstance(raw, Mapping):
        raise ConfigError(source, '<top>', 'expected a mapping of sections')
    unknown = sorted(set(raw) - set(_CLASSES) - {'spread'})
    if unknown:
        raise ConfigError(source, unknown[0], f'unknown section; allowed: {sorted(_CLASSES)}')
    missing = sorted(set(_CLASSES) - set(raw))
    if missing:
        raise ConfigError(source, missing[0], 'missing section')
    params = PlantParams(**{n: _section(c, raw[n], source, n) for n, c in _CLASSES.items()})
    _check_consistency(params, source)
    return params


def to_dict(params: PlantParams) -> dict[str, dict[str, Any]]:
    """The nested-mapping form of ``params`` (inverse of ``from_dict``)."""
    return {n: dataclasses.asdict(getattr(params, n)) for n in _CLASSES}


def read_yaml(path: str | Path) -> Any:
    """Read a YAML file; a missing or malformed file is a ``ConfigError`` naming it."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(str(path), '<file>', f'cannot read: {exc.strerror or exc}') from None
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f'line {mark.line + 1}' if mark else '<file>'
        raise ConfigError(str(path), where, f'bad YAML: {getattr(exc, "problem", exc)}') from None


def config_dir() -> Path:
    """Where bare config names resolve: the installed ``share/emva_ros/config`` found
    through the ament index (a sourced workspace, AMENT_PREFIX_PATH), else the one this
    interpreter's prefix installed (a venv run without any set-up), else the source
    tree's ``config/``."""
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory('emva_ros')) / 'config')
    except Exception:  # noqa: BLE001 - no ament index here: try the others
        pass
    candidates += [Path(sys.prefix) / 'share' / 'emva_ros' / 'config',
                   Path(__file__).resolve().parents[2] / 'config']
    return next((c for c in candidates if (c / 'paper.yaml').is_file()), candidates[-1])


def resolve_config(name: str | Path) -> Path:
    """A config path as given, or a bare name looked up in ``config_dir()``."""
    path = Path(name)
    if path.exists() or path.parent != Path('.'):
        return path
    return config_dir() / path


def load_plant_params(path: str | Path = 'paper.yaml') -> PlantParams:
    """Load plant parameters from a YAML file (bare names resolve in ``config/``)."""
    path = resolve_config(path)
    return from_dict(read_yaml(path), str(path))
