"""Is a bag what rosbag2 reads? Its version 9 decoding rules, checked without ROS.

The rules are those of rosbag2_storage's decoder (``include/rosbag2_storage/yaml.hpp``
and ``src/rosbag2_storage/qos.cpp``, metadata version 9) and of its MCAP plugin
(``rosbag2_storage_mcap``): which keys must exist and of which YAML type (yaml-cpp's
``as<std::string>()`` takes any scalar but no sequence or map, ``as<uint64_t>()`` a
non-negative whole number, ``as<bool>()`` true/false), which QoS policy names rmw's
``rmw_qos_*_policy_from_str`` knows, and in each .mcap the channel metadata and the
``rosbag2`` Metadata record. ``problems(bag_dir)`` lists every rule a bag breaks ('' none).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

__all__ = ['problems', 'metadata_problems', 'qos_problems', 'mcap_problems']

VERSION = 9
# rmw/src/qos_string_conversions.c: the names rmw_qos_*_policy_from_str accepts
POLICIES = {
    'history': ('system_default', 'keep_last', 'keep_all', 'unknown'),
    'reliability': ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available'),
    'durability': ('system_default', 'transient_local', 'volatile', 'unknown',
                   'best_available'),
    'liveliness': ('system_default', 'automatic', 'manual_by_node', 'manual_by_topic',
                   'unknown', 'best_available'),
}
TIMES = ('deadline', 'lifespan', 'liveliness_lease_duration')


def _scalar(v: Any) -> bool:
    """yaml-cpp's as<std::string>(): any scalar (not a sequence or map; null is not)."""
    return isinstance(v, (str, int, float, bool))


