"""The loop's JointState wire codec against rclpy's and rosbags' own serializers."""
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from emva_ros.cdr import Float64ArrayEncoder, JointStateEncoder, decode_joint_state

CASES = [  # names, frame_id, position, velocity, effort
    (('armature', 'valve', 'upper_coil', 'lower_coil'), '', [1e-3, -2.5e-3, 9.0, 0.0],
     [0.1, -0.2, 0.05, 0.0], [12.0, -3.0, 24.0, -24.0]),
    (('upper_coil', 'lower_coil'), '', [], [], [24.0, -24.0]),
    (('crank', 'valve_lift', 'cylinder_pressure', 'valve_command', 'cycle'), 'engine',
     [3.1, 0.006, 1.2e5, 1.0, 7.0], [314.0, 0.5, 0.0, 0.0, 0.0], []),
    (('a',), 'xyz', [1.5], [], [2.5]),
    ((), '', [], [], []),
]
STAMP = 1_234_567_891_234


@pytest.mark.parametrize('names,frame,pos,vel,eff', CASES)
def test_encoded_bytes_are_what_rclpy_and_rosbags_read(names, frame, pos, vel, eff):
    data = JointStateEncoder(names, frame).encode(STAMP, pos, vel, eff)
    msg = deserialize_message(data, JointState)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(STAMP, 10**9)
    assert msg.header.frame_id == frame and list(msg.name) == list(names)
    assert (list(msg.position), list(msg.velocity), list(msg.effort)) == (pos, vel, eff)
    store = get_typestore(Stores.ROS2_KILTED)
    other = store.deserialize_cdr(data, 'sensor_msgs/msg/JointState')
    assert list(other.name) == list(names) and list(other.effort) == eff


@pytest.mark.parametrize('names,frame,pos,vel,eff', CASES)
def test_decoding_rclpy_bytes_gives_the_fields_back(names, frame, pos, vel, eff):
    msg = JointState(name=list(names), position=pos, velocity=vel, effort=eff)
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(STAMP, 10**9)
    # rclpy's bytes carry uninitialised padding and a few spare bytes at the end
    j = decode_joint_state(serialize_message(msg))
    assert j.stamp_ns == STAMP
    assert (list(j.position), list(j.velocity), list(j.effort)) == (pos, vel, eff)


def test_a_big_endian_message_is_refused():
    data = bytearray(JointStateEncoder(('a',)).encode(0, [1.0]))
    data[1] = 0x00
    with pytest.raises(ValueError, match='little-endian'):
        decode_joint_state(bytes(data))


@pytest.mark.parametrize('label,n', [('magnet_upper,magnet_lower,stem', 3), ('a', 1),
                                      ('abcd', 13), ('', 2)])
def test_float64_arrays_are_what_rclpy_and_rosbags_read(label, n):
    values = [0.5 * k - 1.0 for k in range(n)]
    data = Float64ArrayEncoder(label, n).encode(values)
    msg = deserialize_message(data, Float64MultiArray)
    assert list(msg.data) == values and msg.layout.data_offset == 0
    dim = msg.layout.dim[0]
    assert (len(msg.layout.dim), dim.label, dim.size, dim.stride) == (1, label, n, n)
    other = get_typestore(Stores.ROS2_KILTED).deserialize_cdr(
        data, 'std_msgs/msg/Float64MultiArray')
    assert list(other.data) == values
