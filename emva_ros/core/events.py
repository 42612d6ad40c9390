"""Valve-event detection: one record per commanded transition, from the true plant's samples.

Measured the same way whatever the controller (SI; angles in crank degrees; the full
definitions are in msg_docs/valve_events.md):

* A record opens at the edge of the open command or, if the valve moves first (a
  controller that advances its release to be on time), when the lift crosses half its
  travel (``DEPARTURE``) toward the other end, its earlier crossings found in the samples
  before: a rebound, however high, is not a transition. ``command_time``,
  ``command_crank_deg``: the edge;
  ``requested_deg``: the crank angle at which the lift should cross half the full lift
  (the reference's ``open_deg`` or ``close_deg``).
* ``motion_start``, ``t5``, ``t50``, ``t95``: the lift crosses 1, 5, 50, 95 % of the full
  lift (closing: 95 % first); ``transition_time`` = |t95 - t5|.
* ``timing_error_deg``: crank angle at the 50 % crossing minus ``requested_deg``.
* ``landing_velocity``: the armature's approach speed at its first contact with the target
  pole face (lower on opening, upper on closing); ``arrival_time`` when.
* ``seating_velocity`` (closings): the valve's approach speed at its first seat contact.
* ``face_bounces`` / ``seat_bounces``: new contacts after a separation of at least
  ``BOUNCE_HEIGHT`` seen in the period samples; ``face_bounce_height`` /
  ``seat_bounce_height`` the largest separation between two contacts, or still open but
  turned back toward the face when the record closes; the next transition's departure,
  which no contact ends, is not a bounce. ``face_bounce_velocity`` /
  ``seat_bounce_velocity``: the largest approach speed of the contacts after the first
  (the hold's magnet can drive a rebound back harder than the landing).
* ``settled``: the armature came to rest on its target face (and, closing, the valve on
  its seat) before the next transition: within ``BOUNCE_HEIGHT`` of it for ``settle``
  after its first contact. A hold that never does (it chatters, or lets its armature
  go) is not settled; its record stays open to the next transition, so no contact of
  the hold is lost.
* ``energy`` (electrical input, integral of V i of both coils), ``copper_loss`` (R i^2),
  ``magnet_work`` (the magnets' pull times the armature's speed), from the previous
  record's close (the run's start for the first) to this one's: every joule of the run is
  in exactly one event, so the holding between transitions is counted too.
* ``missed``: the catch failed: no target-face contact by the close of the record, or the
  flight turned back before its first contact (its gap to the target face grew by more
  than ``TURN_BACK`` above the least gap reached: a catch the hold then pulls in is still
  a failed one); ``failure`` says which.
* A record closes when it has settled, or when the next one opens.
"""
from __future__ import annotations

import copy
import math
from array import array
from collections import deque
from dataclasses import asdict, dataclass, field
from typing import Iterable, NamedTuple

import numpy as np

from emva_ros.core.plant import Impact

BOUNCE_HEIGHT = 5e-6  # m: a separation a position sensor resolves (2.4 um quantum)
# of the full lift: a valve that has moved this far has begun its transition. 5 % until
# now: the open loop's 1.66 m/s landings rebound 0.58 mm, 7 % of the lift, and opened the
# next transition's record 57 ms early at 600 rpm (a failed closing that never was)
DEPARTURE = 0.5
HISTORY = 0.015  # s of samples kept to find a departure's earlier crossings (more than a
#                 flight from its motion start to its 50 % point takes)
TURN_BACK = 5e-5  # m: a flight that falls back this far short of the face has failed
LEVELS = ((0.01, 'motion_start'), (0.05, 't5'), (0.5, 't50'), (0.95, 't95'))


