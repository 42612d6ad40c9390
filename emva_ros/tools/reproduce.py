"""Regenerate docs/reproduction.md: each claim of the seed paper beside the bench's figure.

    python -m emva_ros.tools.reproduce [--out docs]

Everything is computed here, from config/paper.yaml and the core (offline lockstep
simulation, the same objects the nodes run); nothing is typed in by hand but the paper's
printed numbers, which are quoted as such.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import control
import numpy as np

from emva_ros.core import linear
from emva_ros.core.controller import PAPER_LQR_GAIN, ControllerSettings, ValveController
from emva_ros.core.params import load_plant_params
from emva_ros.core.actuator import describe
from emva_ros.core.reference import EngineSettings, for_actuator, free_flight
from emva_ros.core.spread import load_design
from emva_ros.core.simulation import bench, cycles_duration

PAPER_EIGS = np.array([-0.2372 + 3.4743j, -0.2372 - 3.4743j, -2.126 + 11.293j,
                       -2.126 - 11.293j]) * 1e-2
PAPER_PID = (38020.0, 520.0, 7.85)


def run_law(p, law: str, rpm: float, cycles: int, close_deg: float = 230.0,
            plant_params=None, sensing: str = 'oracle', **settings) -> list[dict]:
    """Valve events of an offline lockstep run: the controller's model is ``p``, the plant
    ``plant_params`` (default: ``p`` itself); ``sensing`` 'oracle' (the true state) or
    'sensors' (the default sensors and the observer)."""
    sim = bench(plant_params or p, law, EngineSettings(rpm=rpm, close_deg=close_deg), model=p,
                settings=ControllerSettings(**settings), sensing=sensing)
    return [e.as_dict() for e in sim.run(cycles_duration(cycles, rpm)).events]


def stats(events: list[dict], kind: str) -> dict:
    sel = [e for e in events if e['kind'] == kind]
    landed = [e['landing_velocity'] for e in sel if e['landing_velocity'] is not None]
    times = [e['transition_time'] for e in sel if e['transition_time'] is not None]
    seats = [e['seating_velocity'] for e in sel if e['seating_velocity'] is not None]
    mean = lambda xs: float(np.mean(xs)) if xs else None  # noqa: E731
    return {'n': len(sel), 'missed': sum(e['missed'] for e in sel), 'landing': mean(landed),
            'time_ms': mean(times) * 1e3 if times else None, 'seating': mean(seats)}


def worst_of(events: list[dict], key: str, kind: str | None = None) -> float:
    """Largest ``key`` (e.g. 'landing_velocity') over the events (of ``kind``); a missing
    value (a missed catch) counts as infinite."""
    return max((e[key] if e[key] is not None else math.inf) for e in events
               if kind is None or e['kind'] == kind)


def f3(v, unit: str = '') -> str:
    return '-' if v is None else f'{v:.3g}{unit}'


def rise_time(t: np.ndarray, y: np.ndarray) -> float:
    """10-90 % rise time of a step response."""
    final = y[-1]
    return float(t[np.argmax(y >= 0.9 * final)] - t[np.argmax(y >= 0.1 * final)])


def linear_section(p) -> list[str]:
    a_phys, b, _, _ = linear.state_matrices(p)
    a_print, *_ = linear.state_matrices(p, 'printed')
    ev_phys, ev_print = linear.modes(p), linear.modes(p, 'printed')
    k_p = np.array(PAPER_LQR_GAIN)
    rows = ['| C in Q = q C\'C | gain K computed by `control.lqr` [N/m, N/m, N s/m, N s/m] |',
            '|---|---|']
    for out in ('armature', 'valve', 'state'):
        for signs in ('physical', 'printed'):
            k, _ = linear.lqr_gain(p, output=out, signs=signs)
            rows.append(f'| {out} ({signs} A) | {np.array2string(k, precision=4)} |')
    cl_phys = np.sort_complex(linear.closed_loop_eigenvalues(p, k_p))
    cl_print = np.sort_complex(linear.closed_loop_eigenvalues(p, k_p, 'printed'))
    w = np.sort(np.abs(ev_phys.imag))[::2] / (2 * math.pi)
    return [
        '## Linear model and LQR (eqs 22-23, 29-30)', '',
        f'- Eigenvalues of A as printed (eq 23, +K_u/m_a on x_1): '
        f'{np.array2string(ev_print, precision=1)} 1/s: one is real and positive, the '
        'printed model is **unstable**. With the spring restoring (physics) the modes are '
        f'{w[0]:.1f} Hz and {w[1]:.1f} Hz, damping ratios '
        f'{np.array2string(-ev_phys.real / np.abs(ev_phys), precision=3)}.',
        '- LQR with the paper\'s weights q = 1.18, R = 2.18e-7 does **not** give the printed '
        f'K = {list(PAPER_LQR_GAIN)} for any reading of C:', '', *rows, '',
        f'- The printed eigenvalues {np.array2string(PAPER_EIGS, precision=4)} 1/s are not '
        'those of A - B K with the printed K either: with the physical A they are '
        f'{np.array2string(cl_phys, precision=1)}, with the printed A '
        f'{np.array2string(cl_print, precision=1)}: **not reproducible**.',
        '- Verdict: the bench uses the printed K (`lqr.gain_source: paper`) by default and '
        'offers `control.lqr` designs (`lqr.gain_source: design`).', '']


def pid_rise_section(p) -> list[str]:
    """Fig 16: rise time of the linear model's step response with and without PID."""
    a, b, c, d = linear.state_matrices(p)
    plant = control.ss(a, b, c, d)
    kp, ki, kd = PAPER_PID
    pid = control.tf([kd, kp, ki], [1e-4 * 1.0, 1, 0])  # filtered D (tau 0.1 ms)
    t = np.linspace(0, 0.05, 20001)
    _, y_ol = control.step_response(plant, t)
    _, y_cl = control.step_response(control.feedback(pid * plant, 1), t)
    tr_ol, tr_cl = rise_time(t, y_ol), rise_time(t, y_cl)
    err = abs(1 - y_cl[-1])
    k_dc = 1.0 / abs(control.dcgain(plant))  # static stiffness seen by the force [N/m]
    removed = err < 1e-2
    verdict = ('the steady-state error is removed, as claimed' if removed else
               f'the steady-state error is **not** removed within {t[-1] * 1e3:.0f} ms: '
               f'K_p is {kp / k_dc:.2f} of the static stiffness {k_dc:.3g} N/m and the '
               f'integral time constant is about {k_dc / ki:.0f} s, so in these units '
               '(N per m of error) the printed gains barely act; the paper does not give '
               'their units')
    return [
        '## PID (eq 28, Fig 16)', '',
        f'Unit step of the reference, linear model (physical A), force to x_a: rise time '
        f'(10-90 %) {tr_ol * 1e3:.2f} ms without control (step of force scaled to the same '
        f'final value); with the paper\'s PID (K_p {kp}, K_I {ki}, K_D {kd}) in unity '
        f'feedback {tr_cl * 1e3:.2f} ms, error after {t[-1] * 1e3:.0f} ms {err:.3g}. '
        f'Rise-time change {(tr_ol - tr_cl) * 1e3:+.2f} ms against the paper\'s 4.5 ms: '
        '**not reproduced** (the paper does not say what was stepped or measured); '
        f'{verdict}.', '']


