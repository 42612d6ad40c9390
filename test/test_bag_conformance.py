"""Bags as rosbag2 reads them (metadata version 9): the decoding rules of rosbag2_storage's
yaml.hpp/qos.cpp and its MCAP plugin (emva_ros.wire.conformance) on a bag from the bench,
a split bag and a bag written by the writer alone; the offered QoS recovered by rosbags."""
from __future__ import annotations

from pathlib import Path

import yaml
from rosbags.interfaces import QosDurability, QosHistory, QosReliability
from rosbags.rosbag2 import Reader

from emva_ros.wire.bag import BagWriter, qos
from emva_ros.wire.conformance import metadata_problems, problems

STRING = b'\x00\x01\x00\x00\x06\x00\x00\x00hello\x00'  # CDR std_msgs/String 'hello'


def offered(reader: Reader) -> dict[str, list]:
    return {c.topic: c.ext.offered_qos_profiles for c in reader.connections}


def test_a_written_bag_follows_rosbag2_v9_and_its_qos_reads_back(tmp_path):
    w = BagWriter(tmp_path / 'b')
    w.add_topic('/a', 'std_msgs/msg/String', [qos(10)])
    w.add_topic('/latched', 'std_msgs/msg/String', [qos(1, transient_local=True)])
    w.add_topic('/quiet', 'std_msgs/msg/String', lambda: [qos(5, reliable=False)])
    for k in range(3):
        w.write('/a', 1000 + k, STRING)
    w.write('/latched', 1500, STRING)
    w.close()
    assert problems(tmp_path / 'b') == []
    info = yaml.safe_load((tmp_path / 'b' / 'metadata.yaml').read_text())
    topics = {t['topic_metadata']['name']: t for t in
              info['rosbag2_bagfile_information']['topics_with_message_count']}
    first = topics['/a']['topic_metadata']['offered_qos_profiles']
    assert isinstance(first, list) and first[0]['reliability'] == 'reliable'
    assert topics['/quiet']['message_count'] == 0  # declared, never written: still listed
    with Reader(tmp_path / 'b') as r:
        q = offered(r)
        assert q['/a'][0].depth == 10 and q['/a'][0].reliability == QosReliability.RELIABLE
        assert q['/latched'][0].durability == QosDurability.TRANSIENT_LOCAL
        assert q['/quiet'][0].reliability == QosReliability.BEST_EFFORT
        assert r.message_count == 4


def test_the_rules_refuse_the_version_8_string_form_and_bad_policies():
    good = {'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
            'durability': 'volatile', 'deadline': {'sec': 0, 'nsec': 0},
            'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'automatic',
            'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
            'avoid_ros_namespace_conventions': False}
    info = {'version': 9, 'storage_identifier': 'mcap',
            'duration': {'nanoseconds': 0}, 'starting_time': {'nanoseconds_since_epoch': 0},
            'message_count': 0, 'relative_file_paths': [], 'files': [],
            'compression_format': '', 'compression_mode': '', 'custom_data': None,
            'ros_distro': 'kilted', 'topics_with_message_count': [{
                'message_count': 0, 'topic_metadata': {
                    'name': '/a', 'type': 'std_msgs/msg/String',
                    'serialization_format': 'cdr', 'type_description_hash': 'RIHS01_x',
                    'offered_qos_profiles': [good]}}]}
    assert metadata_problems(info) == []
    meta = info['topics_with_message_count'][0]['topic_metadata']
    meta['offered_qos_profiles'] = yaml.safe_dump([good])  # the v4-8 form, at version 9
    assert any('expected a sequence' in p for p in metadata_problems(info))
    meta['offered_qos_profiles'] = [{**good, 'reliability': 1}]  # v8 integer policy
    assert any('reliability: 1 is not one of' in p for p in metadata_problems(info))
    del info['ros_distro']
    assert any(p.endswith('ros_distro: missing') for p in metadata_problems(info))


def test_a_split_bag_conforms_and_every_file_has_the_rosbag2_record(tmp_path):
    w = BagWriter(tmp_path / 's', max_file_size=300)
    w.add_topic('/a', 'std_msgs/msg/String', [qos(10)])
    for k in range(60):
        w.write('/a', 1000 + k, STRING)
    w.close()
    info = yaml.safe_load((tmp_path / 's' / 'metadata.yaml').read_text())
    files = info['rosbag2_bagfile_information']['relative_file_paths']
    assert len(files) > 2
    assert problems(tmp_path / 's') == []  # includes each file's rosbag2 record
    with Reader(tmp_path / 's') as r:
        assert r.message_count == 60 and offered(r)['/a'][0].depth == 10


def test_a_bench_bag_conforms_with_the_qos_its_publishers_offered(make_bench):
    summary = make_bench('run', cycles=1).run()
    bag = summary['bag']
    assert problems(bag) == []
    with Reader(bag) as r:
        q = offered(r)
    state, info = q['/emva/state'], q['/emva/plant_info']
    assert len(state) == 1  # the plant alone publishes it
    assert state[0].reliability == QosReliability.RELIABLE
    assert state[0].durability == QosDurability.VOLATILE
    assert info[0].durability == QosDurability.TRANSIENT_LOCAL
    # DDS discovery does not carry history and depth: the graph (and so rosbag2's
    # recorder) reports them unknown / 0 for every offer
    assert state[0].history == QosHistory.UNKNOWN and state[0].depth == 0


def test_a_bench_bag_split_by_duration_and_zstd_compressed_reads_as_one(make_bench):
    """As `ros2 bag record --max-bag-duration` with zstd chunks: several files, every one
    closed and listed, rosbags reads them as one bag with every message."""
    summary = make_bench('run', cycles=2, logger={'max_bag_duration': 0.02,
                                                  'compression': 'zstd'}).run()
    bag = summary['bag']
    info = yaml.safe_load((Path(bag) / 'metadata.yaml').read_text())
    files = info['rosbag2_bagfile_information']['relative_file_paths']
    assert len(files) >= 4  # 80 ms of simulated time in 20 ms files
    assert problems(bag) == []
    with Reader(bag) as r:
        assert r.message_count == sum(summary['published'].values())
    from mcap.reader import make_reader
    with open(Path(bag) / files[0], 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert chunks and all(c.compression == 'zstd' for c in chunks)
