"""controller: runs a core ``ValveController`` on what a real controller knows.

It measures through ``/emva/sensors`` (armature position, coil currents, voltages, supply)
and estimates the rest with an ``Observer`` of its own model of the actuator: by default
the plant file's nominal design (``model: nominal``), not the instance the plant
simulates. The truth stays reachable only as explicit choices, for comparison:
``sensing: oracle`` (act on the true state, ``/emva/state``) and ``model: oracle`` (the
actuator instance the plant announces on ``/emva/plant_info``).

``controller_type`` in {open_loop, feedforward, pid, lqr, learning} is switched by a
parameter set (what ``ros2 param set /controller controller_type lqr`` sends), bumpless; a
law swapped out keeps what it learned and resumes it when swapped back. The settings of
``core.flight.ControllerSettings`` are parameters with ranges (``pid.bandwidth`` ...,
``lqr.position`` ...; gains are redesigned on change and refused if the sampled loop would
be unstable). A set is validated (the law is built) before anything changes, and a
refused set leaves the running controller as it was; so does a set whose law cannot be
set up (its flight plans are made off the loop): its parameters are set back. Each swap,
and after each flight the learning law's state, is published on emva/controller_events;
a learning update that diverged (and fell back to the last good state) on emva/faults.
"""
from __future__ import annotations

import json
import threading
import time
from typing import Any

from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from emva_ros.core.controller import (CONTROLLER_TYPE, MODELS, ControllerSettings,
                                      ValveController)
from emva_ros.core.lockstep import ReferenceTrack
from emva_ros.core.observer import SENSING, Observer, ObserverSettings, OracleEstimator
from emva_ros.core.params import ConfigError, PlantParams, from_dict, load_plant_params
from emva_ros.core.reference import ReferenceSample
from emva_ros.core.sensors import SensorSettings
from emva_ros.core.settings import Spec, field_names, from_values, specs
from emva_ros.nodes.common import (EVENT_QOS, LATCHED_QOS, LOOP_QOS, ParamNode,
                                   PublisherPresence, json_msg, run)
from emva_ros.nodes.planner import MODES, Planner
from emva_ros.wire import schema
from emva_ros.wire.cdr import Joints, JointStateEncoder

NODE_SPECS = (
    Spec('config', 'paper.yaml', live=False,
         doc="plant parameter file: the design whose nominal actuator is the laws' model"),
    Spec('model', 'nominal', choices=MODELS, live=False,
         doc="the laws' model: the design's nominal actuator, or (oracle) the instance the "
         'plant simulates, from emva/plant_info'),
    Spec('sensing', 'sensors', choices=SENSING, live=False,
         doc='what the controller acts on: its observer on emva/sensors, or (oracle) the '
         'true state on emva/state'),
    Spec('control_period', 1e-4, 's', 1e-5, 1e-2, live=False,
         doc='control period (as the plant)'),
    CONTROLLER_TYPE,
    Spec('manual_open', False, doc='open command when no reference node runs'),
    Spec('planner', 'process', choices=MODES, live=False,
         doc="where the laws' flight plans are made: a worker process (the loop steps "
         'on at its speed meanwhile), or a thread of this one'),
)
SETTINGS = field_names(ControllerSettings)  # parameter name -> settings field