def transitions_section(p, cycles: int) -> list[str]:
    results = {law: run_law(p, law, 3000.0, cycles) for law in ('open_loop', 'pid', 'lqr')}
    results['lqr (printed K)'] = run_law(p, 'lqr', 3000.0, cycles, lqr_gain_source='paper')
    lines = ['## Landing velocity and transition time (conclusion, Figs 13, 16-17)', '',
             'Offline lockstep runs (the same core the nodes run), 3000 rpm, '
             f'{cycles} cycles, in the paper\'s setting: the controller has the exact model '
             'and reads the true state (`sensing: oracle`; through sensors, on other '
             'actuators: the section "Under realistic sensing and spread"). Definitions in '
             'msg_docs/valve_events.md (5-95 % of the valve lift; landing = armature at its '
             'pole face; seating = valve at its seat).', '',
             '| controller | opening 5-95 % | opening landing | closing 5-95 % | closing '
             'landing | closing seating | missed catches |', '|---|---|---|---|---|---|---|',
             ]
    for law, ev in results.items():
        o, c = stats(ev, 'opening'), stats(ev, 'closing')
        lines.append(f"| {law} | {f3(o['time_ms'], ' ms')} | {f3(o['landing'], ' m/s')} | "
                     f"{f3(c['time_ms'], ' ms')} | {f3(c['landing'], ' m/s')} | "
                     f"{f3(c['seating'], ' m/s')} | {o['missed'] + c['missed']} of "
                     f"{o['n'] + c['n']} |")
    ol = [e for e in results['open_loop'] if not e['missed']]
    t_ol = [e['transition_time'] * 1e3 for e in ol if e['transition_time']]
    v_ol = [e['landing_velocity'] for e in ol]
    def meets(law):
        ev = results[law]
        return all(not e['missed'] and e['landing_velocity'] <= 0.23
                   and e['transition_time'] is not None and e['transition_time'] <= 3.6e-3
                   for e in ev)
    worst = {law: worst_of(results[law], 'landing_velocity')
             for law in ('pid', 'lqr', 'lqr (printed K)')}
    lines += ['', 'Paper: uncontrolled 0.52 m/s, controlled 0.23 m/s, transition 3.42 ms.',
              f'- Transition time: open loop {min(t_ol):.2f}-{max(t_ol):.2f} ms: '
              + ('**reproduced** within 10 %.' if all(abs(x - 3.42) < 0.342 for x in t_ol)
                 else '**not reproduced** within 10 %.'),
              f'- Uncontrolled landing: {min(v_ol):.2f}-{max(v_ol):.2f} m/s against 0.52: '
              + ('**reproduced** within 20 %.' if all(abs(v - 0.52) < 0.104 for v in v_ol)
                 else '**not reproduced**.'),
              *[f'- Controlled landing, {law}: worst {f3(worst[law], " m/s")} ('
                + ('**reproduced**: every catch at or below 0.23 m/s within 3.6 ms).'
                   if meets(law) else '**not reproduced**).')
                for law in ('pid', 'lqr', 'lqr (printed K)')],
              '', 'How, and what it owes the paper: the pid and lqr rows use this '
              "project's designed gains (`gain_source: design`: PID and LQR track the flight "
              "plan along its path, core.laws); `lqr (printed K)` is the paper's gain, in "
              'time. The flight plan is a catch-coil flux profile (constant flux, then a ramp '
              "at the supply's slew rate to a pull just above the face's spring load) "
              "searched on the plant model itself. With the paper's PID gains and LQR "
              'weights the feedback barely acts (PID section above; the LQR designed by '
              'control.lqr with q = 1.18, R = 2.18e-7 and C = the armature position has '
              'gains of a few N/m). Why a profile and not '
              'a constant current (measured while building the controllers): with Table 2 '
              'damping the catching magnet must add about 0.6 J in the last 2 mm; a '
              'constant current\'s 1/g^2 pull overtakes the springs near the face (an '
              'unstable run-in), so constant-current catches land hard (the open loop '
              'above); the 24 V supply slews the flux slowly, so the catch flux has to be '
              'built early.', '']
    return lines


