"""Every topic of the bench and the layout of its messages: the single home of both.

Names are relative (namespace-able). Types are standard messages only (an ament_python
package generates none). A layout says what each array entry of a message means (name,
unit, description); the nodes, the report, the benchmark and the codec read and write
fields by these names, and msg_docs/ carries the tables ``markdown()`` prints (a test
checks them). All values SI; angles on the wire in radians.
"""
from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass
from operator import attrgetter, itemgetter
from typing import Any, Sequence

from emva_ros.core.plant import Impact, Signals
from emva_ros.core.reference import ReferenceSample
from emva_ros.core.sensors import Reading
from emva_ros.wire.cdr import Joints

# -- topics ---------------------------------------------------------------------------
CLOCK = '/clock'                          # rosgraph_msgs/msg/Clock, every clock_period
STATE = 'emva/state'                      # sensor_msgs/msg/JointState, every period
FORCES = 'emva/forces'                    # std_msgs/msg/Float64MultiArray, every period
CONTACTS = 'emva/contacts'                # sensor_msgs/msg/JointState, on each impact
COMMAND = 'emva/command'                  # sensor_msgs/msg/JointState, every period
REFERENCE = 'emva/reference'              # trajectory_msgs/msg/JointTrajectory, per tick
VALVE_EVENTS = 'emva/valve_events'        # std_msgs/msg/String (JSON), per transition
CONTROLLER_EVENTS = 'emva/controller_events'  # std_msgs/msg/String (JSON), per swap
FAULTS = 'emva/faults'                    # std_msgs/msg/String (JSON), per fault
PLANT_INFO = 'emva/plant_info'            # std_msgs/msg/String (JSON), latched, once
SENSORS = 'emva/sensors'                  # sensor_msgs/msg/JointState, every period
BATCH = 'emva/batch'                      # std_msgs/msg/UInt8MultiArray, every clock_period

TYPES = {
    CLOCK: 'rosgraph_msgs/msg/Clock',
    STATE: 'sensor_msgs/msg/JointState',
    FORCES: 'std_msgs/msg/Float64MultiArray',
    CONTACTS: 'sensor_msgs/msg/JointState',
    COMMAND: 'sensor_msgs/msg/JointState',
    REFERENCE: 'trajectory_msgs/msg/JointTrajectory',
    VALVE_EVENTS: 'std_msgs/msg/String',
    CONTROLLER_EVENTS: 'std_msgs/msg/String',
    FAULTS: 'std_msgs/msg/String',
    PLANT_INFO: 'std_msgs/msg/String',
    SENSORS: 'sensor_msgs/msg/JointState',
    BATCH: 'std_msgs/msg/UInt8MultiArray',
}
# the per-period topics the plant also gathers into emva/batch for the logger (wire.batch)
BATCHED = (STATE, SENSORS, FORCES, COMMAND)
LATCHED = (PLANT_INFO,)  # transient local: a late subscriber still gets the last message


def absolute(name: str) -> str:
    """The topic name as recorded without a namespace: '/emva/state'."""
    return name if name.startswith('/') else '/' + name


# -- layouts --------------------------------------------------------------------------
ARRAYS = ('position', 'velocity', 'effort')


@dataclass(frozen=True)
class Column:
    """One array entry: the record field it carries (None: unused, sent as 0), its unit
    and what it is."""

    key: str | None
    unit: str
    doc: str


UNUSED = Column(None, '', '0')


