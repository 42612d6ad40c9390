"""The node suite in-process (issue 3): closed loop, bag, determinism, pacing, swaps.

Each bench builds its own rclpy Context; DDS stays on loopback with this session's
random domain id (test/conftest.py).
"""
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from emva_ros.bench import Bench, load_settings


def make_bench(tmp_path: Path, name: str, **settings) -> Bench:
    s = load_settings('bench.yaml')
    s.update(settings)
    run_dir = tmp_path / name
    run_dir.mkdir()
    return Bench(s, run_dir, quiet=True)


def read_bag(path: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)  # every message must decode
            out.setdefault(conn.topic, []).append(bytes(raw))
    return out


def test_closed_loop_five_cycles_and_the_bag_holds_every_message(tmp_path):
    """The default bench (PID): five cycles, every catch made and soft, every message
    in the bag."""
    bench = make_bench(tmp_path, 'run', cycles=5)
    assert bench.nodes['controller'].ctl.law.name == 'pid'
    summary = bench.run()
    events = summary['events']
    assert [e['kind'] for e in events] == ['opening', 'closing'] * 5
    assert not any(e['missed'] for e in events)
    assert summary['totals']['missed_catches'] == 0
    assert summary['totals']['max_landing_velocity_m_s'] <= 0.23
    bag = read_bag(Path(summary['bag']))
    assert {t: len(m) for t, m in bag.items()} == summary['published']
    assert len(bag['/emva/valve_events']) == 10
    assert summary['published']['/emva/state'] >= summary['control_steps']
    clock_ticks = summary['sim_time_s'] / 1e-3  # clock_period 1 ms
    assert abs(summary['published']['/clock'] - clock_ticks) <= 2


def test_log_times_are_the_messages_simulated_times(tmp_path):
    """Stamped messages are logged at their stamps; unstamped forces at the stamp of the
    state published with them (the clock ticks only every millisecond)."""
    summary = make_bench(tmp_path, 'run', cycles=1).run()
    times: dict[str, list[int]] = {}
    reference: set[int] = set()  # the instants of every reference point
    with AnyReader([Path(summary['bag'])]) as reader:
        for conn, log_time, raw in reader.messages():
            times.setdefault(conn.topic, []).append(log_time)
            if conn.msgtype in ('sensor_msgs/msg/JointState',
                                'trajectory_msgs/msg/JointTrajectory'):
                msg = reader.deserialize(raw, conn.msgtype)
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                assert log_time == stamp
            if conn.topic == '/emva/reference':
                reference.update(stamp + p.time_from_start.sec * 10**9
                                 + p.time_from_start.nanosec for p in msg.points)
    states = sorted(set(times['/emva/state']))
    assert sorted(set(times['/emva/forces'])) == states
    assert len(states) > 300 and max(b - a for a, b in zip(states, states[1:])) == 100_000
    # the reference is sampled at every state's instant exactly (same nanosecond grid)
    assert set(states) <= reference


def test_two_lockstep_runs_give_identical_state_sequences(tmp_path):
    bags = []
    for name in ('a', 'b'):
        summary = make_bench(tmp_path, name, controller='open_loop', cycles=1).run()
        bags.append(read_bag(Path(summary['bag'])))
    a, b = bags
    # re-sends at start-up repeat t_0; compare the sequence of distinct states
    dedup = lambda msgs: [m for i, m in enumerate(msgs) if i == 0 or m != msgs[i - 1]]  # noqa
    sa, sb = dedup(a['/emva/state']), dedup(b['/emva/state'])
    assert len(sa) > 300 and sa == sb
    assert a['/emva/valve_events'] == b['/emva/valve_events']


def test_paced_run_never_runs_ahead_of_wall_time(tmp_path):
    factor = 0.05
    bench = make_bench(tmp_path, 'paced', controller='open_loop', cycles=1,
                       real_time_factor=factor)
    plant = bench.plant
    samples = []
    wall0, sim0 = time.monotonic(), plant.plant.t
    while plant.plant.t - sim0 < 0.01:  # 100 periods, 0.2 s of wall time
        bench.executor.spin_once(timeout_sec=0.05)
        samples.append((time.monotonic() - wall0, plant.plant.t - sim0))
    bench.finish(0.0, 0.0, False)
    assert samples[-1][1] >= 0.01
    for wall, sim in samples:
        # the plant sleeps off any lead over 1 ms; one period of slack for the last step
        assert sim <= factor * (wall + 2e-3) + plant.plant.period


