"""The reference node's trajectories (one per /clock tick) and how the loop samples them."""
import math
import time

import pytest

from emva_ros.cdr import Joints
from emva_ros.nodes.common import ReferenceTrack

MS = 1_000_000  # ns


def points(start_ns: int, n: int, step_ns: int = 100_000) -> list[Joints]:
    return [Joints(start_ns + k * step_ns, (float(k),), (), ()) for k in range(n)]


def test_the_track_samples_and_holds_and_knows_what_it_covers():
    track = ReferenceTrack()
    assert track.at(0) is None and not track.ends_before(0)  # nothing yet: not run out
    track.replace(points(10 * MS, 11))
    assert not track.ends_before(11 * MS) and track.ends_before(11 * MS + 1)
    assert track.at(10 * MS).position == (0.0,)
    assert track.at(10 * MS + 250_000).position == (2.0,)  # held between points
    assert track.at(11 * MS).position == (10.0,)
    assert track.at(11 * MS + 1) is None and track.at(10 * MS - 1) is None  # not covered
    track.replace(points(11 * MS, 3, 50_000))  # the next trajectory replaces the last
    assert track.at(10 * MS + 500_000) is None
    assert track.at(11 * MS + 50_000).position == (1.0,)
    track.replace([])  # an empty trajectory changes nothing
    assert track.at(11 * MS).position == (0.0,)


@pytest.fixture
def reference_and_probe():
    """A ReferenceNode and a probe that ticks /clock and collects the trajectories."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from trajectory_msgs.msg import JointTrajectory

    from emva_ros.nodes.common import LOOP_QOS
    from emva_ros.nodes.reference_node import ReferenceNode
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ref = ReferenceNode(context=ctx, parameter_overrides=[Parameter('rpm', value=3000.0)])
    probe = rclpy.create_node('probe', context=ctx)
    got: list = []
    probe.create_subscription(JointTrajectory, 'emva/reference', got.append, LOOP_QOS)
    pub = probe.create_publisher(Clock, '/clock', LOOP_QOS)
    ex = EventsExecutor(context=ctx)
    ex.add_node(ref)
    ex.add_node(probe)

    def tick(ns: int) -> JointTrajectory:
        end, before = time.monotonic() + 10, len(got)
        while pub.get_subscription_count() == 0 or ref.count_subscribers('emva/reference') == 0:
            ex.spin_once(timeout_sec=0.05)
            assert time.monotonic() < end, 'probe and reference never matched'
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(ns, 10**9)
        pub.publish(msg)
        while len(got) == before:
            ex.spin_once(timeout_sec=0.05)
            assert time.monotonic() < end, f'no trajectory for the tick at {ns} ns'
        return got[-1]
    yield ref, tick
    ex.shutdown()
    rclpy.shutdown(context=ctx)


def stamped(traj) -> dict[int, tuple]:
    t0 = traj.header.stamp.sec * 10**9 + traj.header.stamp.nanosec
    return {t0 + p.time_from_start.sec * 10**9 + p.time_from_start.nanosec:
            (tuple(p.positions), tuple(p.velocities)) for p in traj.points}


def test_each_clock_tick_gets_the_reference_over_the_horizon(reference_and_probe):
    ref, tick = reference_and_probe
    first = stamped(tick(1000 * MS))
    assert sorted(first) == [1000 * MS + k * 100_000 for k in range(11)]  # 1 ms, 0.1 ms
    crank0, speed = first[1000 * MS][0][0], first[1000 * MS][1][0]
    assert crank0 == 0.0 and speed == pytest.approx(3000 * math.pi / 30)
    assert first[1001 * MS][0][0] == pytest.approx(speed * 1e-3)  # rad after 1 ms
    second = stamped(tick(1001 * MS))
    assert sorted(second) == [1001 * MS + k * 100_000 for k in range(11)]
    assert second[1001 * MS] == first[1001 * MS]  # the same sample, sent again
    held = stamped(tick(1001 * MS + 30_000))  # a tick between points: from the one before
    assert min(held) == 1001 * MS and max(held) == 1002 * MS + 100_000  # covers tick + 1 ms