class JointLayout:
    """What each entry of a JointState's (or a trajectory point's) arrays means.

    ``joints`` are the ``name`` (``joint_names``) entries in order; ``arrays`` maps
    'position', 'velocity', 'effort' to one ``Column`` per joint (an array left out is
    sent empty). ``Record`` is a namedtuple of the used columns' keys in wire order.
    """

    def __init__(self, name: str, joints: Sequence[str],
                 arrays: dict[str, Sequence[Column]]) -> None:
        self.name, self.joints = name, tuple(joints)
        self.arrays = {a: tuple(arrays.get(a, ())) for a in ARRAYS}
        for a, cols in self.arrays.items():
            if cols and len(cols) != len(self.joints):
                raise ValueError(f'{name}.{a}: {len(cols)} columns for {len(self.joints)} joints')
        keys = [c.key for a in ARRAYS for c in self.arrays[a] if c.key is not None]
        self.Record = namedtuple(name, keys)  # type: ignore[misc]
        self.sizes = tuple(len(self.arrays[a]) for a in ARRAYS)
        self._dense = all(c.key is not None for a in ARRAYS for c in self.arrays[a])
        flat = [c for a in ARRAYS for c in self.arrays[a]]
        self._pick = _getter([k for k, c in enumerate(flat) if c.key is not None])
        # pack: per array, the record index of each entry (len(keys): the padding 0)
        slots, k = [], 0
        for a in ARRAYS:
            idx = []
            for c in self.arrays[a]:
                idx.append(len(keys) if c.key is None else k)
                k += c.key is not None
            slots.append(_getter(idx))
        self._slots = slots
        self._where = {c.key: (a, i) for a in ARRAYS for i, c in enumerate(self.arrays[a])
                       if c.key is not None}

    def pack(self, record: Sequence[float]) -> tuple[tuple[float, ...], ...]:
        """(position, velocity, effort) of a record (unused entries 0)."""
        if self._dense:
            n1, n2, _ = self.sizes
            return tuple(record[:n1]), tuple(record[n1:n1 + n2]), tuple(record[n1 + n2:])
        padded = (*record, 0.0)
        return tuple(get(padded) for get in self._slots)

    def unpack(self, j: Joints) -> Any:
        """The record of a message's arrays; ``ValueError`` if their sizes differ."""
        got = (len(j.position), len(j.velocity), len(j.effort))
        if got != self.sizes:
            raise ValueError(f'{self.name}: arrays of sizes {got}, expected {self.sizes}')
        if self._dense:
            return self.Record(*j.position, *j.velocity, *j.effort)
        return self.Record._make(self._pick(j.position + j.velocity + j.effort))

    def flat_index(self, key: str) -> int:
        """Index of ``key`` in the flat row [*position, *velocity, *effort]."""
        a, i = self._where[key]
        return sum(self.sizes[:ARRAYS.index(a)]) + i

    def markdown(self) -> str:
        """The layout as a Markdown table (msg_docs)."""
        used = [a for a in ARRAYS if self.arrays[a]]
        lines = ['| entry | ' + ' | '.join(used) + ' |', '|---' * (len(used) + 1) + '|']
        for i, joint in enumerate(self.joints):
            cells = []
            for a in used:
                c = self.arrays[a][i]
                cells.append(c.doc + (f' [{c.unit}]' if c.unit else ''))
            lines.append(f'| {joint} | ' + ' | '.join(cells) + ' |')
        return '\n'.join(lines)


def _getter(indices: list[int]) -> Any:
    """A function taking a sequence to the tuple of its items at ``indices``."""
    if not indices:
        return lambda seq: ()
    if len(indices) == 1:
        i = indices[0]
        return lambda seq: (seq[i],)
    return itemgetter(*indices)


@dataclass(frozen=True)
class Label:
    """One entry of a Float64MultiArray: its label, the core signal it carries, unit, doc."""

    label: str
    signal: str
    unit: str
    doc: str


class ArrayLayout:
    """A Float64MultiArray whose entries are named core signals (one dimension, labelled
    with the comma-separated labels)."""

    def __init__(self, entries: Sequence[Label]) -> None:
        self.entries = tuple(entries)
        self.labels = tuple(e.label for e in entries)
        self.dim_label = ','.join(self.labels)
        self._get = attrgetter(*(e.signal for e in entries))

    def pack(self, signals: Signals) -> tuple[float, ...]:
        """The array's data from the core's signals, in label order."""
        return self._get(signals)

    def index(self, label: str) -> int:
        return self.labels.index(label)

    def markdown(self) -> str:
        lines = ['| index | label | meaning | unit |', '|---|---|---|---|']
        lines += [f'| {i} | {e.label} | {e.doc} | {e.unit} |' for i, e in enumerate(self.entries)]
        return '\n'.join(lines)