class ControllerNode(ParamNode):
    """Answers each plant period (its sensors, or its state as an oracle, with the
    reference sampled at its stamp) with the coil voltages."""

    SPECS = NODE_SPECS + specs(ControllerSettings) + specs(ObserverSettings)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('controller', **kwargs)
        self.planner = Planner(self.value('planner'), warn=self.get_logger().warning)
        self.ctl = self.make_controller(load_plant_params(self.value('config')))
        self.sensors = SensorSettings()  # their specification, as the plant announces it
        self.estimator: Observer | OracleEstimator = self.make_estimator()
        self.latest: Joints | None = None  # the newest state or sensors message
        self.references: ReferenceTrack[ReferenceSample] = ReferenceTrack()
        self.has_reference = PublisherPresence(self, schema.REFERENCE)
        self.answered: int | None = None
        self.encoder = JointStateEncoder(schema.COMMAND_LAYOUT.joints)
        self.cmd = b''  # the last command sent (serialized)
        self._next_law = None  # a law validated by a parameter set, applied after it
        self._previous: dict[str, Any] = {}  # the values that set replaces
        self._ready: list = []  # laws prepared off the loop, for the next period
        self._ready_lock = threading.Lock()
        self._preparing = 0
        self.refusal: str | None = None  # why this controller does not answer the plant
        # the plant's emva/plant_info (latched): its sensors' datasheet and start time make
        # the estimator; no period is answered before it (else the first answers would
        # come from a default observer, or not, as DDS delivers: a lockstep run must not
        # depend on which of two topics matched first)
        self.informed = False
        self.pub = self.publisher(JointState, schema.COMMAND, LOOP_QOS)
        self.pub_events = self.publisher(String, schema.CONTROLLER_EVENTS, EVENT_QOS)
        self.pub_faults = self.publisher(String, schema.FAULTS, EVENT_QOS)
        self.resets: dict[str, int] = {}  # each law's learnt fall-backs reported so far
        oracle = self.value('sensing') == 'oracle'
        self.joint_state_subscription(schema.STATE if oracle else schema.SENSORS,
                                      self.on_measurement, LOOP_QOS)
        self.create_subscription(String, schema.PLANT_INFO, self.on_plant_info, LATCHED_QOS)
        self.reference_subscription(self.references, self.has_reference, self.on_reference)

    def make_controller(self, model: PlantParams) -> ValveController:
        """The sequencer and flight law on ``model``; a model the law cannot serve (no
        flight plan catches, a current the supply cannot drive) is a ``ConfigError``."""
        try:
            return ValveController(model, from_values(ControllerSettings, self._values),
                                   self.value('controller_type'),
                                   self.value('control_period'), setup=self.planner.prepare)
        except ValueError as exc:
            raise ConfigError(self.get_fully_qualified_name(), 'config',
                              f'{self.value("config")}: {exc}') from None

    def make_estimator(self) -> Observer | OracleEstimator:
        """The oracle, or an observer of the controller's model started at the closed pose
        with the holding current (where the plant starts)."""
        if self.value('sensing') == 'oracle':
            return OracleEstimator()
        obs = Observer(self.ctl.p, self.ctl.period, self.sensors,
                       from_values(ObserverSettings, self._values))
        obs.reset('closed', self.ctl.settings.hold_current, 0.0, 0.0)
        return obs

    # -- parameters ---------------------------------------------------------------------
    def validate(self, values: dict[str, Any]) -> str | None:
        """Build the settings and the law they ask for; keep them for ``apply``."""
        if not hasattr(self, 'ctl'):  # start-up: the constructor builds them
            return None
        changed = {SETTINGS[k]: v for k, v in values.items()
                   if k in SETTINGS and v != getattr(self.ctl.settings, SETTINGS[k])}
        try:
            from_values(ObserverSettings, values)
            self._next_law = self.ctl.prepare(values['controller_type'], ready=False,
                                              **changed)
        except ValueError as exc:
            return str(exc)
        # what the set replaces, restored if the law's set-up fails off the loop
        self._previous = {k: self._values[k] for k, v in values.items()
                          if k in self._values and v != self._values[k]}
        return None

    def apply(self, changes: dict[str, Any]) -> None:
        """Checked values: the law's slow set-up (flight plans) is waited for in a thread,
        off the control loop (and made by the ``planner``); the loop keeps answering with
        the present law and puts the new one in effect at the first period after it is
        ready (``install_ready``)."""
        if any(k.startswith('observer.') for k in changes):
            self.restart_estimator()
        prepared, self._next_law = self._next_law, None
        previous, self._previous = self._previous, {}
        if prepared is None:
            return
        self._preparing += 1
        threading.Thread(target=self._prepare,
                         args=(prepared, time.monotonic(), changes, previous),
                         name='prepare_law', daemon=True).start()

    def _prepare(self, prepared, started: float, changes: dict[str, Any],
                 previous: dict[str, Any]) -> None:
        """(In a thread.) The law's set-up; the result for the loop to take. A law resumed
        is set up already; a new one's plans are made by the planner (with ``planner:
        thread`` here, sharing the interpreter with the loop, which steps on slower)."""
        law = prepared[1]
        try:
            if law in self.ctl.laws.values():
                law.prepare()  # its plans are made: nothing to send away
            else:
                self.ctl.setup(law)
            error = None
        except ValueError as exc:
            error = str(exc)
        with self._ready_lock:
            self._ready.append((prepared, error, time.monotonic() - started, changes,
                                previous))

    def install_ready(self) -> None:
        """At a period: put in effect a law whose set-up is done, and say so on
        /emva/controller_events (``applied``, and ``switch`` for a new law; ``refused``
        with the reason if its set-up failed: the present law stays and the parameters
        the set changed are set back to what they were, ``restored``)."""
        with self._ready_lock:
            ready, self._ready = self._ready, []
        for prepared, error, waited, changes, previous in ready:
            self._preparing -= 1
            t = self.state_time()
            names = sorted(changes)
            if error is not None:
                self.pub_events.publish(json_msg({'t': t, 'kind': 'refused',
                                                  'parameters': names, 'reason': error,
                                                  'restored': previous}))
                self.get_logger().error(f'{", ".join(names)}: {error}; the present law '
                                        f'stays, restored {previous}')
                self.set_parameters([Parameter(k, value=v) for k, v in previous.items()])
                continue
            old = self.ctl.law.name
            self.ctl.install(prepared, t)
            name = self.ctl.law.name
            self.pub_events.publish(json_msg({'t': t, 'kind': 'applied', 'parameters': names,
                                              'law': name, 'prepared_in_s': waited}))
            if name != old:
                self.pub_events.publish(json_msg({'t': t, 'kind': 'switch', 'from': old,
                                                  'to': name, 'phase': self.ctl.phase}))
                self.get_logger().info(f'controller {old} -> {name} at t={t:.6f} s')

    def pending_changes(self) -> int:
        """Parameter changes whose law is still being prepared."""
        return self._preparing

    def restart_estimator(self) -> None:
        """A new estimator for new settings, started from the present estimate's pose."""
        self.estimator = self.make_estimator()

    def state_time(self) -> float:
        return self.latest.stamp_ns * 1e-9 if self.latest else 0.0

    def on_plant_info(self, msg: String) -> None:
        """Take the sensors' specification; with ``model: oracle`` the plant's actuator;
        refuse to answer a plant whose control period is not the one designed for."""
        info = json.loads(msg.data)
        period = info.get('control_period')
        mine = self.value('control_period')
        if period is not None and abs(period - mine) > 1e-12:
            self.refusal = (f'control_period: the plant runs {period} s, this controller '
                            f'was made for {mine} s; not answering')
            self.get_logger().error(self.refusal)
            self.pub_events.publish(json_msg({'t': self.state_time(), 'kind': 'refused',
                                              'reason': self.refusal}))
            return
        if self.answered is not None:  # already running: keep the estimate going
            return
        if 'sensors' in info:
            self.sensors = SensorSettings(**info['sensors'])
        if self.value('model') == 'oracle' and 'actuator' in info:
            self.ctl = self.make_controller(from_dict(info['actuator'], 'emva/plant_info'))
        start = info.get('start_time', 0.0)
        self.estimator = self.make_estimator()
        if isinstance(self.estimator, Observer):
            self.estimator.reset('closed', self.ctl.settings.hold_current, 0.0, start)
        self.informed = True
        if self.latest is not None:
            self.try_answer()

    # -- loop ---------------------------------------------------------------------------
    def on_measurement(self, msg: Joints) -> None:
        if msg.stamp_ns == self.answered:
            self.pub.publish(self.cmd)  # the plant re-sent t_k: answer again
            return
        self.latest = msg
        self.try_answer()

    def on_reference(self) -> None:
        if self.latest is not None:
            self.try_answer()

    def try_answer(self) -> None:
        """Answer period t_k once its reference (when there is a reference) is in."""
        msg = self.latest
        ns = msg.stamp_ns
        if ns == self.answered or self.refusal or not self.informed:
            return
        if self.has_reference():
            r = self.references.at(ns)
            if r is None:
                return
            valve_open = r.valve_open
        else:
            r, valve_open = None, self.value('manual_open')
        try:
            seen = schema.signals_of(msg) if self.value('sensing') == 'oracle' else \
                schema.reading_of(msg)
        except ValueError as exc:
            self.get_logger().error(str(exc), throttle_duration_sec=1.0)
            return
        if self._ready:
            self.install_ready()
        m = self.estimator.update(seen, ns * 1e-9)
        vu, vl = self.ctl.step(m, valve_open, r)
        self.cmd = self.encoder.encode(ns, effort=(vu, vl))
        self.pub.publish(self.cmd)
        self.answered = ns
        if self.ctl.finished:
            self.report_flights(ns * 1e-9)

    def report_flights(self, t: float) -> None:
        """After a flight: what the law learnt (plan laws); a fall-back as a fault."""
        self.ctl.finished.clear()
        law = self.ctl.law
        state = getattr(law, 'state', None)
        if state is None:
            return
        learned = state()
        self.pub_events.publish(json_msg({'t': t, 'kind': 'learned', 'law': law.name,
                                          **learned}))
        if learned['resets'] > self.resets.get(law.name, 0):
            self.resets[law.name] = learned['resets']
            self.pub_faults.publish(json_msg({
                't': t, 'kind': 'learning_reset',
                'detail': f'{law.name}: an update left its bounds; back to the last good '
                'state'}))


def main(args: list[str] | None = None) -> int:
    return run(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
