"""The valve-event detector on synthetic trajectories with known answers."""
import math

import pytest

from emva_ros.core.events import BOUNCE_HEIGHT, EventDetector, Sample, summarize
from emva_ros.core.plant import Impact

LIFT, DT, T_HALF = 6e-3, 1e-5, 5.2e-3  # full lift [m], sample step [s], half period [s]
STROKE = 8.7e-3


def sample(t, lift, is_open, energy=0.0, gap_lower=1e-3, gap_upper=1e-3, work=0.0,
           open_deg=10.0):
    deg = (t * 18000.0) % 720.0
    return Sample(t, deg, 3000.0, 0, is_open, lift, lift, gap_upper,
                  gap_lower, 0.0, 10.0, energy, 0.0, work, open_deg, 230.0, t, deg)


def cosine_opening(det, impact=None, t0=1e-3, gap=None):
    """Command at t0, then a cosine swing from 0 to LIFT over T_HALF (armature gap to the
    lower face from the stroke to 0 alike, unless ``gap`` gives it)."""
    closed = []
    k = 0
    while True:
        t = k * DT
        tau = t - t0
        x = 0.0 if tau < 0 else (0.5 * (1 - math.cos(math.pi * tau / T_HALF))
                                 if tau < T_HALF else 1.0)
        g = gap(t) if gap else STROKE * (1.0 - x)
        imps = [impact] if impact and abs(t - impact.time) < DT / 2 else []
        closed += det.update(sample(t, LIFT * x, t >= t0, energy=2.0 * t, gap_lower=g,
                                    work=0.5 * t), imps)
        k += 1
        if t > t0 + T_HALF + 3e-3:
            return closed + det.flush()


def test_cosine_swing_gives_the_analytic_5_95_time_and_timing():
    ev, = cosine_opening(EventDetector(LIFT), Impact(1e-3 + T_HALF, 'lower_pole', 0.37))
    expected = (math.acos(-0.9) - math.acos(0.9)) / math.pi * T_HALF
    assert ev.kind == 'opening' and ev.requested_deg == 10.0
    assert ev.transition_time == pytest.approx(expected, rel=1e-3)
    assert ev.t5 == pytest.approx(1e-3 + math.acos(0.9) / math.pi * T_HALF, abs=DT)
    # 50 % at t0 + T/2: crank 18000 deg/s x 3.6 ms = 64.8 deg, requested 10 deg
    assert ev.t50 == pytest.approx(1e-3 + 0.5 * T_HALF, abs=DT)
    assert ev.timing_error_deg == pytest.approx(18000.0 * (1e-3 + 0.5 * T_HALF) - 10.0,
                                                abs=0.5)


def test_known_impact_speed_and_energies_are_reported():
    ev, = cosine_opening(EventDetector(LIFT), Impact(1e-3 + T_HALF, 'lower_pole', 0.3712))
    assert ev.landing_velocity == pytest.approx(0.3712, rel=1e-2)
    assert ev.arrival_time == pytest.approx(1e-3 + T_HALF)
    assert not ev.missed and ev.failure is None
    # from the previous record's close (here the start) to this one's, 1 ms after contact:
    # every joule is in exactly one event
    span = 1e-3 + T_HALF + 1e-3
    assert ev.energy == pytest.approx(2.0 * span, abs=2.0 * 2 * DT)
    assert ev.magnet_work == pytest.approx(0.5 * span, abs=0.5 * 2 * DT)


def test_a_transition_without_contact_is_a_missed_catch():
    ev, = cosine_opening(EventDetector(LIFT), impact=None)
    assert ev.missed and ev.landing_velocity is None
    assert ev.failure == 'no contact with the target face'


def test_a_flight_that_falls_short_and_is_pulled_in_is_a_failed_catch():
    """The armature stalls 1.4 mm short of the face, falls back, and the hold pulls it in
    later: it lands, but the catch failed (and its contact speed is kept)."""
    t0, t_land = 1e-3, 1e-3 + 1.5 * T_HALF

    def gap(t):
        if t < t0 + T_HALF:
            return STROKE - (STROKE - 1.4e-3) * (t - t0) / T_HALF if t > t0 else STROKE
        return max(1.4e-3 + 2e-4 - 2e-4 * abs(t - t0 - 1.25 * T_HALF) / (0.25 * T_HALF)
                   if t < t_land else 0.0, 0.0)
    ev, = cosine_opening(EventDetector(LIFT), Impact(t_land, 'lower_pole', 0.9), gap=gap)
    assert ev.missed and ev.landing_velocity == pytest.approx(0.9)
    assert ev.failure.startswith('turned back 1.40 mm short of the face')


