"""The logger and its bags under bad conditions (issue 6)."""
import signal
import subprocess
from pathlib import Path

import pytest
from support import spin_until

from emva_ros.wire.bag import BagError, BagWriter, bag_path
from emva_ros.tools.ros2run import resolve

N = 300


def start_logger(launch, out: Path, flush: float = 0.1) -> subprocess.Popen:
    return launch([resolve('emva_ros', 'logger'), '--ros-args', '-p', f'output_dir:={out}',
                   '-p', 'bag_name:=bag', '-p', f'flush_interval:={flush}',
                   '-p', "topics:=['/emva/state']"])


def publish(n: int, mcap: Path, context, executor) -> None:
    """Publish n states once the logger has subscribed; keep the publisher alive until
    the bag file on disk holds all of them (a valid MCAP at every flush), so the test
    does not depend on how fast a loaded machine runs the logger."""
    import rclpy
    from sensor_msgs.msg import JointState

    from emva_ros.nodes.common import RECORD_QOS
    node = rclpy.create_node('source', context=context)
    pub = node.create_publisher(JointState, '/emva/state', RECORD_QOS)
    executor.add_node(node)
    spin_until(executor, lambda: pub.get_subscription_count() > 0, timeout=20,
               what='the logger to subscribe')
    for k in range(n):
        pub.publish(JointState(name=['armature'], position=[float(k)]))
        executor.spin_once(timeout_sec=0.0)
    spin_until(executor, lambda: flushed(mcap, n), timeout=90, what=f'{mcap} to hold {n}')
    executor.remove_node(node)
    node.destroy_node()


def count_messages(mcap: Path) -> int:
    """Message records in an MCAP file, read record by record (mcap's StreamReader)."""
    from mcap.stream_reader import StreamReader
    with open(mcap, 'rb') as f:
        return sum(type(r).__name__ == 'Message'
                   for r in StreamReader(f, skip_magic=False).records)


def flushed(mcap: Path, n: int) -> bool:
    """True once the file on disk holds n messages."""
    try:
        return count_messages(mcap) >= n
    except Exception:  # noqa: BLE001 - not created or not flushed yet
        return False


def read_positions(path: Path) -> list[float]:
    from rosbags.highlevel import AnyReader
    with AnyReader([path]) as reader:
        return [reader.deserialize(raw, c.msgtype).position[0]
                for c, _, raw in reader.messages()]


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_finalize_the_bag(tmp_path, sig, launch, ros_context, executor):
    proc = start_logger(launch, tmp_path)
    publish(N, tmp_path / 'bag' / 'bag_0.mcap', ros_context, executor)
    proc.send_signal(sig)
    proc.communicate(timeout=20)
    assert proc.returncode == 128 + sig
    bag = tmp_path / 'bag'
    assert (bag / 'metadata.yaml').exists()
    assert read_positions(bag) == [float(k) for k in range(N)]


def test_after_sigkill_the_mcap_reads_up_to_the_last_flush(tmp_path, launch, ros_context,
                                                           executor):
    proc = start_logger(launch, tmp_path, flush=0.1)
    publish(N, tmp_path / 'bag' / 'bag_0.mcap', ros_context, executor)  # read while running
    proc.kill()
    proc.communicate(timeout=20)
    mcap = tmp_path / 'bag' / 'bag_0.mcap'
    assert not (tmp_path / 'bag' / 'metadata.yaml').exists()  # never closed
    assert read_positions(mcap) == [float(k) for k in range(N)]  # rosbags, bare .mcap
    assert count_messages(mcap) == N  # Foxglove's reference reader, record by record


def test_an_existing_bag_is_never_overwritten(tmp_path):
    BagWriter(tmp_path / 'b').close()
    before = sorted(p.name for p in (tmp_path / 'b').iterdir())
    with pytest.raises(BagError, match='already exists'):
        BagWriter(tmp_path / 'b')
    with pytest.raises(BagError, match='already exists'):
        bag_path(tmp_path, 'b')
    assert sorted(p.name for p in (tmp_path / 'b').iterdir()) == before


@pytest.mark.parametrize('name', ['../escape', '/abs', 'a/b', '.hidden', '', '-x'])
def test_a_bag_name_cannot_escape_the_output_directory(tmp_path, name):
    with pytest.raises(BagError, match='must be'):
        bag_path(tmp_path, name)


def test_unwritable_output_is_reported_not_a_crash(tmp_path, ros_context):
    from rclpy.parameter import Parameter

    from emva_ros.nodes.logger_node import LoggerNode
    blocker = tmp_path / 'file'
    blocker.write_text('not a directory')
    node = LoggerNode(context=ros_context, parameter_overrides=[
        Parameter('output_dir', value=str(blocker)), Parameter('bag_name', value='b')])
    errors = node.stats()['errors']
    assert node.bag is None and errors
    assert 'cannot create bag' in errors[0] and str(blocker) in errors[0]
    node.destroy_node()


def test_files_split_by_size_and_metadata_lists_them(tmp_path):
    import yaml
    w = BagWriter(tmp_path / 's', max_file_size=500)
    w.add_topic('/t', 'std_msgs/msg/String')
    data = b'\x00\x01\x00\x00' + (6).to_bytes(4, 'little') + b'hello\x00' + b'\x00\x00'
    for k in range(100):
        w.write('/t', 1_000_000 + k, data)
    w.close()
    meta = yaml.safe_load((tmp_path / 's' / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert len(info['relative_file_paths']) > 1
    assert sum(f['message_count'] for f in info['files']) == info['message_count'] == 100
