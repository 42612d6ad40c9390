"""The node suite in-process (issue 3): closed loop, bag, determinism, pacing, swaps.

Each bench builds its own rclpy Context (the ``make_bench`` fixture shuts it down); DDS
stays on loopback with this session's random domain id (test/conftest.py).
"""
import json
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader
from support import spin_until


def read_bag(path: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)  # every message must decode
            out.setdefault(conn.topic, []).append(bytes(raw))
    return out


def test_closed_loop_five_cycles_and_the_bag_holds_every_message(make_bench):
    """The default bench (PID): five cycles, every catch made and soft, every message
    in the bag."""
    bench = make_bench('run', cycles=5)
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
    # summary.json (events streamed into it) and events.jsonl (one line as each closed)
    on_disk = json.loads((bench.run_dir / 'summary.json').read_text())
    assert on_disk['events'] == summary['events'] and on_disk['totals'] == summary['totals']
    lines = Path(summary['events_file']).read_text().splitlines()
    assert [json.loads(x) for x in lines] == summary['events'] and summary['event_count'] == 10
    assert summary['published']['/emva/state'] >= summary['control_steps']
    clock_ticks = summary['sim_time_s'] / 1e-3  # clock_period 1 ms
    assert abs(summary['published']['/clock'] - clock_ticks) <= 2


def test_log_times_are_the_messages_simulated_times(make_bench):
    """Stamped messages are logged at their stamps; unstamped forces at the stamp of the
    state published with them (the clock ticks only every millisecond)."""
    summary = make_bench('run', cycles=1).run()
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


def test_two_lockstep_runs_give_identical_state_sequences(make_bench):
    bags = []
    for name in ('a', 'b'):
        summary = make_bench(name, controller='open_loop', cycles=1).run()
        bags.append(read_bag(Path(summary['bag'])))
    a, b = bags
    # re-sends at start-up repeat t_0; compare the sequence of distinct states
    dedup = lambda msgs: [m for i, m in enumerate(msgs) if i == 0 or m != msgs[i - 1]]  # noqa
    sa, sb = dedup(a['/emva/state']), dedup(b['/emva/state'])
    assert len(sa) > 300 and sa == sb
    assert a['/emva/valve_events'] == b['/emva/valve_events']


def test_paced_run_never_runs_ahead_of_wall_time(make_bench):
    factor = 0.05
    bench = make_bench('paced', controller='open_loop', cycles=1,
                       real_time_factor=factor)
    plant = bench.plant
    samples = []
    wall0, sim0 = time.monotonic(), plant.sim_time

    def record() -> bool:
        samples.append((time.monotonic() - wall0, plant.sim_time - sim0))
        return samples[-1][1] >= 0.01  # 100 periods, 0.2 s of wall time
    spin_until(bench.executor, record, timeout=30, what='100 paced periods')
    for wall, sim in samples:
        # the plant sleeps off any lead over 1 ms; one period of slack for the last step
        assert sim <= factor * (wall + 2e-3) + 1e-4


def test_a_set_whose_law_cannot_be_set_up_is_undone(make_bench):
    """A set that passes validation but whose flight plans cannot be made off the loop
    (plan_max_time = 1 ms: no profile catches that fast) is refused on
    emva/controller_events with the reason, the present law stays, and the parameter is
    set back to what it was: a bad input loses nothing and leaves no false value."""
    from rclpy.parameter import Parameter

    bench = make_bench('undo', controller='pid', cycles=3)
    node = bench.nodes['controller']
    law, settings = node.ctl.law, node.ctl.settings
    spin_until(bench.executor, lambda: bench.cycle() >= 1.0, timeout=60, what='cycle 1')
    result = node.set_parameters([Parameter('plan_max_time', value=1e-3)])[0]
    assert result.successful and node.value('plan_max_time') == 1e-3  # checked: builds
    spin_until(bench.executor, lambda: node.pending_changes() == 0
               and node.value('plan_max_time') == 0.0, timeout=60, what='the undo')
    assert node.get_parameter('plan_max_time').value == 0.0
    assert node.ctl.law is law and node.ctl.settings == settings
    spin_until(bench.executor, lambda: bench.cycle() >= 3.0, timeout=60, what='cycle 3')
    summary = bench.finish(0.0, 0.0, False)
    events = [json.loads(raw[8:].split(b'\x00')[0]) for raw in
              read_bag(Path(summary['bag']))['/emva/controller_events']]
    refused = [e for e in events if e['kind'] == 'refused']
    assert len(refused) == 1 and refused[0]['parameters'] == ['plan_max_time']
    assert 'plan_max_time' in refused[0]['reason'] and refused[0]['restored'] == \
        {'plan_max_time': 0.0}
    assert not [e for e in summary['events'][2:] if e['missed']]