def test_live_controller_swap_through_the_parameter_service(tmp_path):
    """pid -> lqr -> open_loop while running; an invalid name is refused and changes
    nothing, the valve keeps opening and closing. Both swaps happen in flight, where the
    demand is blended (the blend itself is verified exactly in test_controller.py)."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    bench = make_bench(tmp_path, 'swap', controller='pid', cycles=6)
    ctl_node = bench.nodes['controller']
    client = ctl_node.create_client(SetParameters, '/controller/set_parameters')
    assert client.wait_for_service(timeout_sec=5.0)

    def set_type(name: str):
        fut = client.call_async(SetParameters.Request(
            parameters=[Parameter('controller_type', value=name).to_parameter_msg()]))
        while not fut.done():
            bench.executor.spin_once(timeout_sec=0.05)
        return fut.result().results[0]

    ctl = ctl_node.ctl

    def run_until(cycle):
        while bench.cycle() < cycle:
            bench.executor.spin_once(timeout_sec=0.05)

    run_until(1.0 + 50.0 / 720.0)  # 40 deg after the opening command: in flight
    assert ctl_node.ctl.phase == 'opening'
    result = set_type('lqr')
    assert result.successful
    t_lqr = bench.plant.plant.t
    assert ctl_node.ctl.blend is not None  # mid-flight: the demand is being blended
    run_until(2.0 + 260.0 / 720.0)  # 30 deg after the closing command: in flight
    assert ctl_node.ctl.phase == 'closing'
    bad = set_type('bogus')
    assert not bad.successful and 'controller_type' in bad.reason and 'bogus' in bad.reason
    assert ctl_node.ctl.law.name == 'lqr' and ctl_node.value('controller_type') == 'lqr'
    result = set_type('open_loop')
    assert result.successful
    t_ol = bench.plant.plant.t
    assert ctl.blend is not None
    run_until(6.0)
    summary = bench.finish(0.0, 0.0, False)
    assert [s.new for s in ctl_node.ctl.switches] == ['lqr', 'open_loop']
    switch_events = read_bag(Path(summary['bag']))['/emva/controller_events']
    assert len(switch_events) == 2
    # after the return to open loop every transition is caught
    late = [e for e in summary['events'] if e['command_time_s'] > t_ol + 0.005]
    assert len(late) >= 4 and not any(e['missed'] for e in late)
    # the valve kept moving in every cycle
    cycles = {e['cycle'] for e in summary['events'] if e['transition_time_ms'] is not None}
    assert cycles >= set(range(6))
    assert ctl.switches[0].t == pytest.approx(t_lqr, abs=2e-4)
    assert ctl.switches[1].t == pytest.approx(t_ol, abs=2e-4)


def test_bad_commands_are_rejected_or_clamped_and_reported(tmp_path):
    from sensor_msgs.msg import JointState
    bench = make_bench(tmp_path, 'faults', controller='open_loop', cycles=1)
    plant = bench.plant
    faults = []
    sub = plant.create_subscription(
        __import__('std_msgs.msg', fromlist=['String']).String, 'emva/faults',
        lambda m: faults.append(m.data), 10)
    assert plant.checked_volts(JointState(effort=[float('nan'), 0.0])) is None
    assert plant.checked_volts(JointState(effort=[100.0, -100.0])) == (24.0, -24.0)
    assert plant.checked_volts(JointState(effort=[1.0])) is None
    assert plant.rejected_commands == 1
    end = time.monotonic() + 5
    while len(faults) < 3 and time.monotonic() < end:
        bench.executor.spin_once(timeout_sec=0.05)
    kinds = [__import__('json').loads(f)['kind'] for f in faults]
    assert kinds == ['command_non_finite', 'command_clamped', 'command_malformed']
    plant.destroy_subscription(sub)
    bench.finish(0.0, 0.0, False)


def test_report_from_a_recorded_bag_has_every_figure_and_event(tmp_path):
    from emva_ros.report import FIGURES, write_report
    summary = make_bench(tmp_path, 'rep', controller='open_loop', cycles=1).run()
    report = write_report(summary['bag'], tmp_path / 'report')
    for name in FIGURES:
        assert (tmp_path / 'report' / f'{name}.png').stat().st_size > 5000, name
    text = report.read_text()
    rows = [ln for ln in text.splitlines() if ln.startswith('| ') and '| opening |' in ln
            or '| closing |' in ln]
    assert len(rows) == len(summary['events']) == 2
    for n, e in enumerate(summary['events']):
        assert f"| {n} | {e['cycle']} | {e['kind']} |" in text


def test_engine_speed_and_timing_change_live_with_a_ramp(tmp_path):
    """rpm with rpm_ramp and the valve timing are live reference parameters; an
    out-of-range speed is refused naming the parameter."""
    from rclpy.parameter import Parameter
    bench = make_bench(tmp_path, 'live', cycles=2)
    ref = bench.reference
    while bench.cycle() < 0.2:
        bench.executor.spin_once(timeout_sec=0.05)
    bad = ref.set_parameters([Parameter('rpm', value=20000.0)])[0]
    assert not bad.successful and 'rpm' in bad.reason
    ok = ref.set_parameters([Parameter('rpm_ramp', value=20000.0),
                             Parameter('rpm', value=4000.0), Parameter('close_deg', value=250.0)])
    assert all(r.successful for r in ok)
    t0, rpm0 = bench.plant.plant.t, ref.engine.rpm
    while bench.plant.plant.t < t0 + 0.02:  # 20 ms at 20000 rpm/s: +400 rpm
        bench.executor.spin_once(timeout_sec=0.05)
    assert rpm0 == pytest.approx(3000.0)
    assert ref.engine.rpm == pytest.approx(3400.0, abs=5.0)
    assert ref.engine.settings.close_deg == 250.0
    bench.finish(0.0, 0.0, False)


def nodes_file(tmp_path: Path, **changes: dict) -> str:
    """config/nodes.yaml with ``changes`` (node name -> parameters) applied."""
    import yaml

    from emva_ros.core.params import resolve_config
    nodes = yaml.safe_load(Path(resolve_config('nodes.yaml')).read_text())
    for node, params in changes.items():
        nodes[node]['ros__parameters'].update(params)
    path = tmp_path / 'nodes.yaml'
    path.write_text(yaml.safe_dump(nodes))
    return str(path)


def test_a_free_running_plant_samples_the_reference_trajectory(tmp_path):
    """lockstep false: the plant steps on its wall timer (5x slow motion) and takes the
    reference at each period from the trajectory: the valve events are detected and the
    catches made."""
    params = nodes_file(tmp_path, plant={'lockstep': False, 'real_time_factor': 0.2})
    bench = make_bench(tmp_path, 'free', cycles=1, parameters=params)
    plant = bench.plant
    plant.stop_cycle = 1
    end = time.monotonic() + 30  # 40 ms simulated take 0.2 s of wall time
    while not plant.done.done() and time.monotonic() < end:
        bench.executor.spin_once(timeout_sec=0.05)
    summary = bench.finish(0.0, 0.0, False)
    assert plant.done.done(), 'the plant never saw the reference reach the next cycle'
    assert [e['kind'] for e in summary['events']] == ['opening', 'closing']
    assert summary['totals']['missed_catches'] == 0
    assert not plant.watchdog_tripped


def test_a_horizon_shorter_than_the_clock_period_never_stalls_the_loop(tmp_path):
    """/clock every 5 ms, reference horizon 1 ms: the plant ticks /clock whenever the
    trajectory runs out, so the loop does not wait for a re-send and the landings are the
    default run's."""
    params = nodes_file(tmp_path, plant={'clock_period': 5e-3}, reference={'horizon': 1e-3})
    summary = make_bench(tmp_path, 'short', cycles=1, parameters=params).run()
    # one re-send at start-up (the first state goes out before the others have matched);
    # without the early ticks the plant would stall, and re-send, every 1.1 ms
    assert summary['resends'] <= 1
    assert [e['kind'] for e in summary['events']] == ['opening', 'closing']
    assert summary['totals']['max_landing_velocity_m_s'] <= 0.23
    # in each 5 ms: the regular tick, then one each time 1 ms of trajectory + 1 period ran
    # out (at 1.1, 2.2, 3.3 and 4.4 ms)
    assert abs(summary['published']['/clock'] - 5 * summary['sim_time_s'] / 5e-3) <= 2
