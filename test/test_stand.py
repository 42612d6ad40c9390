"""`stand` starts the four nodes as processes as a launch file would (issue 15.7): a bag
with valve events, a clean stop on a signal, a node that dies is named."""
from __future__ import annotations

import os
import py_compile
import signal
import subprocess
import time
from pathlib import Path

from rosbags.highlevel import AnyReader

from emva_ros.tools.ros2run import resolve


def test_the_stand_runs_the_four_processes_and_stops_cleanly(tmp_path):
    proc = subprocess.Popen([resolve('emva_ros', 'stand'), '--out', tmp_path,
                             '--real-time-factor', '0', '--controller', 'lqr'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        end = time.monotonic() + 90
        mcaps: list[Path] = []
        while time.monotonic() < end:
            mcaps = list(tmp_path.glob('*/bag/bag_0.mcap'))
            if mcaps and mcaps[0].stat().st_size > 400_000:
                break
            assert proc.poll() is None, proc.communicate()[1].decode()[-3000:]
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    text = err.decode()
    assert proc.returncode == 143, text[-3000:]
    assert '[logger] ' in text and 'recording to' in text  # output, prefixed by node
    bag = mcaps[0].parent
    assert (bag / 'metadata.yaml').exists()
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/emva/valve_events']
        events = [reader.deserialize(raw, c.msgtype) for c, _, raw in
                  reader.messages(connections=conns)]
    assert len(events) >= 2


def test_a_node_that_dies_is_named_and_the_stand_fails(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('mechanics: {}\n')
    out = subprocess.run([resolve('emva_ros', 'stand'), '--out', tmp_path, '--plant', bad],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 1
    assert 'exited with status 2' in out.stderr and 'node(s) failed' in out.stderr


def test_the_launch_file_is_installed_and_compiles():
    from ament_index_python.packages import get_package_share_directory
    path = Path(get_package_share_directory('emva_ros')) / 'launch' / 'emva.launch.py'
    assert path.is_file()
    py_compile.compile(str(path), doraise=True)  # launch itself is not installed here
    text = path.read_text()
    for arg in ('controller', 'rpm', 'output_dir', 'params_file'):
        assert f"'{arg}'" in text
    assert os.access(resolve('emva_ros', 'stand'), os.X_OK)
