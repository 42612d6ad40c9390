"""What an actuator can do, derived from its plant parameters (SI): the currents, times and
loads that the controllers' defaults, the flight windows, the reference's transition and
the timing checks start from, so that nothing in the code is tied to the paper's numbers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from emva_ros.core.magnet import make_magnet
from emva_ros.core.params import PlantParams

HOLD_MARGIN = 1.5  # holding pull / the larger face's spring load
WINDOW_HALF_PERIODS = 2.0  # a flight window: this many free half-periods


@dataclass(frozen=True)
class Actuator:
    """Derived figures of one actuator (see ``describe``)."""

    stroke: float  # armature travel between the pole faces [m]
    lift: float  # full valve lift [m]
    half_period: float  # free spring flight from face to face, undamped [s]
    max_current: float  # supply / resistance [A]
    load_closed: float  # spring force pushing the held armature off the upper face [N]
    load_open: float  # ... off the lower face (valve open, stem static) [N]
    hold_current: float  # pulls HOLD_MARGIN x the larger load at the face [A]
    catch_current: float  # pulls the larger load at an eighth of the stroke [A]
    release_time: float  # hold flux down to the load's flux at -supply [s]
    flight_window: float  # longest flight a catch may take [s]
    opening_lead: float  # a free opening, from motion to 50 % lift [s]
    closing_lead: float  # a free closing, from motion to 50 % lift [s]
    closing_seat: float  # a free closing, from motion to the valve's seat [s]

    def as_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


def describe(p: PlantParams) -> Actuator:
    """The derived figures of the actuator ``p``.

    * half period: pi sqrt((m_a + m_v) / (k_u + k_l)), the masses swinging together on both
      springs (the stem taken rigid): the time a spring-driven transition needs;
    * face loads: closed, the upper spring at the upper face (the stem relaxed by the lash);
      open, the upper spring plus the lower spring through the stem, the valve in static
      balance (x_v = k_m / (k_m + k_l) x_a);
    * release time: the holding flux decays to the flux that just balances the load at
      the supply voltage (dlambda/dt = -V - R i, eq 6): the least delay from the release
      command to motion;
    * the free flight's 50 % lift and (closing) seat: the armature swings as
      x = -d (s/2) cos(pi t / T) from face to face (d = +1 opening), the valve with it
      through the static stem (x_v = r x_a, r = k_m / (k_m + k_l)); the valve meets its
      seat at x_a = x_seat / r, about a millimetre before the armature's face.
    """
    m, coil = p.mechanics, p.coil
    mag = make_magnet(p.magnet)
    half = 0.5 * p.stroke
    r = m.k_m / (m.k_m + m.k_l)
    closed = m.preload_force + m.k_u * half
    opened = (m.k_l * r + m.k_u) * half
    load = max(closed, opened)
    ipm = p.magnet.pm_bias_current
    hold = mag.current_for_force(HOLD_MARGIN * load, 0.0) - ipm
    catch = mag.current_for_force(load, p.stroke / 8.0) - ipm
    i_max = coil.supply_voltage / coil.resistance
    lam_hold = mag.flux(hold + ipm, 0.0)
    lam_load = mag.flux(mag.current_for_force(load, 0.0), 0.0)
    release = (lam_hold - lam_load) / (coil.supply_voltage + coil.resistance * hold)
    t_half = math.pi * math.sqrt(m.moving_mass / (m.k_u + m.k_l))

    def reach(x_a: float, direction: int) -> float:
        """When the free flight passes armature position ``x_a`` [s after motion]."""
        return t_half / math.pi * math.acos(max(-1.0, min(1.0, -direction * x_a / half)))

    x50 = (p.seat_position + 0.5 * m.lift) / r  # the armature at 50 % lift
    return Actuator(p.stroke, m.lift, t_half, i_max, closed, opened, hold, min(catch, i_max),
                    release, WINDOW_HALF_PERIODS * t_half, reach(x50, 1), reach(x50, -1),
                    reach(p.seat_position / r, -1))
