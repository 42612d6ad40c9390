"""emva/batch on the wire (msg_docs/batch.md): what rclpy and rosbags read, what DDS adds."""
import pytest

from emva_ros.wire.batch import BatchEncoder, decode_batch

TOPICS = ['/emva/state', '/emva/sensors', '/emva/forces', '/emva/command']


def sample_batch() -> bytes:
    enc = BatchEncoder(TOPICS)
    enc.add(0, 1_000_100_000, b'\x00\x01\x00\x00state')
    enc.add(3, 1_000_100_000, b'\x00\x01\x00\x00cmd')
    enc.add(0, 1_000_200_000, b'')
    return enc.take()


def test_a_batch_is_a_uint8multiarray_whose_entries_come_back_in_order():
    from rclpy.serialization import deserialize_message
    from rosbags.typesys import Stores, get_typestore
    from std_msgs.msg import UInt8MultiArray
    data = sample_batch()
    msg = deserialize_message(data, UInt8MultiArray)
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [
        ('/emva/state', 2, 0), ('/emva/sensors', 0, 0), ('/emva/forces', 0, 0),
        ('/emva/command', 1, 0)]
    ros = get_typestore(Stores.ROS2_KILTED).deserialize_cdr(data, 'std_msgs/msg/UInt8MultiArray')
    assert bytes(ros.data) == bytes(msg.data)
    assert list(decode_batch(data)) == [
        ('/emva/state', 1_000_100_000, b'\x00\x01\x00\x00state'),
        ('/emva/command', 1_000_100_000, b'\x00\x01\x00\x00cmd'),
        ('/emva/state', 1_000_200_000, b'')]


def test_padding_dds_adds_across_processes_is_accepted_anything_else_refused():
    data = sample_batch()
    for pad in range(4):  # Fast DDS pads a payload to a multiple of 4 between processes
        assert len(list(decode_batch(data + b'\x00' * pad))) == 3
    with pytest.raises(ValueError, match='declared'):
        list(decode_batch(data + b'\x00' * 4))
    with pytest.raises(ValueError, match='declared'):
        list(decode_batch(data[:-3]))
    with pytest.raises(ValueError, match='little-endian'):
        list(decode_batch(b'\x00\x00\x00\x00' + data[4:]))


def test_an_encoder_starts_empty_after_each_take():
    enc = BatchEncoder(TOPICS)
    enc.add(1, 5, b'abc')
    assert len(enc) == 1 and enc.size == 17
    enc.take()
    assert len(enc) == 0 and list(decode_batch(enc.take())) == []
