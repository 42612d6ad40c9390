"""Every topic of the bench: its single home. Names are relative (namespace-able).

Types are standard messages only (an ament_python package generates none); how each field
is used is in msg_docs/<topic>.md.
"""
from __future__ import annotations

CLOCK = '/clock'                          # rosgraph_msgs/msg/Clock, every clock_period
STATE = 'emva/state'                      # sensor_msgs/msg/JointState, every period
FORCES = 'emva/forces'                    # std_msgs/msg/Float64MultiArray, every period
CONTACTS = 'emva/contacts'                # sensor_msgs/msg/JointState, on each impact
COMMAND = 'emva/command'                  # sensor_msgs/msg/JointState, every period
REFERENCE = 'emva/reference'              # trajectory_msgs/msg/JointTrajectory, per tick
VALVE_EVENTS = 'emva/valve_events'        # std_msgs/msg/String (JSON), per transition
CONTROLLER_EVENTS = 'emva/controller_events'  # std_msgs/msg/String (JSON), per swap
FAULTS = 'emva/faults'                    # std_msgs/msg/String (JSON), per fault

TYPES = {
    CLOCK: 'rosgraph_msgs/msg/Clock',
    STATE: 'sensor_msgs/msg/JointState',
    FORCES: 'std_msgs/msg/Float64MultiArray',
    CONTACTS: 'sensor_msgs/msg/JointState',
    COMMAND: 'sensor_msgs/msg/JointState',
    REFERENCE: 'trajectory_msgs/msg/JointTrajectory',
    VALVE_EVENTS: 'std_msgs/msg/String',
    CONTROLLER_EVENTS: 'std_msgs/msg/String',
    FAULTS: 'std_msgs/msg/String',
}

STATE_NAMES = ('armature', 'valve', 'upper_coil', 'lower_coil')
COMMAND_NAMES = ('upper_coil', 'lower_coil')
REFERENCE_NAMES = ('crank', 'valve_lift', 'cylinder_pressure', 'valve_command', 'cycle')
FORCE_LABELS = ('magnet_upper', 'magnet_lower', 'spring_upper', 'spring_lower', 'stem',
                'friction', 'gas', 'contact_upper', 'contact_lower', 'contact_seat',
                'accel_armature', 'accel_valve', 'inertia')


def absolute(name: str) -> str:
    """The topic name as recorded without a namespace: '/emva/state'."""
    return name if name.startswith('/') else '/' + name
