"""controller: runs a core ``ValveController``; the flight law is swapped live.

``controller_type`` in {open_loop, pid, lqr} is switched by a parameter set (what
``ros2 param set /controller controller_type lqr`` sends), bumpless; gains are parameters
with ranges (``pid.kp`` ..., ``lqr.q``, ``lqr.r``; the LQR is redesigned on change). A refused
set leaves the running controller as it was. Each swap is published on
emva/controller_events.
"""
from __future__ import annotations

from typing import Any

from sensor_msgs.msg import JointState
from std_msgs.msg import String

from emva_ros import topics
from emva_ros.cdr import Joints, JointStateEncoder
from emva_ros.core.controller import LAWS, ControllerSettings, Measurement, ValveController
from emva_ros.core.params import load_plant_params
from emva_ros.nodes.common import (EVENT_QOS, LOOP_QOS, Param, ParamNode, PublisherPresence,
                                   ReferenceTrack, json_msg, run)

_D = ControllerSettings()
# parameter name -> ControllerSettings field
GAINS = {
    'pid.kp': 'pid_kp', 'pid.ki': 'pid_ki', 'pid.kd': 'pid_kd', 'pid.tf': 'pid_tf',
    'lqr.q': 'lqr_q', 'lqr.r': 'lqr_r', 'lqr.gain_source': 'lqr_gain_source',
    'hold_current': 'hold_current', 'catch_current': 'catch_current',
    'catch_delay': 'catch_delay',
    'capture_gap': 'capture_gap', 'blend_time': 'blend_time',
}
SPECS = (
    Param('pid.kp', _D.pid_kp, 'PID proportional gain, eq (28)', 'N/m', 0.0, 1e8),
    Param('pid.ki', _D.pid_ki, 'PID integral gain, eq (28)', 'N/(m s)', 0.0, 1e10),
    Param('pid.kd', _D.pid_kd, 'PID derivative gain, eq (28)', 'N s/m', 0.0, 1e5),
    Param('pid.tf', _D.pid_tf, 'PID derivative filter time constant', 's', 1e-6, 1e-1),
    Param('lqr.q', _D.lqr_q, 'LQR state weight q, eq (29)', '1', 1e-12, 1e12),
    Param('lqr.r', _D.lqr_r, 'LQR input weight R, eq (29)', '1/N^2', 1e-15, 1e3),
    Param('lqr.gain_source', _D.lqr_gain_source, 'LQR gain: printed K or control.lqr',
          choices=('paper', 'design')),
    Param('hold_current', _D.hold_current, 'holding current at a pole face', 'A', 0.0, 68.0),
    Param('catch_current', _D.catch_current, 'open-loop catch current', 'A', 0.0, 68.0),
    Param('catch_delay', _D.catch_delay, 'open loop: release to catch switch-on', 's',
          0.0, 0.02),
    Param('capture_gap', _D.capture_gap, 'gap at which a flight hands over to holding', 'm',
          1e-6, 3e-3),
    Param('blend_time', _D.blend_time, 'bumpless blend after a swap', 's', 1e-5, 0.1),
)


class ControllerNode(ParamNode):
    """Answers each plant state (with the reference sampled at its stamp) with the coil
    voltages."""

    PARAMS = (
        Param('config', 'paper.yaml', 'plant parameter file (the model the laws use)',
              read_only=True),
        Param('control_period', 1e-4, 'control period (as the plant)', 's', 1e-5, 1e-2,
              read_only=True),
        Param('controller_type', 'pid', 'flight law', choices=LAWS),
        Param('manual_open', False, 'open command when no reference node runs'),
    ) + SPECS

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('controller', **kwargs)
        params = load_plant_params(self.value('config'))
        settings = ControllerSettings(**{f: self.value(p) for p, f in GAINS.items()})
        self.ctl = ValveController(params, settings, self.value('controller_type'),
                                   self.value('control_period'))
        self.state: Joints | None = None
        self.references = ReferenceTrack()
        self.has_reference = PublisherPresence(self, topics.REFERENCE)
        self.answered: int | None = None
        self.encoder = JointStateEncoder(topics.COMMAND_NAMES)
        self.cmd = b''  # the last command sent (serialized)
        self.pub = self.publisher(JointState, topics.COMMAND, LOOP_QOS)
        self.pub_events = self.publisher(String, topics.CONTROLLER_EVENTS, EVENT_QOS)
        self.joint_state_subscription(topics.STATE, self.on_state, LOOP_QOS)
        self.trajectory_subscription(topics.REFERENCE, self.on_reference, LOOP_QOS)

    # -- parameters ---------------------------------------------------------------------
    def on_params(self, changes: dict[str, Any]) -> None:
        gains = {GAINS[k]: v for k, v in changes.items() if k in GAINS}
        if gains:
            self.ctl.configure(**gains)  # raises ValueError: refused, nothing changed
        name = changes.get('controller_type')
        if name is not None and name != self.ctl.law.name:
            t = self.state_time()
            old = self.ctl.law.name
            self.ctl.select(name, t)
            self.pub_events.publish(json_msg({'t': t, 'kind': 'switch', 'from': old,
                                              'to': name, 'phase': self.ctl.phase}))
            self.get_logger().info(f'controller {old} -> {name} at t={t:.6f} s')

    def state_time(self) -> float:
        return self.state.stamp_ns * 1e-9 if self.state else 0.0

    # -- loop ---------------------------------------------------------------------------
    def on_state(self, state: Joints) -> None:
        if state.stamp_ns == self.answered:
            self.pub.publish(self.cmd)  # the plant re-sent t_k: answer again
            return
        self.state = state
        self.try_answer()

    def on_reference(self, points: list[Joints]) -> None:
        self.has_reference.seen()
        self.references.replace(points)
        if self.state is not None:
            self.try_answer()

    def try_answer(self) -> None:
        """Answer the state of t_k once its reference (when there is a reference) is in."""
        s = self.state
        ns = s.stamp_ns
        if ns == self.answered or len(s.position) < 4 or len(s.velocity) < 4:
            return
        if self.has_reference():
            r = self.references.at(ns)
            if r is None:
                return
            valve_open = r.position[3] > 0.5
        else:
            valve_open = self.value('manual_open')
        m = Measurement(ns * 1e-9, s.position[0], s.position[1], s.velocity[0], s.velocity[1],
                        s.position[2], s.position[3], s.velocity[2], s.velocity[3])
        vu, vl = self.ctl.step(m, valve_open)
        self.cmd = self.encoder.encode(ns, effort=(vu, vl))
        self.pub.publish(self.cmd)
        self.answered = ns


def main(args: list[str] | None = None) -> int:
    return run(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
