"""A controller the bench did not write (issue 17): the example in examples/ closes the
loop with `bench --controller external` from a process of its own; controllers that break
the contract (msg_docs/controller_interface.md) are refused or reported, and the bench
neither hangs nor loses its bag."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader

EXAMPLE = Path(__file__).resolve().parents[1] / 'examples' / 'pd_controller.py'


def faults(bag: str) -> list[dict]:
    with AnyReader([Path(bag)]) as reader:
        conns = [c for c in reader.connections if c.topic == '/emva/faults']
        return [json.loads(reader.deserialize(raw, c.msgtype).data)
                for c, _, raw in reader.messages(connections=conns)]


def test_the_example_controller_closes_the_loop_from_its_own_process(make_bench, launch):
    bench = make_bench('run', controller='external', cycles=2)
    proc = launch([sys.executable, EXAMPLE])
    summary = bench.run(wait=60.0)
    assert proc.poll() is None, proc.communicate()[1].decode()[-2000:]
    assert summary['error'] is None and summary['controller'] == 'external'
    events = summary['events']
    assert [e['kind'] for e in events] == ['opening', 'closing'] * 2
    assert not any(e['missed'] for e in events), events
    assert all(abs(e['timing_error_deg']) < 10.0 for e in events)
    assert summary['stale_commands'] == 0  # every period answered with its own stamp
    assert not [f for f in faults(summary['bag']) if f['kind'].startswith('command_')]
    with AnyReader([Path(summary['bag'])]) as reader:  # the bag reads back
        topics = {c.topic for c in reader.connections}
    assert {'/emva/command', '/emva/sensors', '/emva/valve_events'} <= topics


def misbehaving(bench, answer) -> None:
    """A controller node in the bench's context: ``answer(stamp, node)`` replies to each
    /emva/sensors (or not)."""
    import rclpy
    from sensor_msgs.msg import JointState

    from emva_ros.nodes.common import LOOP_QOS
    node = rclpy.create_node(f'bad_{len(bench.nodes)}', context=bench.context)
    pub = node.create_publisher(JointState, 'emva/command', LOOP_QOS)
    node.create_subscription(JointState, 'emva/sensors',
                             lambda m: answer(m.header, pub), LOOP_QOS)
    bench.executor.add_node(node)
    bench.nodes[node.get_name()] = node
    node.sent = {}


def command(header, volts):
    from sensor_msgs.msg import JointState
    return JointState(header=header, name=['upper_coil', 'lower_coil'], effort=list(volts))


def test_nan_and_stale_commands_are_refused_and_reported(make_bench):
    """NaN voltages: rejected and reported (command_non_finite); stamps from another
    period: refused and reported (command_stale); a second answer for the period just
    stepped (as to a re-sent state): ignored, counted as a repeat, not stale; the plant
    steps only on good commands."""
    bench = make_bench('run', controller='external', cycles=1)
    count = {'n': 0, 'stale': 0, 'twice': 0}

    def answer(header, pub):
        count['n'] += 1
        if count['n'] % 50 == 7:
            pub.publish(command(header, (math.nan, 0.0)))
            return
        if count['n'] % 50 == 9:
            stale = type(header)(stamp=type(header.stamp)(sec=header.stamp.sec + 3,
                                                          nanosec=header.stamp.nanosec))
            pub.publish(command(stale, (0.0, 0.0)))
            count['stale'] += 1
        pub.publish(command(header, (3.2, 0.0)))  # hold (the valve never opens)
        if count['n'] % 50 == 11:
            pub.publish(command(header, (3.2, 0.0)))
            count['twice'] += 1
    misbehaving(bench, answer)
    summary = bench.run(wait=10.0)
    kinds = {f['kind'] for f in faults(summary['bag'])}
    assert {'command_non_finite', 'command_stale'} <= kinds
    assert 0 < summary['stale_commands'] <= count['stale']  # the repeats are not stale
    assert summary['repeat_commands'] >= count['twice'] > 0
    assert summary['control_steps'] > 100  # it kept stepping on the good ones


def test_two_controllers_at_once_are_reported(make_bench):
    bench = make_bench('run', controller='external', cycles=10)  # seconds: the check runs
    #                                                              every 0.5 s of wall time
    for _ in range(2):
        misbehaving(bench, lambda header, pub: pub.publish(command(header, (3.2, 0.0))))
    summary = bench.run(wait=10.0)
    found = [f for f in faults(summary['bag']) if f['kind'] == 'several_controllers']
    assert found and found[0]['detail'].startswith('2 publishers')


def test_no_controller_ends_the_run_with_a_reason_and_a_bag(make_bench):
    bench = make_bench('run', controller='external', cycles=1)
    summary = bench.run(wait=1.0)
    assert summary['error'].startswith('no controller published on emva/command')
    assert (Path(summary['bag']) / 'metadata.yaml').exists()


def test_a_silent_controller_stalls_nothing_and_leaves_the_bag(make_bench):
    """A controller that publishes (so the bench starts) but never answers: the plant
    keeps re-sending its state; a stop ends the run with a readable bag."""
    import threading

    from emva_ros.stop import StopSignals
    bench = make_bench('run', controller='external', cycles=1)
    misbehaving(bench, lambda header, pub: None)
    stop = StopSignals()
    threading.Timer(3.0, lambda: setattr(stop, 'signum', 15)).start()
    summary = bench.run(stop, wait=10.0)
    assert summary['interrupted'] and summary['control_steps'] == 0
    assert summary['resends'] > 0
    with AnyReader([Path(summary['bag'])]) as reader:
        assert reader.message_count > 0


def test_a_study_scores_the_external_controller_like_a_built_in_law(tmp_path):
    """mode nodes, controller external: the study starts the user's command in each
    point's ROS domain; its row has the same figures as a built-in law's."""
    from emva_ros.study.runner import Journal, run_study
    from emva_ros.study.spec import parse_study
    study = parse_study({'study': 'ext', 'mode': 'nodes', 'cycles': 2,
                         'external': f'{sys.executable} {EXAMPLE}',
                         'grid': {'controller': ['external', 'open_loop']}})
    run_study(study, tmp_path, workers=2)
    rows = Journal(tmp_path).rows()
    assert rows[0]['error'] is None and rows[0]['events'] == 4, rows[0]
    assert rows[0]['failed_catches'] == 0 and rows[0]['landing_max_m_s'] is not None
    assert set(rows[0]) == set(rows[1])


def test_an_external_controller_without_its_command_is_refused():
    import pytest

    from emva_ros.study.spec import StudyError, parse_study
    with pytest.raises(StudyError) as err:
        parse_study({'mode': 'nodes', 'grid': {'controller': ['external']}})
    assert err.value.key == 'external'