class Sample(NamedTuple):
    """What the detector reads each control period (a NamedTuple: built every period):
    the plant at ``t``, the end of the period, and the crank angle at that instant; the
    open command in force over the period, read at its start (``command_t``,
    ``command_deg``)."""

    t: float
    crank_deg: float
    rpm: float
    cycle: int
    valve_open: bool       # the command
    lift: float            # valve lift [m]
    lift_ref: float        # reference lift [m]
    gap_upper: float
    gap_lower: float
    current_upper: float
    current_lower: float
    energy: float          # cumulative electrical energy into both coils [J]
    copper_loss: float     # cumulative R i^2 integral, both coils [J]
    magnet_work: float     # cumulative work of the magnets' pull on the armature [J]
    open_deg: float        # requested crank angle of the opening's 50 % lift
    close_deg: float       # requested crank angle of the closing's 50 % lift
    command_t: float       # when the command was read (the period's start) [s]
    command_deg: float     # the crank angle then


@dataclass
class ValveEvent:
    """One transition's measurements (see the module docstring)."""

    cycle: int
    kind: str  # 'opening' or 'closing'
    command_time: float | None  # None until the command edge comes (the valve moved first)
    command_crank_deg: float | None
    requested_deg: float
    rpm: float
    motion_start: float | None = None
    t5: float | None = None
    t50: float | None = None
    t95: float | None = None
    transition_time: float | None = None
    timing_error_deg: float | None = None
    arrival_time: float | None = None
    landing_velocity: float | None = None
    seating_time: float | None = None
    seating_velocity: float | None = None
    face_bounces: int = 0
    face_bounce_height: float = 0.0
    seat_bounces: int = 0
    seat_bounce_height: float = 0.0
    face_bounce_velocity: float = 0.0
    seat_bounce_velocity: float = 0.0
    settled: bool = False
    peak_current: float = 0.0
    holding_current: float = 0.0
    energy: float = 0.0
    copper_loss: float = 0.0
    magnet_work: float = 0.0
    missed: bool = False
    failure: str | None = None
    _start: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0), repr=False)
    _deg50: float | None = field(default=None, repr=False)
    _least_gap: float = field(default=math.inf, repr=False)
    _start_gap: float | None = field(default=None, repr=False)
    _turned_back: float | None = field(default=None, repr=False)
    _rest_since: float | None = field(default=None, repr=False)  # on its face since
    _face_away: float = field(default=0.0, repr=False)  # separation since the last contact
    _seat_away: float = field(default=0.0, repr=False)

    def as_dict(self) -> dict:
        """Public fields only, SI units (times in s)."""
        return {k: v for k, v in asdict(self).items() if not k.startswith('_')}