def test_live_controller_swap_through_the_parameter_service(make_bench):
    """pid -> lqr -> open_loop while running; an invalid name is refused and changes
    nothing, the valve keeps opening and closing. Both swaps happen in flight, where the
    demand is blended (the blend itself is verified exactly in test_controller.py)."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    # paced at a hundredth of real time: a closing then lasts about half a second of wall
    # time, longer than preparing the next law and the service round trips take on a
    # loaded machine (as fast as possible, a closing landed before the swap in CI beside
    # other runs)
    bench = make_bench('swap', controller='pid', cycles=6, real_time_factor=0.01)
    ctl_node = bench.nodes['controller']
    client = ctl_node.create_client(SetParameters, '/controller/set_parameters')
    assert client.wait_for_service(timeout_sec=5.0)

    def set_type(name: str):
        fut = client.call_async(SetParameters.Request(
            parameters=[Parameter('controller_type', value=name).to_parameter_msg()]))
        spin_until(bench.executor, fut.done, what='the parameter service')
        return fut.result().results[0]

    ctl = ctl_node.ctl
    ctl.prepare('open_loop')  # its leads flown once now: the swap to it is then instant

    def run_until(cycle):
        spin_until(bench.executor, lambda: bench.cycle() >= cycle, timeout=60,
                   what=f'engine cycle {cycle:.3f}')

    def fly(phase):  # into a flight, 1 ms past its release
        spin_until(bench.executor, lambda: ctl.phase == phase, timeout=60, what=phase)
        t = bench.plant.sim_time
        spin_until(bench.executor, lambda: bench.plant.sim_time >= t + 1e-3, timeout=60,
                   what=f'1 ms into the {phase}')
        assert ctl.phase == phase

    def applied(name):  # the law is prepared off the loop, in effect at a period after
        spin_until(bench.executor, lambda: ctl.law.name == name, timeout=30,
                   what=f'{name} in effect')
        return ctl.switches[-1].t

    run_until(1.0)
    fly('opening')
    from emva_ros.core import plan
    searched = plan._plan.cache_info().misses
    result = set_type('lqr')
    assert result.successful
    t_lqr = applied('lqr')
    assert plan._plan.cache_info().misses == searched  # the plans pid flies: not searched
    assert ctl.phase == 'opening' and ctl.blend is not None  # mid-flight: blended
    run_until(2.0)
    fly('closing')
    bad = set_type('bogus')
    assert not bad.successful and 'controller_type' in bad.reason and 'bogus' in bad.reason
    assert ctl_node.ctl.law.name == 'lqr' and ctl_node.value('controller_type') == 'lqr'
    result = set_type('open_loop')
    assert result.successful
    t_ol = applied('open_loop')
    assert ctl.phase == 'closing' and ctl.blend is not None
    run_until(6.0)
    summary = bench.finish(0.0, 0.0, False)
    assert [s.new for s in ctl_node.ctl.switches] == ['lqr', 'open_loop']
    events = [json.loads(raw[8:].split(b'\x00')[0]) for raw in
              read_bag(Path(summary['bag']))['/emva/controller_events']]
    # what the plan laws learnt after each flight ('learned') between the swaps
    assert [e['kind'] for e in events if e['kind'] != 'learned'] == ['applied', 'switch'] * 2
    assert {e['law'] for e in events if e['kind'] == 'learned'} == {'pid', 'lqr'}
    # after the return to open loop every transition is caught
    late = [e for e in summary['events'] if e['command_time_s'] > t_ol + 0.005]
    assert len(late) >= 4 and not any(e['missed'] for e in late)
    # the valve kept moving in every cycle
    cycles = {e['cycle'] for e in summary['events'] if e['transition_time_ms'] is not None}
    assert cycles >= set(range(1, 6))  # the bench starts at 540 deg: the first is cycle 1
    assert [e['t'] for e in events if e['kind'] == 'switch'] == pytest.approx(
        [t_lqr, t_ol], abs=2e-4)


def test_bad_commands_are_rejected_or_clamped_and_reported(make_bench):
    from std_msgs.msg import String

    from emva_ros.wire.cdr import Joints
    bench = make_bench('faults', controller='open_loop', cycles=1)
    plant = bench.plant
    faults = []
    sub = plant.create_subscription(String, 'emva/faults', lambda m: faults.append(m.data), 10)
    assert plant.checked_volts(Joints(0, (), (), (float('nan'), 0.0))) is None
    assert plant.checked_volts(Joints(0, (), (), (100.0, -100.0))) == (24.0, -24.0)
    assert plant.checked_volts(Joints(0, (), (), (1.0,))) is None
    assert plant.counters()['rejected_commands'] == 1
    spin_until(bench.executor, lambda: len(faults) >= 3, what='three fault events')
    kinds = [json.loads(f)['kind'] for f in faults]
    assert kinds == ['command_non_finite', 'command_clamped', 'command_malformed']
    plant.destroy_subscription(sub)


def test_report_from_a_recorded_bag_has_every_figure_and_event(make_bench, tmp_path):
    from emva_ros.tools.report import FIGURES, write_report
    summary = make_bench('rep', controller='open_loop', cycles=1).run()
    report = write_report(summary['bag'], tmp_path / 'report')
    for name in FIGURES:
        assert (tmp_path / 'report' / f'{name}.png').stat().st_size > 5000, name
    text = report.read_text()
    rows = [ln for ln in text.splitlines() if ln.startswith('| ') and '| opening |' in ln
            or '| closing |' in ln]
    assert len(rows) == len(summary['events']) == 2
    for n, e in enumerate(summary['events']):
        assert f"| {n} | {e['cycle']} | {e['kind']} |" in text


def test_engine_speed_and_timing_change_live_with_a_ramp(make_bench):
    """rpm with rpm_ramp and the valve timing are live reference parameters; an
    out-of-range speed is refused naming the parameter."""
    from rclpy.parameter import Parameter
    bench = make_bench('live', cycles=2)
    ref = bench.nodes['reference']
    spin_until(bench.executor, lambda: bench.cycle() >= 0.2, what='a fifth of a cycle')
    bad = ref.set_parameters([Parameter('rpm', value=20000.0)])[0]
    assert not bad.successful and 'rpm' in bad.reason
    ok = ref.set_parameters([Parameter('rpm_ramp', value=20000.0),
                             Parameter('rpm', value=4000.0), Parameter('close_deg', value=250.0)])
    assert all(r.successful for r in ok)
    t0, rpm0 = bench.plant.sim_time, ref.engine.rpm
    spin_until(bench.executor, lambda: bench.plant.sim_time >= t0 + 0.02,
               what='20 ms')  # 20 ms at 20000 rpm/s: +400 rpm
    assert rpm0 == pytest.approx(3000.0)
    assert ref.engine.rpm == pytest.approx(3400.0, abs=5.0)
    assert ref.engine.settings.close_deg == 250.0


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


def test_a_free_running_plant_samples_the_reference_trajectory(make_bench, tmp_path):
    """lockstep false: the plant steps on its wall timer (10x slow motion: free-running,
    it does not wait for a controller slowed by a loaded machine) and takes the reference
    at each period from the trajectory: the valve events are detected and the catches
    made."""
    params = nodes_file(tmp_path, plant={'lockstep': False, 'real_time_factor': 0.1})
    bench = make_bench('free', cycles=1, parameters=params, controller='open_loop')
    plant = bench.plant
    done = plant.stop_at_cycle(1)  # 40 ms simulated take 0.4 s of wall time
    spin_until(bench.executor, done.done, timeout=30,
               what='the plant to see the reference reach the next cycle')
    summary = bench.finish(0.0, 0.0, False)
    assert [e['kind'] for e in summary['events']] == ['opening', 'closing'], [
        (e['kind'], e['command_time_s'], e['failure'], e['landing_velocity_m_s'])
        for e in summary['events']]
    assert summary['totals']['missed_catches'] == 0, [
        (e['kind'], e['command_time_s'], e['failure'], e['landing_velocity_m_s'])
        for e in summary['events']]
    assert not plant.watchdog_tripped


def test_a_horizon_shorter_than_the_clock_period_never_stalls_the_loop(make_bench, tmp_path):
    """/clock every 5 ms, reference horizon 1 ms: the plant ticks /clock whenever the
    trajectory runs out, so the loop does not wait for a re-send and the landings are the
    default run's."""
    params = nodes_file(tmp_path, plant={'clock_period': 5e-3}, reference={'horizon': 1e-3})
    summary = make_bench('short', cycles=1, parameters=params).run()
    # one re-send at start-up (the first state goes out before the others have matched);
    # without the early ticks the plant would stall, and re-send, every 1.1 ms
    assert summary['resends'] <= 1
    assert [e['kind'] for e in summary['events']] == ['opening', 'closing']
    assert summary['totals']['max_landing_velocity_m_s'] <= 0.23
    # in each 5 ms: the regular tick, then one each time 1 ms of trajectory + 1 period ran
    # out (at 1.1, 2.2, 3.3 and 4.4 ms)
    assert abs(summary['published']['/clock'] - 5 * summary['sim_time_s'] / 5e-3) <= 2