def test_only_separations_a_sensor_resolves_count_as_bounces():
    det = EventDetector(LIFT)
    events = []
    away = {650: BOUNCE_HEIGHT * 2, 700: BOUNCE_HEIGHT / 5}  # a bounce, then a chatter
    for k in range(1200):
        t = k * DT
        imps = []
        if k == 620:
            imps = [Impact(t, 'lower_pole', 0.5)]
        elif k in (660, 710):
            imps = [Impact(t, 'lower_pole', 0.1)]
        gap = next((h for start, h in away.items() if start <= k < start + 5), 0.0)
        events += det.update(sample(t, LIFT if t > 2e-3 else 0.0, t >= 1e-3,
                                    gap_lower=gap if k >= 620 else 1e-3), imps)
    events += det.flush()
    ev, = events
    assert ev.face_bounces == 1 and ev.face_bounce_height == pytest.approx(2 * BOUNCE_HEIGHT)


def test_a_departure_no_contact_ends_is_not_a_bounce():
    """Held with micro-contacts (every 0.2 ms; a settle time longer than the hold keeps
    the record open) until the armature leaves for good, 0.3 mm: the bounce height is
    that of the bounces between contacts, not the departure."""
    det = EventDetector(LIFT, settle=5e-3)
    events = []
    for k in range(1200):
        t = k * DT
        contact = k == 620 or (620 < k < 1000 and k % 20 == 0)
        imps = [Impact(t, 'lower_pole', 0.5 if k == 620 else 0.01)] if contact else []
        gap = 3e-4 * (k - 1000) / 200 if k >= 1000 else (2e-6 if k % 20 == 10 else 0.0)
        events += det.update(sample(t, LIFT if t > 2e-3 else 0.0, t >= 1e-3,
                                    gap_lower=gap if k >= 620 else 1e-3), imps)
    events += det.flush()
    ev, = events
    assert ev.face_bounce_height == pytest.approx(2e-6) and ev.face_bounces == 0


def test_seat_bounces_are_counted_on_closing():
    det = EventDetector(LIFT)
    events = []
    for k in range(1500):
        t = k * DT
        imps = []
        lift = LIFT if k < 200 else max(LIFT * (1 - (k - 200) / 300), 0.0)
        if k == 500:
            imps = [Impact(t, 'seat', 1.2)]
        if 510 <= k < 520:
            lift = 3e-5  # the valve hops 30 um off its seat
        if k == 520:
            imps = [Impact(t, 'seat', 0.2)]
        if k == 600:
            imps = [Impact(t, 'upper_pole', 0.1)]
        events += det.update(sample(t, lift, k < 100, gap_upper=0.0 if k >= 600 else 1e-3),
                             imps)
    events += det.flush()
    closing = [e for e in events if e.kind == 'closing']
    assert len(closing) == 1
    c = closing[0]
    assert c.seating_velocity == 1.2 and c.seat_bounces == 1
    assert c.seat_bounce_height == pytest.approx(3e-5)
    assert c.landing_velocity == 0.1 and not c.missed


def test_summary_has_percentiles_maxima_power_and_failed_catches():
    rows = [dict(landing_velocity=v, seating_velocity=None, transition_time=3e-3,
                 timing_error_deg=-2.0, energy=1.0, copper_loss=0.5, magnet_work=0.1,
                 face_bounces=1, seat_bounces=0, missed=v > 0.5) for v in
            (0.1, 0.2, 0.3, 0.9)]
    t = summarize(rows, cycles=2, rpm=3000.0)
    assert t['max_landing_velocity_m_s'] == 0.9 and t['missed_catches'] == 1
    assert t['p95_landing_velocity_m_s'] == pytest.approx(0.81)  # linear between ranks
    assert t['energy_per_cycle_j'] == 2.0 and t['power_per_valve_w'] == pytest.approx(50.0)
    assert t['max_abs_timing_error_deg'] == 2.0 and t['face_bounces'] == 4