class EventDetector:
    """Feed ``update`` once per control period; it returns the events that closed."""

    def __init__(self, lift: float, settle: float = 1e-3) -> None:
        self.full, self.settle = lift, settle
        self.open_cmd: bool | None = None
        self.current: ValveEvent | None = None
        self.prev: Sample | None = None
        self.at_open: bool | None = None  # the end the last transition went to
        self.history: deque[Sample] = deque()
        self.mark: tuple[float, float, float] | None = None  # energies at the last close

    def update(self, s: Sample, impacts: Iterable[Impact] = ()) -> list[ValveEvent]:
        """Process one sample and the impacts of the period that ended at ``s.t``."""
        done: list[ValveEvent] = []
        if self.at_open is None:
            self.at_open = s.lift > 0.5 * self.full
            self.mark = (s.energy, s.copper_loss, s.magnet_work)
        kind = 'closing' if self.at_open else 'opening'  # the next transition
        edge = self.open_cmd is not None and s.valve_open != self.open_cmd and \
            (s.valve_open == (kind == 'opening'))
        cur = self.current
        settled = cur is None or cur.landing_velocity is not None
        if edge or (settled and self._fraction(s, kind == 'opening') >= DEPARTURE):
            if cur is not None:
                done.append(self._close(self.prev or s))
            self.current = ValveEvent(s.cycle, kind, None, None,
                                      s.open_deg if kind == 'opening' else s.close_deg, s.rpm,
                                      _start=self.mark or (0.0, 0.0, 0.0))
            self.at_open = kind == 'opening'
            self._replay(self.current)
        cur = self.current
        if self.open_cmd is not None and s.valve_open != self.open_cmd and cur is not None \
                and cur.command_time is None and cur.kind == ('opening' if s.valve_open
                                                             else 'closing'):
            cur.command_time, cur.command_crank_deg = s.command_t, s.command_deg
        self.open_cmd = s.valve_open
        if cur is not None:
            self._track(cur, s, impacts)
            if cur._rest_since is not None and s.t - cur._rest_since >= self.settle:
                done.append(self._close(s, settled=True))
        self.history.append(s)
        while s.t - self.history[0].t > HISTORY:
            self.history.popleft()
        self.prev = s
        return done

    def _replay(self, ev: ValveEvent) -> None:
        """A record opened by the valve's departure: find its earlier crossings (motion
        start, 5 %) in the recent samples, the last of each (an earlier one was a
        rebound's)."""
        if len(self.history) < 2:
            return
        opening = ev.kind == 'opening'
        samples = list(self.history)
        for a, b in zip(samples, samples[1:]):
            fa, fb = self._fraction(a, opening), self._fraction(b, opening)
            for level, name in LEVELS:
                if level < DEPARTURE and fa < level <= fb:
                    setattr(ev, name, crossing(a.t, fa, b.t, fb, level))

    def flush(self) -> list[ValveEvent]:
        """Close the record in progress (end of run)."""
        return [self._close(self.prev)] if self.current is not None and self.prev else []

    def peek(self) -> list[ValveEvent]:
        """The record in progress as it would close now (a copy: the record goes on, and
        a transition still in flight is not called a failed catch when it lands)."""
        current, mark = self.current, self.mark
        if current is None:
            return []
        self.current = copy.copy(current)
        try:
            return self.flush()
        finally:
            self.current, self.mark = current, mark

    def _track(self, ev: ValveEvent, s: Sample, impacts: Iterable[Impact]) -> None:
        opening = ev.kind == 'opening'
        prev = self.prev
        frac, pfrac = self._fraction(s, opening), self._fraction(prev or s, opening)
        for level, name in LEVELS:
            if getattr(ev, name) is None and frac >= level:
                t = crossing(prev.t if prev else s.t, pfrac, s.t, frac, level)
                setattr(ev, name, t)
                if name == 't50':
                    ev._deg50 = _interp_deg(prev, s, t)
        if ev.t5 is not None and ev.t95 is not None and ev.transition_time is None:
            ev.transition_time = abs(ev.t95 - ev.t5)
        gap = _target_gap(ev, s)
        target = 'lower_pole' if opening else 'upper_pole'
        for imp in impacts:
            if imp.surface == target:
                if ev.landing_velocity is None:
                    ev.landing_velocity, ev.arrival_time = imp.speed, imp.time
                else:
                    ev.face_bounces, ev.face_bounce_height = _ended(
                        ev.face_bounces, ev.face_bounce_height, ev._face_away)
                    ev.face_bounce_velocity = max(ev.face_bounce_velocity, imp.speed)
                ev._face_away = 0.0
            elif imp.surface == 'seat' and not opening:
                if ev.seating_velocity is None:
                    ev.seating_velocity, ev.seating_time = imp.speed, imp.time
                else:
                    ev.seat_bounces, ev.seat_bounce_height = _ended(
                        ev.seat_bounces, ev.seat_bounce_height, ev._seat_away)
                    ev.seat_bounce_velocity = max(ev.seat_bounce_velocity, imp.speed)
                ev._seat_away = 0.0
        if ev._start_gap is None:
            ev._start_gap = gap
        if ev.landing_velocity is None:
            ev._least_gap = min(ev._least_gap, gap)
            if ev._turned_back is None and gap > ev._least_gap + TURN_BACK:
                ev._turned_back = ev._least_gap
        else:
            ev._face_away = max(ev._face_away, gap)
            at_rest = gap < BOUNCE_HEIGHT and (opening or s.lift < BOUNCE_HEIGHT)
            if not at_rest:
                ev._rest_since = None
            elif ev._rest_since is None:
                ev._rest_since = s.t
        if ev.seating_velocity is not None:
            ev._seat_away = max(ev._seat_away, s.lift)
        catching = s.current_lower if opening else s.current_upper
        ev.peak_current = max(ev.peak_current, catching)
        ev.holding_current = catching
        e0, c0, w0 = ev._start
        ev.energy, ev.copper_loss, ev.magnet_work = (s.energy - e0, s.copper_loss - c0,
                                                     s.magnet_work - w0)

    def _fraction(self, s: Sample, opening: bool) -> float:
        """How far the transition has come: lift / full (opening), 1 - that (closing)."""
        return s.lift / self.full if opening else 1.0 - s.lift / self.full

    def _close(self, s: Sample, settled: bool = False) -> ValveEvent:
        """Close the record at ``s``; ``settled``: at rest on its face for ``settle``. A
        separation still in progress that has turned back toward its face or seat is a
        bounce too; one still widening is the next transition's departure."""
        ev, self.current = self.current, None
        assert ev is not None, 'no record in progress'
        ev.settled = settled
        if ev._face_away - _target_gap(ev, s) >= BOUNCE_HEIGHT:
            ev.face_bounces, ev.face_bounce_height = _ended(
                ev.face_bounces, ev.face_bounce_height, ev._face_away)
        if ev.seating_velocity is not None and ev._seat_away - s.lift >= BOUNCE_HEIGHT:
            ev.seat_bounces, ev.seat_bounce_height = _ended(
                ev.seat_bounces, ev.seat_bounce_height, ev._seat_away)
        self.mark = (s.energy, s.copper_loss, s.magnet_work)
        if ev.landing_velocity is None:
            ev.missed, ev.failure = True, 'no contact with the target face'
        elif ev._turned_back is not None:
            ev.missed = True
            start = ev._start_gap if ev._start_gap is not None else math.inf
            ev.failure = ('moved away from the target face from the command on (the previous '
                          'transition had not ended)' if ev._turned_back > start - TURN_BACK
                          else f'turned back {ev._turned_back * 1e3:.2f} mm short of the face '
                          'before its first contact')
        if ev._deg50 is not None:
            ev.timing_error_deg = (ev._deg50 - ev.requested_deg + 360.0) % 720.0 - 360.0
        return ev