def test_a_controller_made_for_another_control_period_refuses_the_plant(make_bench,
                                                                         tmp_path):
    """The plant publishes its control period (latched); a controller designed for
    another one says so and does not answer, a reference with another sample period
    does not publish: the plant waits rather than run a mismatched loop."""
    from support import spin_for
    params = nodes_file(tmp_path, controller={'control_period': 2e-4},
                        reference={'sample_period': 3e-4})
    bench = make_bench('mismatch', cycles=1, parameters=params)
    ctl, ref = bench.nodes['controller'], bench.nodes['reference']
    spin_until(bench.executor, lambda: ctl.refusal is not None and ref.refusal is not None,
               what='both refusals')
    spin_for(bench.executor, 0.5)
    assert bench.plant.counters()['control_steps'] == 0
    assert ctl.refusal.startswith('control_period: the plant runs 0.0001 s')
    assert ref.refusal.startswith('sample_period: 0.0003 s differs')


def test_the_controller_answers_no_period_before_the_plant_info(make_bench):
    """The controller's estimator is made from the plant's emva/plant_info (its sensors'
    datasheet, its start time): a measurement that comes before it is not answered, so
    that whether the latched info or the first measurement is delivered first (DDS
    decides) never changes a lockstep run's first answers. Before this rule two
    identical open-loop runs differed from t_1 on in 3 of 15 pairs (the two-runs test)."""
    from emva_ros.nodes.common import json_msg
    from emva_ros.wire import schema
    from emva_ros.wire.cdr import Joints
    from emva_ros.core.reference import EngineReference
    bench = make_bench('uninformed', controller='open_loop', cycles=1)
    plant, ctl, ref = bench.plant, bench.nodes['controller'], bench.nodes['reference']
    t0 = plant.gate.now_ns  # nothing spun yet: nothing delivered; t_0 by hand
    engine = EngineReference(ref.settings, ref.value('start_crank_deg'), t0 * 1e-9)
    ctl.references.replace([t0], [engine.sample()])
    reading = schema.SENSORS_LAYOUT.pack(schema.sensors_record(plant.rig.read(
        plant.plant.signals())))
    ctl.on_measurement(Joints(t0, *reading))
    assert ctl.answered is None  # measurement and reference in, the plant's info not
    ctl.on_plant_info(json_msg(plant.info()))
    assert ctl.answered == t0  # answered as the info came