def test_a_valve_that_moves_before_its_command_opens_its_record_then():
    """A controller that advances its release: the valve moves before the command edge;
    the record opens at the edge or at the lift's 50 % crossing, whichever comes first
    (here together), finds its 1 % motion start and 5 % point in the history, and takes
    the edge as its command."""
    det = EventDetector(LIFT)
    events = []
    for k in range(1200):
        t = k * DT
        lift = LIFT * min(max((t - 1e-3) / 4e-3, 0.0), 1.0)  # moving from 1 ms, linear
        imps = [Impact(t, 'lower_pole', 0.1)] if k == 500 else []
        events += det.update(sample(t, lift, t >= 3e-3, gap_lower=0.0 if k >= 500 else 1e-3),
                             imps)
    events += det.flush()
    ev, = events
    assert ev.kind == 'opening' and ev.command_time == pytest.approx(3e-3)
    assert ev.motion_start == pytest.approx(1e-3 + 0.01 * 4e-3, abs=DT)
    assert ev.t5 == pytest.approx(1e-3 + 0.05 * 4e-3, abs=DT)


def test_totals_one_event_at_a_time_equal_the_summary_of_the_list():
    """``Totals`` (what a long bench run keeps instead of its events) gives summarize's
    figures exactly, and keeps numbers, not the events."""
    from emva_ros.core.events import Totals
    rows = [{'landing_velocity': 0.1 * k, 'seating_velocity': None if k % 3 else 1.0 + k,
             'transition_time': 1e-3 * k, 'timing_error_deg': (-1) ** k * k,
             'face_bounces': k % 2, 'seat_bounces': 1, 'energy': 0.5, 'copper_loss': 0.2,
             'magnet_work': 0.1, 'missed': k == 4} for k in range(1, 9)]
    totals = Totals()
    for r in rows:
        totals.add(r)
    by_list = summarize(rows, 4, 3000.0)
    assert totals.result(4, 3000.0) == by_list
    assert by_list['missed_catches'] == 1 and by_list['max_abs_timing_error_deg'] == 8
    assert by_list['p95_landing_velocity_m_s'] == pytest.approx(0.765)
    assert len(totals.values['seating_velocity']) == 2


def test_a_bounce_longer_than_the_settle_time_is_counted():
    """The armature leaves its face 0.3 ms after landing and is away 2 ms (longer than
    the 1 ms settle), 0.2 mm at most: one bounce of 0.2 mm, whatever the settle time."""
    det = EventDetector(LIFT)
    events = []
    for k in range(1400):
        t = k * DT
        imps = [Impact(t, 'lower_pole', 0.5 if k == 620 else 0.3)] if k in (620, 850) else []
        gap = 2e-4 * math.sin(math.pi * (k - 650) / 200) if 650 <= k < 850 else 0.0
        events += det.update(sample(t, LIFT if t > 2e-3 else 0.0, t >= 1e-3,
                                    gap_lower=gap if k >= 620 else 1e-3), imps)
    events += det.flush()
    ev, = events
    assert ev.face_bounces == 1 and ev.face_bounce_height == pytest.approx(2e-4)


def test_a_valve_held_off_its_seat_leaves_its_record_open_and_unsettled():
    """Seated, then held 20 um off its seat (a lash: no bounce that turns back), the
    armature on its face: the record stays open to the next transition (here the run's
    end), not settled, and the hop is not a seat bounce."""
    det = EventDetector(LIFT)
    closed_at = []
    for k in range(2000):
        t = k * DT
        lift = LIFT if k < 200 else max(LIFT * (1 - (k - 200) / 300), 0.0)
        if k >= 510:
            lift = 2e-5
        imps = [Impact(t, 'seat', 1.2)] if k == 500 else \
            [Impact(t, 'upper_pole', 0.1)] if k == 600 else []
        for ev in det.update(sample(t, lift, k < 100, gap_upper=0.0 if k >= 600 else 1e-3),
                             imps):
            closed_at.append((t, ev))
    assert not [c for c in closed_at if c[1].kind == 'closing']
    ev, = det.flush()
    assert ev.kind == 'closing' and not ev.settled and not ev.missed
    assert ev.seat_bounces == 0