STATE_LAYOUT = JointLayout('State', ('armature', 'valve', 'upper_coil', 'lower_coil'), {
    'position': (Column('x_a', 'm', 'x_a'), Column('x_v', 'm', 'x_v'),
                 Column('current_upper', 'A', 'current'),
                 Column('current_lower', 'A', 'current')),
    'velocity': (Column('v_a', 'm/s', 'dx_a/dt'), Column('v_v', 'm/s', 'dx_v/dt'),
                 Column('flux_upper', 'Wb', 'flux linkage'),
                 Column('flux_lower', 'Wb', 'flux linkage')),
    'effort': (Column('magnet_net', 'N', 'net magnetic force on the armature, lower '
                      'minus upper pull'),
               Column('valve_load', 'N', 'gas (eq 18) plus disturbance force on the valve'),
               Column('voltage_upper', 'V', 'applied voltage in the period that ended at '
                      't_k'),
               Column('voltage_lower', 'V', 'applied voltage')),
})

SENSORS_LAYOUT = JointLayout('Sensors', ('armature', 'upper_coil', 'lower_coil', 'supply'), {
    'position': (Column('x_a', 'm', 'armature position as the sensor reports it (filtered, '
                        'noisy, quantized, late)'),
                 Column('current_upper', 'A', 'measured coil current'),
                 Column('current_lower', 'A', 'measured coil current'),
                 Column('supply', 'V', 'measured supply voltage')),
    'effort': (UNUSED, Column('voltage_upper', 'V', 'voltage applied in the period that '
                              'ended at t_k'),
               Column('voltage_lower', 'V', 'voltage applied in that period'), UNUSED),
})

COMMAND_LAYOUT = JointLayout('Command', ('upper_coil', 'lower_coil'), {
    'effort': (Column('voltage_upper', 'V', 'coil voltage to hold from t_k'),
               Column('voltage_lower', 'V', 'coil voltage to hold from t_k')),
})

REFERENCE_LAYOUT = JointLayout('ReferencePoint', (
    'crank', 'valve_lift', 'cylinder_pressure', 'valve_command', 'cycle', 'open_angle',
    'close_angle'), {
    'position': (Column('crank', 'rad', 'crank angle in the 720 deg cycle (0 = gas-exchange '
                        'TDC)'),
                 Column('lift', 'm', 'reference valve lift of the selected profile'),
                 Column('cylinder_pressure', 'Pa', 'cylinder pressure at the valve face'),
                 Column('valve_command', '1', '1 while the valve is commanded open, else 0'),
                 Column('cycle', '1', 'number of completed 720 deg cycles'),
                 Column('open_angle', 'rad', "requested crank angle of the opening's 50 % "
                        'lift (open_deg)'),
                 Column('close_angle', 'rad', "requested crank angle of the closing's 50 % "
                        'lift (close_deg)')),
    'velocity': (Column('crank_speed', 'rad/s', 'crank speed'),
                 Column('lift_rate', 'm/s', 'its rate'), UNUSED, UNUSED, UNUSED, UNUSED,
                 UNUSED),
})

CONTACT_LAYOUT = JointLayout('Contact', ('<surface>',), {
    'velocity': (Column('speed', 'm/s', 'approach speed at the onset, > 0'),)})
SURFACES_DOC = ('`upper_pole` (armature on the closer face), `lower_pole` (armature on the '
                'opener face), `seat` (valve on its seat) or `stem` (armature picking the '
                'valve up as the lash closes)')