def test_the_summary_says_which_actuator_sensing_and_model_it_ran(make_bench):
    """A drawn actuator (seed 3): the plant simulates that instance, the controller keeps
    the nominal model and acts through its sensors; summary.json and the bag say so."""
    from emva_ros.core.spread import load_design
    summary = make_bench('seeded', cycles=1, actuator_seed=3).run()
    drawn = load_design('paper.yaml').instance(3)
    assert summary['actuator_seed'] == 3 and summary['sensing'] == 'sensors'
    assert summary['model'] == 'nominal'
    assert summary['actuator']['mechanics']['k_u'] == drawn.mechanics.k_u
    assert summary['actuator_figures']['half_period'] > 0
    for key in ('max_seating_velocity_m_s', 'p95_landing_velocity_m_s',
                'p95_seating_velocity_m_s', 'power_per_valve_w'):
        assert summary['totals'][key] is not None, key
    bag = read_bag(Path(summary['bag']))
    info = json.loads(bag_strings(bag['/emva/plant_info'])[0])
    assert info['actuator_seed'] == 3 and info['actuator'] == summary['actuator']
    assert len(bag['/emva/sensors']) == len(bag['/emva/state'])


def bag_strings(raws: list[bytes]) -> list[str]:
    """The data of serialized std_msgs/String messages."""
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_KILTED)
    return [store.deserialize_cdr(r, 'std_msgs/msg/String').data for r in raws]