def _uint(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _need(out: list[str], where: str, node: Any, key: str, kind: str) -> Any:
    """Check ``node[key]`` exists and is of ``kind`` (str, uint, bool, map, seq)."""
    if not isinstance(node, dict) or key not in node:
        out.append(f'{where}.{key}: missing')
        return None
    v = node[key]
    ok = {'str': _scalar, 'uint': _uint, 'bool': lambda x: isinstance(x, bool),
          'map': lambda x: isinstance(x, dict), 'seq': lambda x: isinstance(x, list)}[kind](v)
    if not ok:
        out.append(f'{where}.{key}: expected {kind}, got {type(v).__name__} {v!r:.60}')
        return None
    return v


def qos_problems(offers: Any, where: str) -> list[str]:
    """qos.cpp, version 9: a sequence of QoS maps with policy names."""
    out: list[str] = []
    if not isinstance(offers, list):
        return [f'{where}: expected a sequence of QoS maps (version 9), got '
                f'{type(offers).__name__}']
    for i, q in enumerate(offers):
        w = f'{where}[{i}]'
        if not isinstance(q, dict):
            out.append(f'{w}: expected a map')
            continue
        for policy, names in POLICIES.items():
            v = q.get(policy)
            if policy == 'history' and _uint(v):
                continue  # history is tried as an int first
            if v not in names:
                out.append(f'{w}.{policy}: {v!r} is not one of {list(names)}')
        _need(out, w, q, 'depth', 'uint')
        for t in TIMES:
            d = _need(out, w, q, t, 'map')
            if d is not None:
                _need(out, f'{w}.{t}', d, 'sec', 'uint')
                _need(out, f'{w}.{t}', d, 'nsec', 'uint')
        _need(out, w, q, 'avoid_ros_namespace_conventions', 'bool')
    return out


def metadata_problems(info: Any, where: str = 'rosbag2_bagfile_information') -> list[str]:
    """yaml.hpp's BagMetadata decode at version 9."""
    out: list[str] = []
    if not isinstance(info, dict):
        return [f'{where}: expected a map']
    if info.get('version') != VERSION:
        out.append(f'{where}.version: expected {VERSION}, got {info.get("version")!r}')
    _need(out, where, info, 'storage_identifier', 'str')
    for key, sub in (('duration', 'nanoseconds'), ('starting_time', 'nanoseconds_since_epoch')):
        d = _need(out, where, info, key, 'map')
        if d is not None:
            _need(out, f'{where}.{key}', d, sub, 'uint')
    _need(out, where, info, 'message_count', 'uint')
    topics = _need(out, where, info, 'topics_with_message_count', 'seq') or []
    for i, t in enumerate(topics):
        w = f'{where}.topics_with_message_count[{i}]'
        meta = _need(out, w, t, 'topic_metadata', 'map')
        _need(out, w, t, 'message_count', 'uint')
        if meta is None:
            continue
        for key in ('name', 'type', 'serialization_format', 'type_description_hash'):
            _need(out, f'{w}.topic_metadata', meta, key, 'str')
        if 'offered_qos_profiles' not in meta:
            out.append(f'{w}.topic_metadata.offered_qos_profiles: missing')
        else:
            out += qos_problems(meta['offered_qos_profiles'],
                                f'{w}.topic_metadata.offered_qos_profiles')
    paths = _need(out, where, info, 'relative_file_paths', 'seq') or []
    out += [f'{where}.relative_file_paths[{i}]: expected str' for i, p in enumerate(paths)
            if not _scalar(p)]
    _need(out, where, info, 'compression_format', 'str')
    _need(out, where, info, 'compression_mode', 'str')
    for i, f in enumerate(_need(out, where, info, 'files', 'seq') or []):
        w = f'{where}.files[{i}]'
        _need(out, w, f, 'path', 'str')
        _need(out, w, f, 'message_count', 'uint')
        for key, sub in (('duration', 'nanoseconds'),
                         ('starting_time', 'nanoseconds_since_epoch')):
            d = _need(out, w, f, key, 'map')
            if d is not None:
                _need(out, f'{w}.{key}', d, sub, 'uint')
    custom = info.get('custom_data', 'missing')
    if custom == 'missing':
        out.append(f'{where}.custom_data: missing')
    elif custom is not None and not (isinstance(custom, dict) and all(
            _scalar(k) and _scalar(v) for k, v in custom.items())):
        out.append(f'{where}.custom_data: expected a map of strings or null')
    _need(out, where, info, 'ros_distro', 'str')
    if isinstance(info.get('files'), list) and isinstance(info.get('relative_file_paths'), list):
        if [f.get('path') for f in info['files']] != info['relative_file_paths']:
            out.append(f'{where}.files: paths differ from relative_file_paths')
    return out


def mcap_problems(path: Path) -> list[str]:
    """The MCAP plugin's side: profile ros2, each channel's offered_qos_profiles (a YAML
    string of a version 9 sequence) and topic_type_hash, and the rosbag2 record."""
    from mcap.reader import make_reader
    out: list[str] = []
    with open(path, 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        if header.profile != 'ros2':
            out.append(f'{path.name}: header profile {header.profile!r}, expected ros2')
        summary = reader.get_summary()
        if summary is None:
            return out + [f'{path.name}: no summary (not closed; reindex it)']
        for ch in summary.channels.values():
            w = f'{path.name}: channel {ch.topic}'
            text = ch.metadata.get('offered_qos_profiles')
            if text is None:
                out.append(f'{w}: no offered_qos_profiles')
            elif text:
                out += qos_problems(yaml.safe_load(text), f'{w} offered_qos_profiles')
            if 'topic_type_hash' not in ch.metadata:
                out.append(f'{w}: no topic_type_hash')
        records = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        if not records:
            return out + [f'{path.name}: no rosbag2 metadata record']
        meta = records[-1].metadata
        if 'serialized_metadata' not in meta:
            out.append(f'{path.name}: rosbag2 record has no serialized_metadata')
        else:
            out += metadata_problems(yaml.safe_load(meta['serialized_metadata']),
                                     f'{path.name}: serialized_metadata')
        if 'ROS_DISTRO' not in meta:
            out.append(f'{path.name}: rosbag2 record has no ROS_DISTRO')
    return out


def problems(bag: str | Path) -> list[str]:
    """Every rosbag2 version 9 rule the bag directory ``bag`` breaks."""
    bag = Path(bag)
    meta_file = bag / 'metadata.yaml'
    if not meta_file.is_file():
        return [f'{bag}: no metadata.yaml']
    raw = yaml.safe_load(meta_file.read_text())
    if not isinstance(raw, dict) or 'rosbag2_bagfile_information' not in raw:
        return [f'{meta_file}: no rosbag2_bagfile_information']
    info = raw['rosbag2_bagfile_information']
    out = metadata_problems(info)
    for rel in info.get('relative_file_paths') or []:
        f = bag / str(rel)
        out += mcap_problems(f) if f.is_file() else [f'{bag}: listed file {rel} missing']
    return out