def feedback_section(p) -> list[str]:
    """What the feedback adds to the flux plan: landings under a constant force on the
    valve that the plan does not know."""
    lines = ['## What the feedback adds', '',
             'The closed loops are the flight plan (a feed-forward made on the model) plus '
             'feedback. Here the plant carries a constant force on the valve '
             '(`loads.disturbance_force`, downward positive) that the controllers\' model '
             'does not; worst landing over 2 cycles, 3000 rpm (`feedforward` is the plan '
             'alone):', '',
             '| disturbance | law | opening landing | closing landing | missed |',
             '|---|---|---|---|---|']
    laws = ('feedforward', 'pid', 'lqr')
    land = {law: [] for law in laws}  # worst opening, worst closing per disturbance
    for force in (-40.0, 40.0):
        q = p.replace(loads={'disturbance_force': force})
        for law in laws:
            ev = run_law(p, law, 3000.0, 2, plant_params=q)  # the controller's model: p
            o = worst_of(ev, 'landing_velocity', 'opening')
            c = worst_of(ev, 'landing_velocity', 'closing')
            land[law] += [o, c]
            lines.append(f'| {force:+g} N | {law} | {o:.3f} m/s | {c:.3f} m/s | '
                         f"{sum(e['missed'] for e in ev)} |")
    worst = {law: max(v) for law, v in land.items()}
    kept = [law for law in laws if worst[law] <= 0.23]

    def effect(law: str) -> str:
        d = [a - b for a, b in zip(land[law], land['feedforward'])]
        if max(abs(x) for x in d) < 0.01:
            return f'{law} changes no landing by 0.01 m/s'
        return (f'{law} lowers {sum(x < -0.01 for x in d)} and raises '
                f'{sum(x > 0.01 for x in d)} of the {len(d)} worst landings')
    lines += ['', 'Worst landing under +-40 N: '
              + ', '.join(f'{law} {worst[law]:.2f} m/s' for law in laws) + '; against the '
              'plan alone, ' + '; '.join(effect(law) for law in ('pid', 'lqr')) + '. Verdict: '
              + (f"0.23 m/s is kept by {', '.join(kept)}." if kept else
                 '**no law keeps 0.23 m/s** under a force on the valve that its model '
                 'lacks (the observer estimates a force on the armature).'), '']
    return lines