def test_a_second_actuator_design_runs_end_to_end(make_bench):
    """config/light.yaml on the node bench: every node takes its figures from that file
    (lift, transition, holding current, flight windows); the valve opens and closes each
    cycle and the bag reads back."""
    summary = make_bench('light', cycles=2, plant='light.yaml', controller='open_loop').run()
    assert summary['plant'].endswith('light.yaml')
    assert [e['kind'] for e in summary['events']] == ['opening', 'closing'] * 2
    assert summary['totals']['missed_catches'] == 0
    assert summary['actuator']['mechanics']['lift'] == 0.008
    bag = read_bag(Path(summary['bag']))
    assert {t: len(m) for t, m in bag.items()} == summary['published']


def test_a_live_change_that_replans_does_not_stall_the_loop(make_bench):
    """hold_current re-plans both flights (seconds each): the set returns at
    once, the plan is made by the planner's worker process while the loop keeps stepping
    on the present law, and the new value is in effect from a period after
    (controller_events 'applied'). The run is long enough to outlast the set-up (400
    cycles, 160000 periods; it ends at 'applied'): the re-plan takes 5-9 s, 6-16 s when
    it was made in a thread beside the loop, which then stepped only 94 to 7900 periods
    meanwhile (the benchmark's 'live re-plan' rows compare the two)."""
    from rclpy.parameter import Parameter
    bench = make_bench('replan', controller='pid', cycles=400)
    ctl_node = bench.nodes['controller']
    events = []
    from std_msgs.msg import String
    ctl_node.create_subscription(String, 'emva/controller_events',
                                 lambda m: events.append(json.loads(m.data)), 10)
    done = bench.plant.stop_at_cycle(400)
    spin_until(bench.executor, lambda: bench.cycle() >= 1.0, timeout=60, what='cycle 1')
    hold = ctl_node.ctl.settings.hold_current
    result = ctl_node.set_parameters([Parameter('hold_current', value=hold * 1.1)])[0]
    # the set returned before the re-plan: it is pending, the old value still in effect
    # (the loop puts it in effect at a period; nothing spins here, so no race)
    assert result.successful and ctl_node.pending_changes() == 1
    assert ctl_node.ctl.settings.hold_current == hold
    steps0 = bench.plant.gate.steps
    spin_until(bench.executor, lambda: any(e['kind'] == 'applied' for e in events),
               timeout=60, what='the new plan in effect')
    applied = next(e for e in events if e['kind'] == 'applied')
    assert applied['parameters'] == ['hold_current'] and applied['prepared_in_s'] > 0.2
    steps = bench.plant.gate.steps - steps0
    print(f'{steps} periods stepped in {applied["prepared_in_s"]:.2f} s of preparation')
    # it kept stepping meanwhile (a set-up in the callback stepped none)
    assert steps >= 5
    assert ctl_node.ctl.settings.hold_current == pytest.approx(hold * 1.1)
    assert not done.done()