def _target_gap(ev: ValveEvent, s: Sample) -> float:
    """The armature's gap [m] to the face its record's transition goes to at ``s``."""
    return s.gap_lower if ev.kind == 'opening' else s.gap_upper


def _ended(bounces: int, height: float, away: float) -> tuple[int, float]:
    """A record's bounce count and height after a separation of ``away`` [m] from a face
    or the seat has ended: a bounce if a position sensor resolves it (``BOUNCE_HEIGHT``)."""
    return bounces + int(away >= BOUNCE_HEIGHT), max(height, away)


def crossing(t0: float, f0: float, t1: float, f1: float, level: float) -> float:
    """Time at which a signal, linear between (t0, f0) and (t1, f1), crosses ``level``
    (the events' crossings; the plans' leads are found the same way)."""
    if f1 == f0 or f0 >= level:
        return t1 if f0 < level else t0
    return t0 + (level - f0) / (f1 - f0) * (t1 - t0)


def _interp_deg(prev: Sample | None, s: Sample, t: float) -> float:
    if prev is None or s.t == prev.t:
        return s.crank_deg
    span = (s.crank_deg - prev.crank_deg) % 720.0
    return (prev.crank_deg + span * (t - prev.t) / (s.t - prev.t)) % 720.0


def unsettled(event: dict) -> bool:
    """Whether an event (its ``as_dict()``) was caught but never came to rest on its face
    before the next transition (a failed catch is counted as that, not as this too)."""
    return not event.get('settled', True) and not event.get('missed')