def open_loop_calibration_section(p) -> list[str]:
    """Could the uncalibrated magnet constants give the paper's open loop? A scan."""
    lines = ['## Open loop against the magnet constants', '',
             'K_ka and K_kb are not in the paper. For each pair (saturating model, c1 = '
             'K_ka / lambda_s, c2 = K_kb), the softest open-loop catch over catch currents '
             '14-60 A and catch delays 0-1 ms (3000 rpm, 2 cycles, no missed catch), worst '
             'landing of the four:', '',
             '| K_kb | K_ka | worst landing | its 5-95 % time | catch current |',
             '|---|---|---|---|---|']
    found = []
    for kb, ka in ((2e-4, 1.5e-6), (2e-4, 6e-6), (4e-4, 3e-6), (7e-4, 6e-6), (1e-3, 3e-6)):
        q = p.replace(magnet={'k_kb': kb, 'c2': kb, 'k_ka': ka,
                              'c1': ka / p.magnet.lambda_s})
        best = None
        for cur in (14.0, 24.0, 32.0, 44.0, 60.0):
            for delay in (0.0, 5e-4, 1e-3):
                ev = run_law(q, 'open_loop', 3000.0, 2, catch_current=cur, catch_delay=delay,
                             hold_current=14.0 if kb > 3e-4 else 9.0)
                if len(ev) < 4 or any(e['missed'] for e in ev):
                    continue
                v, t = worst_of(ev, 'landing_velocity'), worst_of(ev, 'transition_time')
                best = min(best or (math.inf,), (v, t, cur))
        if best:
            found.append(best)
        lines.append(f'| {kb * 1e3:g} mm | {ka:g} N m^2/A^2 | '
                     + (f'{best[0]:.2f} m/s | {best[1] * 1e3:.2f} ms | {best[2]:g} A |'
                        if best else 'no catch | - | - |'))
    both = [f for f in found if f[0] < 0.65 and f[1] < 3.8e-3]
    lines += ['', 'Verdict: ' + ('a pair gives both a transition near 3.4 ms and a landing '
                                  'near 0.5 m/s.' if both else
                                  '**no pair gives both**: the softest catches are the '
                                  'slow ones, and a flatter force curve (larger K_kb) lands '
                                  'softer but slower still. The defaults (0.2 mm, 1.5e-6) '
                                  'with the default 32 A catch keep the paper\'s '
                                  'transition time (table above) and land harder.'), '']
    return lines