def test_a_bag_from_batches_is_the_per_period_recording_byte_for_byte(make_bench, tmp_path,
                                                                      monkeypatch):
    """The same run recorded twice: by the bench's logger from emva/batch and by a second
    logger (made just before the plant, as the bench's is) subscribed to every per-period
    topic. Every topic holds the same messages, byte for byte, at the same log times; a
    message without a stamp (the controller's JSON events) is logged at the newest
    simulated time its logger knows, which for the batched one is up to a clock period
    (1 ms) older."""
    from rclpy.parameter import Parameter

    from emva_ros.nodes import logger_node
    made = []

    def two_loggers(**kwargs):
        made.append(real(
            context=kwargs['context'], namespace='per_period', parameter_overrides=[
                Parameter('batched', value=False), Parameter('use_sim_time', value=True),
                Parameter('output_dir', value=str(tmp_path)),
                Parameter('bag_name', value='direct')]))
        return real(**kwargs)
    real = logger_node.LoggerNode
    monkeypatch.setattr(logger_node, 'LoggerNode', two_loggers)
    bench = make_bench('run', cycles=2)
    other = made[0]
    bench.executor.add_node(other)
    drain = bench.drain

    def drain_both(timeout: float = 5.0) -> bool:
        done = drain(timeout)
        spin_until(bench.executor, lambda: other.written >= bench.logger.written, timeout=30,
                   what='the per-period logger to catch up')
        other.close()
        return done
    bench.drain = drain_both
    summary = bench.run()
    assert bench.logger.batched == {'/emva/state', '/emva/sensors', '/emva/forces',
                                    '/emva/command'}
    assert not other.batched

    unstamped = set()

    def messages(path: Path) -> dict[str, list[tuple[int, bytes]]]:
        out: dict[str, list[tuple[int, bytes]]] = {}
        with AnyReader([path]) as reader:
            for conn, t, raw in reader.messages():
                out.setdefault(conn.topic, []).append((t, bytes(raw)))
                if conn.msgtype == 'std_msgs/msg/String':
                    unstamped.add(conn.topic)
        return out
    batched, direct = messages(Path(summary['bag'])), messages(tmp_path / 'direct')
    assert sorted(batched) == sorted(direct)
    assert '/emva/controller_events' in unstamped and '/emva/state' not in unstamped
    for topic in batched:
        if topic not in unstamped:
            assert batched[topic] == direct[topic], topic
            continue
        assert [raw for _, raw in batched[topic]] == [raw for _, raw in direct[topic]], topic
        for (t_b, _), (t_d, _) in zip(batched[topic], direct[topic]):
            assert 0 <= t_d - t_b <= 1_000_000, topic
    assert len(batched['/emva/state']) == summary['published']['/emva/state'] > 700
    assert len(batched['/emva/valve_events']) == 4


@pytest.mark.timeout(180)
def test_a_logger_process_records_every_message_and_stops_with_the_bench(make_bench):
    """``recorder: process``: the logger in a child process is waited for before the loop
    starts and stopped after the last acknowledgement: every message published is in its
    bag, which reads back; it does not outlive the bench."""
    bench = make_bench('run', cycles=2, recorder='process')
    summary = bench.run()
    assert summary['error'] is None and summary['logger_errors'] == []
    assert {t: n for t, n in summary['recorded'].items() if n} == summary['published']
    assert summary['published']['/emva/state'] > 700 and summary['published']['/clock'] > 70
    assert {t: len(m) for t, m in read_bag(Path(summary['bag'])).items()} == \
        summary['published']
    assert bench.recorder.returncode in (0, 130) and not bench.recorder.alive()
    assert (bench.run_dir / 'logger_params.yaml').exists()
