"""Soft landing against soft seating on closing, for the plans' family of catch profiles.

    python -m emva_ros.tools.seating [--plant FILE]

A closing flight ends twice: the valve meets its seat when the armature is still the
stem's unloading plus the lash from the upper face (0.9 mm with Table 2's 250 kN/m stem,
compressed 1.6 mm by the preload; config/studies/stem.yaml varies it), then the armature
lands. The flight plans (core/plan.py) hold a constant catch-coil flux, then step to the
soft-capture flux; this searches that family
(and a three-stage one: a second flux level in between) on the model, flown from the open
face with the plan's sequencer, and prints the Pareto front of (armature landing speed,
valve seating speed): the softest seating reachable for each landing speed. Issue 13
measured with it why the valve seats at about 1.7 m/s whenever the armature lands softly:
after the seat the constant capture flux accelerates the armature over its last 0.9 mm.
The seated closings' family (``plan_seating_goal``, core/plan.py: a late catch-flux ramp,
then the armature flown into its face on a speed reference) is searched too: it lands and
seats softly at once, at a stall edge.
"""
from __future__ import annotations

import argparse
import itertools
import math
from dataclasses import replace

import numpy as np

from emva_ros.core import plan
from emva_ros.core.controller import ValveController
from emva_ros.core.flight import ControllerSettings
from emva_ros.core.params import load_plant_params

PERIOD = 1e-4  # s
CLOSING = -1


class StagedFlight(plan._ProfileFlight):
    """Catch flux ``flux`` until ``ramp_time``, ``middle`` until ``middle_end``, then the
    soft-capture flux [Wb, s from the command]."""

    def __init__(self, p, s, flux, ramp_time, middle, middle_end, soft) -> None:
        super().__init__(p, s, PERIOD, flux, ramp_time, soft)
        self.middle, self.middle_end = middle, middle_end

    def demand(self, m, flight):
        tau = flight.tau(m.t)
        lam = self.flux if tau < self.ramp_time else (
            self.middle if tau < self.middle_end else self.soft_flux)
        return self.flux_current(lam, self.model.half - flight.direction * m.x_a)


def fly(p, s, law, limit: float = 0.016) -> tuple[float, float | None, float]:
    """(landing speed [m/s], seating speed [m/s] or None, landing time [s]) of a closing
    on the model within ``limit`` [s] (inf: none; a flight that turns back first, a
    failed catch as the events count it, does not land)."""
    f = plan._flight(p, CLOSING, replace(s, plan_max_time=limit), PERIOD, law, True)
    return f.landing, (f.seating if math.isfinite(f.seating) else None), f.time


def front(rows: list[tuple]) -> list[tuple]:
    """The rows no other beats on both landing and seating speed (by landing speed)."""
    out, best = [], math.inf
    for row in sorted(rows):
        if row[1] < best:
            best = row[1]
            out.append(row)
    return out


def two_stage(p, s) -> list[tuple]:
    """(landing, seating, time, profile) of every landed closing of the plans' family."""
    soft = plan.soft_capture_flux(p, s, CLOSING)
    rows = []
    for f, r in itertools.product(np.linspace(0.1, 1.2, 23), np.arange(0.0, 0.0104, 2.5e-4)):
        land, seat, t = fly(p, s, StagedFlight(p, s, f * soft, r, soft, r, soft))
        if math.isfinite(land) and seat is not None:
            rows.append((land, seat, t, f'flux {f:.2f} x soft until {r * 1e3:.2f} ms'))
    return rows


def three_stage(p, s) -> list[tuple]:
    """The same with a second flux level (x soft) for a while after the first."""
    soft = plan.soft_capture_flux(p, s, CLOSING)
    rows = []
    for f1, r1, f2, d2 in itertools.product(
            np.linspace(0.2, 1.0, 5), np.arange(2e-3, 7e-3, 5e-4), np.linspace(0.0, 1.2, 7),
            np.arange(2.5e-4, 3e-3, 5e-4)):
        land, seat, t = fly(p, s, StagedFlight(p, s, f1 * soft, r1, f2 * soft, r1 + d2, soft))
        if math.isfinite(land) and seat is not None:
            rows.append((land, seat, t, f'{f1:.2f} until {r1 * 1e3:.2f} ms, {f2:.2f} for '
                         f'{d2 * 1e3:.2f} ms'))
    return rows


def seated(p, s) -> list[tuple]:
    """The seated closings' family: zero catch flux until a ramp start, a ramp of each of
    plan.RAMP_SLOPES until the seat, then the creep into the face (as plan._seated flies
    them: a flight that turns back first is not landed)."""
    rows = []
    window = s.plan_max_time
    for slope, r in itertools.product(plan.RAMP_SLOPES, np.arange(0.0, window, 2.5e-4)):
        land, seat, t = fly(p, s, plan._SeatedFlight(p, s, PERIOD, r, slope),
                            plan.SEATED_WINDOW * window)
        if math.isfinite(land) and seat is not None:
            rows.append((land, seat, t, f'ramp from {r * 1e3:.2f} ms at {slope:.0f} Wb/s'))
    return rows


def search(p, s) -> dict[str, list[tuple]]:
    """Every landed closing of each profile family."""
    return {'two-stage (the plans)': two_stage(p, s), 'three-stage': three_stage(p, s),
            'seated (plan_seating_goal)': seated(p, s)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='seating', description=__doc__.split('\n')[0])
    ap.add_argument('--plant', default='paper.yaml', help='plant parameter file')
    args = ap.parse_args(argv)
    p = load_plant_params(args.plant)
    s = plan.plan_settings(ValveController(p, ControllerSettings(), law='pid').settings)
    for family, rows in search(p, s).items():
        print(f'{family}: {len(rows)} closings landed; Pareto front (landing, seating):')
        for land, seat, t, how in front(rows):
            print(f'  landing {land:5.3f} m/s  seating {seat:5.3f} m/s  lands at '
                  f'{t * 1e3:5.2f} ms  ({how})')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