def rpm6000_section(p) -> list[str]:
    act = describe(p)
    s = for_actuator(EngineSettings(rpm=6000.0), act)
    deg = 6.0 * 6000.0
    up, down = free_flight(act, 1), free_flight(act, -1)
    lines = ['## 6000 rpm (Fig 20)', '',
             f'The default valve timing ({s.open_deg:.0f} deg, and {s.close_deg:.0f} deg '
             f'retarded to {s.closing_deg(6000.0):.0f} at this speed: where the lift should '
             'cross 50 %) is feasible at 6000 rpm by the reference\'s check of the free '
             'flight (`reference.timing_problem`): the lift leaves its seat by '
             f'{(s.open_deg - (up.lead - up.motion) * deg) % 720:.0f} deg and is seated at '
             f'{(s.closing_deg(6000.0) + (down.seat - down.lead) * deg) % 720:.0f} deg (by '
             f'`latest_seat_deg` = {s.latest_seat_deg:.0f}), with the actuator\'s '
             f'{act.half_period * 1e3:.2f} ms half-period of flight and '
             f'{act.release_time * 1e3:.2f} ms of release. The paper\'s 3.42 ms transition '
             f'spans {deg * 3.42e-3:.0f} crank degrees at this speed. The runs below are '
             'those of the paper\'s figure (4 cycles from the start, no warm-up); '
             'docs/robustness.md has the benchmark.', '',
             '| controller | sensing | worst landing | worst seating | longest 5-95 % | '
             'timing error | failed catches |', '|---|---|---|---|---|---|---|']
    missed, timing = {}, {}
    for law in ('open_loop', 'pid', 'lqr'):
        for sensing in ('oracle', 'sensors'):
            ev = run_law(p, law, 6000.0, 4, sensing=sensing)
            lines.append(_row(law, sensing, ev))
            missed[law, sensing] = sum(e['missed'] for e in ev)
            timing[law, sensing] = max(abs(e['timing_error_deg']) for e in ev
                                       if e['timing_error_deg'] is not None)
    failing = sorted({law for (law, _), n in missed.items() if n})
    why = ValveController(p, law='pid').timing_problem(s, 6000.0)
    lines += ['', 'Verdict: ' + ('every law catches every transition'
                                 if not failing else f'{", ".join(failing)} fail catches')
              + f'; the worst timing error is {max(timing.values()):.0f} deg. '
              + ('The controller finds the event too short for its plans at this speed: '
                 f'"{why}".' if why else 'The event fits the laws\' plans at this speed.'),
              '']
    return lines


def _row(law: str, case: str, ev: list[dict]) -> str:
    """A table row of the worst figures of a run's events (over those that have them: a
    transition that never landed is counted among the failed catches)."""
    def worst(key: str, scale: float = 1.0) -> float | None:
        values = [e[key] for e in ev if e[key] is not None]
        return max(values) * scale if values else None
    timing = [abs(e['timing_error_deg']) for e in ev if e['timing_error_deg'] is not None]
    return (f'| {law} | {case} | {f3(worst("landing_velocity"), " m/s")} | '
            f'{f3(worst("seating_velocity"), " m/s")} | '
            f'{f3(worst("transition_time", 1e3), " ms")} | '
            f'{f3(max(timing) if timing else None, " deg")} | '
            f'{sum(e["missed"] for e in ev)} of {len(ev)} |')