def rebounding_hold(det, heights, period=1.3e-3, speeds=(0.84, 0.77, 0.72), end=3000):
    """An opening that lands at 0.42 m/s (k = 620) and rebounds ``heights`` [m], each a
    half sine of ``period``, each ended by a contact at the next of ``speeds``; then on
    its face to ``end``."""
    events = []
    span = int(round(period / DT))
    for k in range(end):
        t = k * DT
        n, phase = divmod(k - 620, span)
        gap = heights[n] * math.sin(math.pi * phase / span) if 0 <= n < len(heights) else 0.0
        imps = [Impact(t, 'lower_pole', 0.42)] if k == 620 else \
            [Impact(t, 'lower_pole', speeds[n - 1])] if 0 < n <= len(heights) and \
            phase == 0 else []
        events += det.update(sample(t, LIFT if t > 2e-3 else 0.0, t >= 1e-3,
                                    gap_lower=gap if k >= 620 else 1e-3), imps)
    return events + det.flush()


def test_a_high_rebound_is_a_bounce_of_its_record_not_the_next_transition():
    """A hard landing's rebound of 0.6 mm takes the valve 10 % of its lift back toward
    the seat (the open loop's 1.66 m/s openings rebound 0.58 mm): a bounce of the opening,
    which then rests; no closing record opens before the valve crosses half its lift or
    its command comes (at 5 % one opened at the rebound, and was scored a failed closing
    57 ms before its command)."""
    det, events, span = EventDetector(LIFT), [], 130
    for k in range(3000):
        t = k * DT
        n, phase = divmod(k - 620, span)
        gap = 6e-4 * math.sin(math.pi * phase / span) if n == 0 else 0.0
        imps = [Impact(t, 'lower_pole', 1.66)] if k == 620 else \
            [Impact(t, 'lower_pole', 1.2)] if k == 620 + span else []
        lift = LIFT * min(max((t - 2e-3) / 4.2e-3, 0.0), 1.0) - gap
        events += det.update(sample(t, lift, t >= 1e-3, gap_lower=gap if k >= 620 else 1e-3),
                             imps)
    ev, = events + det.flush()
    assert ev.kind == 'opening' and ev.face_bounces == 1 and ev.settled and not ev.missed
    assert ev.face_bounce_height == pytest.approx(6e-4, rel=1e-3)
    assert ev.face_bounce_velocity == 1.2


def test_every_rebound_of_a_hold_is_in_its_record_with_its_contact_speed():
    """Three rebounds of 0.2 mm, each 1.3 ms (longer than the settle time), each back
    harder than the landing (the hold's magnet pulls it in): all three are bounces and
    the hardest re-contact is reported; the record closes once the armature has rested
    on its face for the settle time. (Closed 1 ms after the first contact, a record had
    one bounce and none of the re-contacts.)"""
    ev, = rebounding_hold(EventDetector(LIFT), [2e-4, 1.8e-4, 1.5e-4])
    assert ev.face_bounces == 3 and ev.face_bounce_height == pytest.approx(2e-4, rel=1e-3)
    assert ev.landing_velocity == 0.42 and ev.face_bounce_velocity == 0.84
    assert ev.settled and not ev.missed


def test_a_hold_that_never_rests_is_unsettled_and_counted():
    """Rebounds that last until the next command: the record closes there, not settled;
    the totals count it (a failed catch is counted as that, not as unsettled too)."""
    heights = [2e-4] * 20
    ev, = rebounding_hold(EventDetector(LIFT), heights, speeds=(0.8,) * 20, end=2000)
    assert not ev.settled and ev.face_bounces >= 10 and ev.face_bounce_velocity == 0.8
    missed = dict(ev.as_dict(), missed=True)
    t = summarize([ev, ev.as_dict(), missed], cycles=3)
    assert t['unsettled_holds'] == 2 and t['missed_catches'] == 1
    assert t['max_face_bounce_velocity_m_s'] == 0.8
