"""Fault injection and the watchdog (issue 6): each fault has its documented effect."""
import json
import math

import pytest

from emva_ros.core.controller import ValveController
from emva_ros.core.faults import Faults
from emva_ros.core.plant import Plant
from emva_ros.core.simulation import measure


def opening(paper, faults: Faults, steps: int = 120):
    """An open-loop opening under ``faults``: (impacts, plant)."""
    ctl = ValveController(paper, law='open_loop', phase='closed')
    plant = Plant(paper)
    plant.reset('closed', current_upper=ctl.settings.hold_current)
    plant.faults = faults
    impacts = []
    for _ in range(steps):
        impacts += plant.step(*ctl.step(measure(plant), True))
    return impacts, plant


def landed(impacts):
    return [i for i in impacts if i.surface == 'lower_pole']


def test_healthy_opening_lands(paper):
    impacts, _ = opening(paper, Faults())
    assert landed(impacts)


def test_open_lower_coil_makes_the_catch_miss(paper):
    impacts, plant = opening(paper, Faults(open_coil='lower'))
    assert not landed(impacts)
    assert plant.coil_currents()[1] == pytest.approx(0.0, abs=1e-9)


def test_supply_sag_clips_the_commands(paper):
    _, plant = opening(paper, Faults(supply_scale=0.5), steps=5)
    assert max(abs(v) for v in plant.applied) <= 12.0 + 1e-12


def test_a_hot_coil_on_a_sagged_supply_cannot_catch_a_closing_at_all(paper):
    """The robustness grid's envelope (config/studies/envelope.yaml): a coil 90 K above
    20 C (R +35 %) with the supply at 80 % drives at most about 41 A. After the valve
    seats, the armature flies its last millimetre alone against the upper spring; even
    the most pull the catching coil can give, full current from the release command on,
    on the true state, leaves it short: it turns back before its face, every closing (a
    failed catch by the definition, whatever the law). At full supply it lands. (On the
    nominal actuator at 80 % the closings go from all caught at 60 K to all failed at
    75 K, for this open loop and for the learning law alike; the spread's coils run 0-100
    K above 20 C.)"""
    from emva_ros.core.controller import ControllerSettings
    from emva_ros.core.reference import EngineSettings
    from emva_ros.core.simulation import bench, cycles_duration
    hot = paper.replace(coil={'resistance': paper.coil.resistance * (1 + 0.00393 * 90)})
    full_pull = ControllerSettings(catch_current=68.0, catch_delay=0.0)
    failures = {}
    for supply in (1.0, 0.8):
        sim = bench(hot, 'open_loop', EngineSettings(rpm=3000.0), model=paper,
                    settings=full_pull, sensing='oracle')
        sim.plant.faults = Faults(supply_scale=supply)
        events = [e for e in sim.run(cycles_duration(5, 3000.0)).events if e.cycle >= 2]
        closings = [e for e in events if e.kind == 'closing']
        assert len(closings) >= 3
        failures[supply] = [e.failure for e in closings]
        assert all(e.failure is None for e in events if e.kind == 'opening')
    assert failures[1.0] == [None] * len(failures[1.0])
    assert all(f and f.startswith('turned back') for f in failures[0.8]), failures[0.8]


def test_added_friction_slows_the_flight(paper):
    healthy, _ = opening(paper, Faults())
    rubbing, _ = opening(paper, Faults(added_friction=300.0))
    assert not landed(rubbing) or landed(rubbing)[0].speed < landed(healthy)[0].speed


def test_gas_spike_pushes_the_seated_valve_closed(paper):
    plant = Plant(paper)
    plant.reset('closed', current_upper=9.0)
    quiet = plant.signals().gas
    plant.faults = Faults(gas_spike=1e6, gas_spike_until=plant.t + 1e-3)
    assert plant._load() == pytest.approx(quiet - 1e6 * paper.face_area, rel=1e-6)
    plant.t += 2e-3
    assert plant._load() == pytest.approx(quiet, abs=1e-9)


def test_a_sensor_offset_shifts_what_the_controller_reads_not_the_physics(paper):
    from emva_ros.core.rig import Rig
    from emva_ros.core.sensors import SensorSettings
    plant = Plant(paper)
    plant.reset('closed', current_upper=9.0)
    rig = Rig(plant, SensorSettings(ideal=True))
    s = plant.signals()
    assert rig.read(s).x_a == s.x_a
    plant.faults = Faults(sensor_offset=1e-4)
    assert rig.read(s).x_a == pytest.approx(s.x_a + 1e-4)
    assert plant.signals().x_a == s.x_a


@pytest.mark.parametrize('bad', [dict(open_coil='both'), dict(supply_scale=-1.0),
                                 dict(added_friction=math.nan)])
def test_bad_fault_values_are_refused(bad):
    with pytest.raises(ValueError):
        Faults(**bad)


def test_fault_parameters_and_watchdog_through_the_node(ros_context, executor):
    """Live fault set -> fault event; free-running, time starts with the first command
    (none: the plant holds still); commands that stop -> watchdog, coils de-energized;
    undecodable commands dropped; commands back -> recovered."""
    import rclpy
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from support import spin_for, spin_until

    from emva_ros.nodes.plant_node import PlantNode
    plant = PlantNode(context=ros_context, parameter_overrides=[
        Parameter('lockstep', value=False), Parameter('real_time_factor', value=1.0),
        Parameter('watchdog_periods', value=20)])
    probe = rclpy.create_node('probe', context=ros_context)
    faults = []
    probe.create_subscription(String, 'emva/faults', lambda m: faults.append(
        json.loads(m.data)), 100)
    cmd = probe.create_publisher(JointState, 'emva/command', 10)
    executor.add_node(plant)
    executor.add_node(probe)
    result = plant.set_parameters([Parameter('fault.supply_scale', value=2.0)])[0]
    assert not result.successful and 'fault.supply_scale' in result.reason
    assert 'Max: 1.5' in result.reason  # what is allowed (rclpy's range check)
    ro = plant.set_parameters([Parameter('control_period', value=2e-4)])[0]
    assert not ro.successful and 'control_period' in ro.reason and 'read-only' in ro.reason
    assert plant.plant.period == 1e-4
    assert plant.set_parameters([Parameter('fault.supply_scale', value=0.8)])[0].successful
    assert plant.plant.faults.supply_scale == 0.8
    spin_for(executor, 0.3)
    assert plant.gate.steps == 0 and not plant.watchdog_tripped  # waits for a controller
    spin_until(executor, lambda: cmd.get_subscription_count() > 0, what='the plant')
    cmd.publish(JointState(effort=[0.0, 0.0]))  # the first command starts the clock
    spin_for(executor, 0.5)  # well over 20 periods of 100 us without a command
    assert plant.gate.steps > 20 and plant.watchdog_tripped
    assert plant.last_volts == (-plant.plant.supply, -plant.plant.supply)
    for junk in (b'\x00\x01\x00\x00\xff\xff', b'\x00\x00\x00\x00' + bytes(40)):
        cmd.publish(junk)  # truncated, then big-endian CDR: dropped, not a command
        spin_for(executor, 0.05)
    assert plant.watchdog_tripped and plant.context.ok()
    for _ in range(5):
        cmd.publish(JointState(effort=[0.0, 0.0]))
        spin_for(executor, 0.05)  # each command recovers; 20 periods later it trips again
    spin_for(executor, 0.2)
    kinds = [f['kind'] for f in faults]
    assert kinds[:3] == ['fault_injected', 'watchdog', 'watchdog_recovered'], kinds
    probe.destroy_node()
    plant.destroy_node()