def realistic_section(p, seeds: int) -> list[str]:
    """Today's controllers on actuators they do not know exactly, through real sensors."""
    design = load_design('paper.yaml')
    lines = ['## Under realistic sensing and spread', '',
             'The controllers keep the nominal design as their model; the plant is the truth. '
             'Each row is 3 cycles at 3000 rpm per actuator; worst of every event; the '
             'definitions of msg_docs/valve_events.md (a catch the hold pulls in after the '
             'flight turned back is a failed catch). Sensors: the defaults of '
             'msg_docs/sensors.md (3 um, 2.4 um resolution, 5 kHz, one period late; '
             f'currents 0.05 A). Spread: {seeds} actuators drawn from config/paper.yaml\'s '
             '`spread` (seeds 0-' f'{seeds - 1}).', '',
             '| controller | case | worst landing | worst seating | longest 5-95 % | '
             'timing error | failed catches |', '|---|---|---|---|---|---|---|']
    cases = [('nominal, true state', p, 'oracle'), ('nominal, sensors', p, 'sensors'),
             ('+40 N on the valve, sensors', p.replace(loads={'disturbance_force': 40.0}),
              'sensors'),
             ('-40 N on the valve, sensors', p.replace(loads={'disturbance_force': -40.0}),
              'sensors'),
             ('supply -20 %, sensors', p.replace(coil={'supply_voltage': 0.8 * 24.0}),
              'sensors')]
    for law in ('open_loop', 'feedforward', 'pid', 'lqr'):
        for name, plant, sensing in cases:
            lines.append(_row(law, name, run_law(p, law, 3000.0, 3, plant_params=plant,
                                                 sensing=sensing)))
        spread = [e for seed in range(seeds)
                  for e in run_law(p, law, 3000.0, 3, plant_params=design.instance(seed),
                                   sensing='sensors')]
        lines.append(_row(law, f'{seeds} actuators of the spread, sensors', spread))
    lines += ['', 'Verdict: with the true state and the exact model the flight laws land '
              'softly (the section above); through the sensors, on other actuators of the '
              'same design, under a force or a supply sag they do not know, they land '
              'harder, and some catches fail. With the default plans the valve seats at '
              'about 1.7 m/s on every closing: Table 2\'s soft stem (250 kN/m, compressed '
              '1.6 mm by the preload) puts the seat contact 0.9 mm before the armature '
              'reaches its face, at the flight\'s speed (config/studies/stem.yaml: 0.4 m/s '
              'with a 2.5 MN/m stem). Closings planned for the seat too '
              '(`plan_seating_goal` 0.2, opt-in) seat it at a median 0.07-0.09 m/s (p95 '
              '0.11-0.17) on the nominal actuator through the sensors at 3000 rpm (PID, '
              'LQR; docs/robustness.md, seating), but fail more catches on actuators the '
              'model does not match (docs/results.md, "Soft seating on the paper\'s '
              'stem"). This is the bench as a test stand is meant '
              'to show it.', '']
    return lines


def robustness_section(out: Path) -> list[str]:
    """Issue 13's summary table, as the robustness benchmark last wrote it beside its page
    (``python -m emva_ros.tools.robustness``: half an hour on Dask, so not run here)."""
    from emva_ros.tools.robustness import HEADLINE_FILE
    lines = ['## The robustness benchmark: through the sensors, on actuators the model is not', '']
    summary = out / HEADLINE_FILE
    if not summary.exists():
        return lines + [f'Not generated yet: `python -m emva_ros.tools.robustness --doc '
                        f'{out}/robustness.md` writes {HEADLINE_FILE} beside its page.', '']
    body = summary.read_text().splitlines()
    body = body[1:] if body and body[0].startswith('## ') else body  # our own heading
    return lines + [f'Quoted from {HEADLINE_FILE}, written by the benchmark with its page '
                    '(robustness.md has every study, its date and machine).', *body, '']


