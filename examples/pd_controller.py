"""A controller the bench did not write: release, catch with a speed-feedback (PD) catch
current, hold. A tutorial for msg_docs/controller_interface.md, standard messages only.

    source scripts/env.sh
    ros2 run emva_ros bench --controller external &     # note its ROS_DOMAIN_ID
    ROS_DOMAIN_ID=<that id> python examples/pd_controller.py

It reads what a real controller measures (/emva/sensors), the engine reference and the
plant's datasheet (/emva/plant_info), and answers each /emva/sensors with /emva/command
stamped with its t_k. Its numbers are the design's (config/paper.yaml), never the truth.
"""
import json
import math

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

LOOP = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
HOLD, CATCH = 13.7, 41.7    # A: 1.5 x the design's holding current, its catching current
RESISTANCE = 0.35           # ohm, Table 1
CURRENT_GAIN = 10.0         # V/A: the current loop (about 15 mH / 1.5 ms)
LEAD = 3.9e-3               # s: command to 50 % lift of this release-catch (measured)
CATCH_DELAY = 5e-4          # s after the release before the catching coil is driven
SPEED_GAIN = 12.0           # A per m/s above TARGET_SPEED: the D of the catch
TARGET_SPEED = 0.3          # m/s toward the face
CAPTURE_GAP = 5e-4          # m: from here on, caught
SETTLE = 1e-3               # s of full pull after the catch, then hold
FLIGHT_WINDOW = 0.010       # s: a flight not caught by then is held where it is
HALF_STROKE = 4.35e-3       # m: the armature's faces at -+ this (from the design)


class PdController(Node):
    def __init__(self) -> None:
        super().__init__('pd_controller')
        self.period = None      # from /emva/plant_info, with the driver's rated supply
        self.supply_max = 0.0
        self.trajectory = None  # the newest /emva/reference
        self.pending = None     # a /emva/sensors waiting for its reference
        self.open = False       # the valve's end: False closed (upper face), True open
        self.released_at = None  # when the present flight began [s]
        self.caught_at = None    # when it reached the capture gap [s]
        self.x_est, self.v_est, self.t_est = -HALF_STROKE, 0.0, None
        self.pub = self.create_publisher(JointState, 'emva/command', LOOP)
        self.create_subscription(String, 'emva/plant_info', self.on_info, LATCHED)
        self.create_subscription(JointTrajectory, 'emva/reference', self.on_reference, LOOP)
        self.create_subscription(JointState, 'emva/sensors', self.on_sensors, LOOP)

    def on_info(self, msg: String) -> None:
        info = json.loads(msg.data)
        self.period, self.supply_max = info['control_period'], info['supply_voltage']

    def on_reference(self, msg: JointTrajectory) -> None:
        self.trajectory = msg
        if self.pending is not None:
            self.on_sensors(self.pending)

    def reference_at(self, t: float):
        """The newest reference point at or before t: (crank, speed, open, close) [rad]."""
        tr = self.trajectory
        if tr is None:
            return None
        t0 = tr.header.stamp.sec + tr.header.stamp.nanosec * 1e-9
        names = list(tr.joint_names)
        best = None
        for p in tr.points:
            if t0 + p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 <= t + 1e-9:
                best = p
        if best is None:
            return None
        pos = best.positions
        return (pos[names.index('crank')], best.velocities[names.index('crank')],
                pos[names.index('open_angle')], pos[names.index('close_angle')])

    def on_sensors(self, msg: JointState) -> None:
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        ref = self.reference_at(t)
        if ref is None or self.period is None:
            self.pending = msg  # answered when the reference covers t_k
            return
        self.pending = None
        names = list(msg.name)
        x = msg.position[names.index('armature')]
        i_up, i_low = (msg.position[names.index(c)] for c in ('upper_coil', 'lower_coil'))
        # the measured supply (it sags), never above the driver's rating (it is noisy)
        supply = min(msg.position[names.index('supply')], self.supply_max)
        self.estimate(x, t)
        crank, speed, open_angle, close_angle = ref
        lead = speed * LEAD  # rad: start each transition this much early
        want_open = (crank - (open_angle - lead)) % (4 * math.pi) < \
            (close_angle - open_angle) % (4 * math.pi)
        if want_open != self.open:  # release: a new flight toward the other face
            self.open, self.released_at, self.caught_at = want_open, t, None
        holding, catching = (i_up, i_low) if self.open else (i_low, i_up)
        d = 1.0 if self.open else -1.0  # direction of travel (down +)
        gap = HALF_STROKE - d * self.x_est
        if self.released_at is not None and self.caught_at is None and (
                gap < CAPTURE_GAP or t - self.released_at > FLIGHT_WINDOW):
            self.caught_at = t
        if self.released_at is None or (self.caught_at is not None
                                        and t - self.caught_at > SETTLE):
            i_catch = HOLD  # held at the face
        elif self.caught_at is not None:
            i_catch = CATCH  # just caught: pull hard while it settles on the face
        elif t - self.released_at < CATCH_DELAY:
            i_catch = 0.0
        else:  # the PD: full pull, less the speed above the target
            excess = max(d * self.v_est - TARGET_SPEED, 0.0)
            i_catch = max(CATCH - SPEED_GAIN * excess, HOLD)
        i_release = 0.0
        v_catch = self.drive(i_catch, catching, supply)
        v_release = self.drive(i_release, holding, supply)
        upper, lower = (v_release, v_catch) if self.open else (v_catch, v_release)
        out = JointState(header=msg.header, name=['upper_coil', 'lower_coil'],
                         effort=[upper, lower])
        self.pub.publish(out)

    def estimate(self, x: float, t: float) -> None:
        """An alpha-beta filter on the position sensor: position and speed."""
        if self.t_est is None:
            self.x_est, self.t_est = x, t
            return
        dt = max(t - self.t_est, 1e-6)
        self.t_est = t
        predicted = self.x_est + self.v_est * dt
        r = x - predicted
        self.x_est = predicted + 0.5 * r
        self.v_est += 0.2 * r / dt

    def drive(self, i_ref: float, i: float, supply: float) -> float:
        """A current loop: V = R i_ref + K (i_ref - i), within the supply."""
        v = RESISTANCE * i_ref + CURRENT_GAIN * (i_ref - i)
        return min(max(v, -supply), supply)


if __name__ == '__main__':
    rclpy.init()
    try:
        rclpy.spin(PdController())
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
