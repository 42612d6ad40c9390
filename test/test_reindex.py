"""A bag left by SIGKILL is rebuilt by `reindex` (issue 15): every message of every
complete chunk kept, counted in metadata.yaml, readable by rosbags, rosbag2's rules met.

The chunks a crashed file holds complete are counted here by a parser of the MCAP record
framing of our own (opcode, length; Chunk records and the Message records inside them),
independent of the reader reindex uses."""
from __future__ import annotations

import os
import signal
import struct
import subprocess
import time
from pathlib import Path

import yaml
from rosbags.highlevel import AnyReader

from emva_ros.tools.ros2run import resolve
from emva_ros.wire.conformance import problems
from emva_ros.wire.reindex import reindex

MAGIC = b'\x89MCAP0\r\n'
CHUNK, MESSAGE = 0x06, 0x05


def complete_chunk_messages(path: Path) -> int:
    """Messages inside the Chunk records that the file holds whole (uncompressed)."""
    data = path.read_bytes()
    assert data[:8] == MAGIC
    pos, n = 8, 0
    while pos + 9 <= len(data):
        op, length = struct.unpack_from('<BQ', data, pos)
        body = pos + 9
        if body + length > len(data):
            break  # the record the crash cut
        if op == CHUNK:
            (clen,) = struct.unpack_from('<I', data, body + 28)
            comp = data[body + 32: body + 32 + clen]
            assert comp == b''  # the bench writes uncompressed chunks
            (rlen,) = struct.unpack_from('<Q', data, body + 32 + clen)
            r = body + 40 + clen
            end = r + rlen
            while r < end:
                rop, rl = struct.unpack_from('<BQ', data, r)
                n += rop == MESSAGE
                r += 9 + rl
        pos = body + length
    return n


def test_bags_killed_at_ten_moments_are_rebuilt_whole(tmp_path):
    procs = []
    for k in range(10):  # staggered: SIGKILL at ten moments of writing
        out = tmp_path / f'r{k}'
        procs.append((out, subprocess.Popen(
            [resolve('emva_ros', 'bench'), '--cycles', '100000', '--out', out, '--name',
             'run', '--controller', 'open_loop', '--quiet'], stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,  # a ROS domain each, on loopback
            env=dict(os.environ, ROS_DOMAIN_ID=str(150 + k),
                     ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'))))
    try:
        for k, (out, proc) in enumerate(procs):
            mcap = out / 'run' / 'bag' / 'bag_0.mcap'
            end = time.monotonic() + 90
            while (not mcap.exists() or mcap.stat().st_size < 50_000 * (k + 1)) and \
                    time.monotonic() < end:
                assert proc.poll() is None
                time.sleep(0.02)
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=10)
    finally:
        for _, proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    for out, _ in procs:
        bag = out / 'run' / 'bag'
        assert not (bag / 'metadata.yaml').exists()  # the crash left it unclosed
        expected = complete_chunk_messages(bag / 'bag_0.mcap')
        reindex(bag)  # in place
        assert problems(bag) == []
        info = yaml.safe_load((bag / 'metadata.yaml').read_text())
        info = info['rosbag2_bagfile_information']
        with AnyReader([bag]) as reader:
            counts: dict[str, int] = {}
            for conn, _, raw in reader.messages():
                reader.deserialize(raw, conn.msgtype)
                counts[conn.topic] = counts.get(conn.topic, 0) + 1
        assert sum(counts.values()) == info['message_count'] >= expected > 0
        assert {t['topic_metadata']['name']: t['message_count']
                for t in info['topics_with_message_count']
                if t['message_count']} == counts


def test_reindex_of_a_split_bag_and_into_a_new_folder(tmp_path):
    from emva_ros.wire.bag import BagWriter, qos
    w = BagWriter(tmp_path / 'b', max_file_size=400)
    w.add_topic('/a', 'std_msgs/msg/String', [qos(10)])
    for k in range(40):
        w.write('/a', 1000 + k, b'\x00\x01\x00\x00\x06\x00\x00\x00hello\x00')
    w.flush()
    for f in (tmp_path / 'b').glob('*.mcap'):  # as if every file lost its end
        raw = f.read_bytes()
        f.write_bytes(raw[: len(raw) - 40])
    new = reindex(tmp_path / 'b', tmp_path / 'new')
    assert problems(new) == []
    with AnyReader([new]) as reader:
        assert reader.message_count >= 30


def test_the_reindex_executable_refuses_an_existing_target(tmp_path):
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'x.mcap').write_bytes(MAGIC)
    (tmp_path / 'new').mkdir()
    out = subprocess.run([resolve('emva_ros', 'reindex'), tmp_path / 'bag', '--out',
                          tmp_path / 'new'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and 'never overwritten' in out.stderr


def test_a_file_cut_at_any_byte_keeps_exactly_its_complete_chunks(tmp_path):
    """Every cut of a closed file (every 7th byte): the messages recovered are those of
    its complete chunks, never a partial one, never an error."""
    from emva_ros.wire.bag import BagWriter, qos
    from emva_ros.wire.reindex import read_complete
    w = BagWriter(tmp_path / 'b', chunk_size=2000)
    w.add_topic('/a', 'std_msgs/msg/String', [qos(10)])
    for k in range(300):
        w.write('/a', 1000 + k, b'\x00\x01\x00\x00\x06\x00\x00\x00hello\x00')
    w.close()
    raw = (tmp_path / 'b' / 'b_0.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    last = 0
    for n in range(9, len(raw), 7):
        cut.write_bytes(raw[:n])
        got = [t for *_, t, _ in read_complete(cut)]
        assert len(got) == complete_chunk_messages(cut) >= last
        assert got == list(range(1000, 1000 + len(got)))  # in order, none skipped
        last = len(got)
    assert last == 300