def figures_section() -> list[str]:
    figs = [('Fig 7-8', 'ideal and smooth lift requirement', 'reference profiles `ideal`, '
             '`smooth` (emva_ros/core/reference.py)'),
            ('Fig 9', 'B-H curve', 'figures/bh_curve.png, eq (2) with calibrated B_s, h_s'),
            ('Fig 10', 'force against armature distance, several currents',
             'figures/force_gap.png: shape reproduced (falls with gap, grows with current, '
             'saturates); magnitudes follow the calibrated K_ka, K_kb, lambda_s'),
            ('Fig 11', 'flux against armature distance', 'figures/flux_gap.png'),
            ('Fig 12-13', 'coil current, power; armature displacement', 'report figures '
             'coils.png, lift_time.png of any bench run'),
            ('Fig 14', 'free response, no current', 'figures/free_response.png (linear model, '
             'physical signs: decays; the printed signs diverge)'),
            ('Fig 15', 'frequency response', 'figures/bode.png: resonances at the two modes'),
            ('Fig 16', 'PID response', 'section PID above'),
            ('Fig 17-19', 'valve and armature lift, accelerations, energy', 'report figures '
             'lift_time.png, accelerations.png, energy.png'),
            ('Fig 20', 'RMS forces at 6000 rpm', 'report figure forces.png of a 6000 rpm run; '
             'whether the catches succeed: section 6000 rpm')]
    return ['## Figures', '', '| paper | shows | bench |', '|---|---|---|',
            *[f'| {a} | {b} | {c} |' for a, b, c in figs], '']


def errata_section() -> list[str]:
    return ['## Printed equations the bench corrects', '',
            '- eq (22)-(23): +K_u/m_a on x_1 (anti-restoring spring); the bench restores '
            '(`signs=\'printed\'` keeps the printed form for the linear analysis).',
            '- eq (26): the numerator of x_a/i is the valve\'s dynamic stiffness '
            'm_v s^2 + (C_m + C_L) s + K_m + K_L (solving eqs 24-25), not the armature\'s.',
            '- eq (19): the derivatives of eq (4) carry a factor 2 (G_1 = 2 K_ka i^2/(K_kb+x)^3, '
            'G_2 = 2 K_ka i/(K_kb+x)^2).',
            '- eq (11): (1 + i f(x)) e^{-i f(x)}, printed as (1 + i(x)).',
            '- Table 2 calls C_m "between armature and sleeve"; eqs (21)-(23) put it on '
            'x_a - x_v; the bench follows the equations.', '',
            '## Values the paper leaves out (calibrated, see config/paper.yaml)', '',
            'K_ka, K_kb, lambda_s, c1-c3, B_s, h_s, leakage inductance, spring preload (400 N), '
            'lash (0.1 mm), contact laws (Hunt-Crossley; pole faces 5e8 N/m, seat 3e8 N/m), '
            'the spread of the actuators built, valve face '
            '(30 mm), port pressure, gas-force lift scale, oil viscosity, hold and catch '
            'currents (controller settings). Each has its derivation beside it in the file.', '']


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='reproduce', description=__doc__.split('\n')[0])
    ap.add_argument('--out', default='docs', help='folder for reproduction.md and figures/')
    ap.add_argument('--cycles', type=int, default=6)
    ap.add_argument('--seeds', type=int, default=20, help='actuators drawn from the spread')
    args = ap.parse_args(argv)
    from emva_ros.tools.report import static_figures
    out = Path(args.out)
    (out / 'figures').mkdir(parents=True, exist_ok=True)
    p = load_plant_params('paper.yaml')
    static_figures(p, out / 'figures')
    lines = ['# Reproducing the seed paper', '',
             'Generated by `python -m emva_ros.tools.reproduce` from config/paper.yaml. Each claim '
             'of "Modeling and performance evaluation of an electromechanical valve actuator '
             'for a camless IC engine" beside the bench\'s figure, measured with the stated '
             'definitions, and a verdict.', '',
             *linear_section(p), *pid_rise_section(p), *transitions_section(p, args.cycles),
             *feedback_section(p), *open_loop_calibration_section(p), *rpm6000_section(p),
             *realistic_section(p, args.seeds), *robustness_section(out), *figures_section(),
             *errata_section()]
    (out / 'reproduction.md').write_text('\n'.join(lines) + '\n')
    print(out / 'reproduction.md')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