def percentile(values: list[float], q: float) -> float | None:
    """The q-th percentile (numpy's linear interpolation between ranks), or None."""
    return float(np.percentile(values, q)) if values else None


_KEPT = ('landing_velocity', 'seating_velocity', 'transition_time', 'timing_error_deg',
         'face_bounce_velocity')
_COUNTED = ('face_bounces', 'seat_bounces', 'missed', 'unsettled')
_SUMMED = ('energy', 'copper_loss', 'magnet_work')


class Totals:
    """The totals of ``summarize``, one event at a time: it keeps 8 bytes per event for
    each figure whose percentile it reports, not the events (a long run's memory)."""

    def __init__(self) -> None:
        self.count = 0
        self.values = {k: array('d') for k in _KEPT}
        self.counts = dict.fromkeys(_COUNTED, 0)
        self.sums = dict.fromkeys(_SUMMED, 0.0)

    def add(self, event: ValveEvent | dict) -> None:
        """One closed event (an object or its ``as_dict()``)."""
        r = event.as_dict() if isinstance(event, ValveEvent) else event
        self.count += 1
        for k in _KEPT:
            if r.get(k) is not None:
                self.values[k].append(abs(r[k]) if k == 'timing_error_deg' else r[k])
        r = {**r, 'unsettled': unsettled(r)}
        for k in _COUNTED:
            self.counts[k] += int(r.get(k) or 0)
        for k in _SUMMED:
            self.sums[k] += r[k]

    def result(self, cycles: int, rpm: float | None = None) -> dict:
        """Mean, p95 and max of landing and seating speed, transition and timing, energy
        per cycle and power per valve (with ``rpm``), bounces and their re-contact speed
        (p95 and max over the events, 0 for one without), caught transitions that did not
        settle, failed catches."""
        landed, seated, times, timing, rebound = (list(self.values[k]) for k in _KEPT)

        def mean(xs: list[float]) -> float | None:
            return sum(xs) / len(xs) if xs else None

        def per_cycle(key: str) -> float | None:
            return self.sums[key] / cycles if cycles else None
        energy = per_cycle('energy')
        return {
            'transitions': self.count,
            'mean_landing_velocity_m_s': mean(landed),
            'p95_landing_velocity_m_s': percentile(landed, 95),
            'max_landing_velocity_m_s': max(landed) if landed else None,
            'mean_seating_velocity_m_s': mean(seated),
            'p95_seating_velocity_m_s': percentile(seated, 95),
            'max_seating_velocity_m_s': max(seated) if seated else None,
            'mean_transition_time_ms': sum(times) / len(times) * 1e3 if times else None,
            'max_transition_time_ms': max(times) * 1e3 if times else None,
            'mean_abs_timing_error_deg': mean(timing),
            'max_abs_timing_error_deg': max(timing) if timing else None,
            'face_bounces': self.counts['face_bounces'],
            'seat_bounces': self.counts['seat_bounces'],
            'p95_face_bounce_velocity_m_s': percentile(rebound, 95),
            'max_face_bounce_velocity_m_s': max(rebound) if rebound else None,
            'unsettled_holds': self.counts['unsettled'],
            'energy_per_cycle_j': energy,
            'copper_loss_per_cycle_j': per_cycle('copper_loss'),
            'magnet_work_per_cycle_j': per_cycle('magnet_work'),
            'power_per_valve_w': energy * rpm / 120.0 if energy is not None and rpm else None,
            'missed_catches': self.counts['missed'],
        }


def summarize(events: Iterable[ValveEvent | dict], cycles: int,
              rpm: float | None = None) -> dict:
    """Totals over a run (events as objects or as their ``as_dict()``): see ``Totals``."""
    totals = Totals()
    for e in events:
        totals.add(e)
    return totals.result(cycles, rpm)
