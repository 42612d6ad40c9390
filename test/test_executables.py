"""Executables resolve as ``ros2 run`` resolves them and start (issue 3)."""
import os
import signal
import subprocess
import sys
import time

import pytest

from emva_ros.ros2run import resolve

NAMES = ('plant', 'reference', 'controller', 'logger', 'bench', 'report')


def test_every_executable_is_where_ros2run_looks():
    from ament_index_python.packages import get_package_prefix
    prefix = get_package_prefix('emva_ros')
    for name in NAMES:
        path = resolve('emva_ros', name)
        assert str(path) == os.path.join(prefix, 'lib', 'emva_ros', name)
        assert os.access(path, os.X_OK)


def wait_for_node(name: str, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    """Wait until node ``name`` is in the ROS graph (start-up time varies with load)."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        probe = rclpy.create_node('probe_graph', context=ctx)
        end = time.monotonic() + timeout
        while name not in probe.get_node_names():
            assert proc.poll() is None, proc.communicate()[1].decode()
            assert time.monotonic() < end, f'node {name} never appeared'
            time.sleep(0.1)
        probe.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


@pytest.mark.parametrize('name', ('reference', 'controller', 'logger'))
def test_node_executables_start_and_stop_on_sigint(name, tmp_path):
    proc = subprocess.Popen([str(resolve('emva_ros', name)), '--ros-args', '-p',
                             f'output_dir:={tmp_path}'] if name == 'logger' else
                            [str(resolve('emva_ros', name))],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
    wait_for_node(name, proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err.decode()


def test_bench_executable_answers_help():
    out = subprocess.run([str(resolve('emva_ros', 'bench')), '--help'], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0 and '--controller' in out.stdout


def test_plant_alone_publishes_clock_and_state(tmp_path):
    """``plant`` as its own process: /clock and emva/state reach another process."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    proc = subprocess.Popen([str(resolve('emva_ros', 'plant'))], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=tmp_path)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node('probe', context=ctx)
        got = {'clock': [], 'state': []}
        node.create_subscription(Clock, '/clock', got['clock'].append, 10)
        node.create_subscription(JointState, '/emva/state', got['state'].append, 10)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        end = time.monotonic() + 20.0
        while time.monotonic() < end and not (got['clock'] and got['state']):
            ex.spin_once(timeout_sec=0.1)
        assert got['clock'] and got['state'], proc.stderr.read1().decode() \
            if proc.poll() is not None else 'no message'
        state = got['state'][-1]
        assert list(state.name) == ['armature', 'valve', 'upper_coil', 'lower_coil']
        assert got['clock'][-1].clock.sec >= 1  # simulated time starts above zero
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=10)
    assert proc.returncode == 0


def test_broken_config_stops_the_executable_with_one_line(tmp_path):
    from emva_ros.core.params import resolve_config
    bad = tmp_path / 'bad.yaml'
    text = resolve_config('paper.yaml').read_text()
    bad.write_text(text.replace('m_a: 0.25 ', 'm_a: -1 '))
    out = subprocess.run([str(resolve('emva_ros', 'plant')), '--ros-args', '-p',
                          f'config:={bad}'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    # ours: one line, no traceback (Fast DDS may add its own shared-memory warnings
    # when several participants start at once; they are not ours to silence)
    ours = [ln for ln in out.stderr.splitlines() if 'RTPS_TRANSPORT_SHM' not in ln
            and ln.strip()]
    assert ours == [f'error: {bad}: mechanics.m_a: -1 is outside (0, inf] kg']


def test_broken_bench_config_names_file_and_key(tmp_path):
    bad = tmp_path / 'bench.yaml'
    bad.write_text('parameters: nodes.yaml\nrpm: fast\ncycles: 2\ncontroller: pid\n'
                   'out: runs\nreal_time_factor: 0.0\n')
    out = subprocess.run([sys.executable, '-m', 'emva_ros.bench', '--config', str(bad)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert out.stderr.strip() == f"error: {bad}: rpm: expected a number in [100.0, 12000.0] " \
        "rpm, got 'fast'"