FORCES_LAYOUT = ArrayLayout((
    Label('magnet_upper', 'force_upper', 'N',
          'upper (closer) magnet pull, attraction magnitude (eq 4 or 11)'),
    Label('magnet_lower', 'force_lower', 'N', 'lower (opener) magnet pull'),
    Label('spring_upper', 'spring_upper', 'N', 'upper spring on the armature, downward + (eq 16)'),
    Label('spring_lower', 'spring_lower', 'N', 'lower spring on the valve, downward + (eq 15)'),
    Label('stem', 'stem', 'N', 'stem compression force between armature and valve (0: lash '
          'open)'),
    Label('friction', 'friction', 'N', 'guide damping plus oil friction on the valve (eq 17), '
          'downward +'),
    Label('gas', 'gas', 'N', 'gas force on the valve face (eq 18) plus disturbance, downward +'),
    Label('contact_upper', 'contact_upper', 'N', 'contact force at the upper pole face'),
    Label('contact_lower', 'contact_lower', 'N', 'contact force at the lower pole face'),
    Label('contact_seat', 'contact_seat', 'N', 'contact force at the valve seat'),
    Label('accel_armature', 'a_a', 'm/s^2', 'armature acceleration'),
    Label('accel_valve', 'a_v', 'm/s^2', 'valve acceleration'),
    Label('inertia', 'inertia', 'N', 'inertia force -(m_a a_a + m_v a_v) (eq 14)'),
))

LAYOUTS: dict[str, JointLayout | ArrayLayout] = {
    STATE: STATE_LAYOUT, SENSORS: SENSORS_LAYOUT, COMMAND: COMMAND_LAYOUT,
    REFERENCE: REFERENCE_LAYOUT, CONTACTS: CONTACT_LAYOUT, FORCES: FORCES_LAYOUT}


# -- between the core and the wire ----------------------------------------------------
def state_record(s: Signals, applied: tuple[float, float]) -> Any:
    """The /emva/state record (the true state) of the plant's signals and the applied
    voltages."""
    return STATE_LAYOUT.Record(s.x_a, s.x_v, s.current_upper, s.current_lower, s.v_a, s.v_v,
                               s.flux_upper, s.flux_lower, s.magnet_net, s.gas, *applied)


def sensors_record(r: Reading) -> Any:
    """The /emva/sensors record of a sensor reading."""
    return SENSORS_LAYOUT.Record(r.x_a, r.current_upper, r.current_lower, r.supply,
                                 r.voltage_upper, r.voltage_lower)


def reading_of(j: Joints) -> Reading:
    """The core sensor reading of a decoded /emva/sensors message (``ValueError`` if its
    layout is not the schema's)."""
    r = SENSORS_LAYOUT.unpack(j)
    return Reading(r.x_a, r.current_upper, r.current_lower, r.voltage_upper, r.voltage_lower,
                   r.supply)


def signals_of(j: Joints) -> Any:
    """The /emva/state record of a decoded message (``ValueError`` on another layout)."""
    return STATE_LAYOUT.unpack(j)


def reference_point(s: ReferenceSample) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(positions, velocities) of one trajectory point from a core reference sample."""
    pos, vel, _ = REFERENCE_LAYOUT.pack(REFERENCE_LAYOUT.Record(
        math.radians(s.crank_deg), s.lift, s.cylinder_pressure, 1.0 if s.valve_open else 0.0,
        float(s.cycle), math.radians(s.open_deg), math.radians(s.close_deg),
        s.rpm * math.pi / 30.0, s.lift_rate))
    return pos, vel


def reference_sample(point: Joints) -> ReferenceSample:
    """The core reference sample of one decoded trajectory point (``ValueError`` if its
    layout is not the reference's)."""
    crank, lift, p_cyl, command, cycle, opens, closes, speed, rate = \
        REFERENCE_LAYOUT.unpack(point)
    return ReferenceSample(point.stamp_ns * 1e-9, speed * 30.0 / math.pi, math.degrees(crank),
                           int(cycle), command > 0.5, lift, rate, p_cyl, math.degrees(opens),
                           math.degrees(closes))


def contact_arrays(impact: Impact) -> tuple[list[str], list[float]]:
    """(name, velocity) of the /emva/contacts message of one impact."""
    return [impact.surface], [impact.speed]


def contact_of(name: Sequence[str], velocity: Sequence[float]) -> tuple[str, float]:
    """(surface, approach speed [m/s]) of a /emva/contacts message."""
    if len(name) != 1 or len(velocity) != 1:
        raise ValueError(f'{CONTACTS}: expected one name and one velocity')
    return name[0], float(velocity[0])
