"""Executables resolve as ``ros2 run`` resolves them and start (issue 3)."""
import os
import signal
import subprocess
import sys

import pytest
from support import spin_until

from emva_ros.tools.ros2run import resolve

NAMES = ('plant', 'reference', 'controller', 'logger', 'bench', 'report', 'sweep', 'reindex',
         'stand')


def test_every_executable_is_where_ros2run_looks():
    from ament_index_python.packages import get_package_prefix
    prefix = get_package_prefix('emva_ros')
    for name in NAMES:
        path = resolve('emva_ros', name)
        assert str(path) == os.path.join(prefix, 'lib', 'emva_ros', name)
        assert os.access(path, os.X_OK)


def wait_for_node(name: str, proc: subprocess.Popen, context, executor,
                  timeout: float = 60.0) -> None:
    """Wait until node ``name`` is in the ROS graph (start-up time varies with load)."""
    import rclpy
    probe = rclpy.create_node('probe_graph', context=context)
    executor.add_node(probe)
    spin_until(executor, lambda: name in probe.get_node_names() or proc.poll() is not None,
               timeout=timeout, what=f'node {name}', step=0.1)
    assert proc.poll() is None, proc.communicate()[1].decode()
    executor.remove_node(probe)
    probe.destroy_node()


@pytest.mark.parametrize('sig', (signal.SIGINT, signal.SIGTERM))
@pytest.mark.parametrize('name', ('reference', 'controller', 'logger'))
def test_node_executables_stop_cleanly_on_sigint_and_sigterm(name, sig, tmp_path, launch,
                                                             ros_context, executor):
    proc = launch([resolve('emva_ros', name), '--ros-args', '-p', f'output_dir:={tmp_path}']
                  if name == 'logger' else [resolve('emva_ros', name)], cwd=tmp_path)
    wait_for_node(name, proc, ros_context, executor)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 128 + sig, err.decode()  # 130 SIGINT, 143 SIGTERM
    assert 'Traceback' not in err.decode()


def _as_a_background_job() -> None:
    """What a shell's ``cmd &`` (and nohup) leaves a child: SIGINT and SIGHUP ignored."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)


def test_a_node_started_as_a_background_job_still_stops_on_sigint(tmp_path, launch,
                                                                    ros_context, executor):
    """An inherited SIG_IGN does not make a node deaf: it installs its own handlers
    (``StopSignals``), so SIGINT still stops it cleanly with 130 (a bare Python child
    would ignore it: test_stop)."""
    proc = launch([resolve('emva_ros', 'reference')], cwd=tmp_path,
                  preexec_fn=_as_a_background_job)
    wait_for_node('reference', proc, ros_context, executor)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 130, err.decode()


def bench_recording(launch, tmp_path, *args) -> subprocess.Popen:
    """A long open-loop bench run in tmp_path/run, once its bag holds 200 kB."""
    import time
    proc = launch([resolve('emva_ros', 'bench'), '--cycles', '100000', '--out', tmp_path,
                   '--name', 'run', '--controller', 'open_loop', *args], cwd=tmp_path)
    mcap = tmp_path / 'run' / 'bag' / 'bag_0.mcap'
    end = time.monotonic() + 60
    while (not mcap.exists() or mcap.stat().st_size < 200_000) and time.monotonic() < end:
        assert proc.poll() is None, proc.communicate()[1].decode()[-2000:]
        time.sleep(0.1)
    return proc


@pytest.mark.parametrize('sig', (signal.SIGINT, signal.SIGTERM))
def test_the_bench_stops_cleanly_on_sigint_and_sigterm(sig, tmp_path, launch):
    """Mid-run: the bag is finalized (metadata.yaml, readable), summary.json says it
    was interrupted, the exit status names the signal."""
    import json

    from rosbags.rosbag2 import Reader
    proc = bench_recording(launch, tmp_path)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + sig, err.decode()[-2000:]
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['interrupted'] is True
    with Reader(tmp_path / 'run' / 'bag') as r:
        assert r.message_count == summary['bag_messages'] > 0


@pytest.mark.parametrize('sig', (signal.SIGTERM, signal.SIGKILL))
def test_with_a_logger_process_even_a_killed_bench_leaves_a_closed_bag(sig, tmp_path,
                                                                        launch):
    """``--recorder process``: SIGTERM stops both cleanly; after SIGKILL of the bench the
    logger, told by the kernel that its parent died, still closes the bag (metadata.yaml
    and every .mcap read back) and exits."""
    import time

    from rosbags.rosbag2 import Reader
    proc = bench_recording(launch, tmp_path, '--recorder', 'process')
    proc.send_signal(sig)
    proc.communicate(timeout=30)
    assert proc.returncode == (128 + sig if sig != signal.SIGKILL else -sig)
    meta = tmp_path / 'run' / 'bag' / 'metadata.yaml'
    spin = time.monotonic() + 30
    while not meta.exists() and time.monotonic() < spin:
        time.sleep(0.1)
    assert meta.exists(), (tmp_path / 'run' / 'logger.log').read_text()[-6000:]
    with Reader(tmp_path / 'run' / 'bag') as r:
        assert r.message_count == sum(1 for _ in r.messages()) > 500
    params = tmp_path / 'run' / 'logger_params.yaml'

    def logger_running() -> bool:
        return subprocess.run(['pgrep', '-f', str(params)], capture_output=True).returncode == 0
    while logger_running() and time.monotonic() < spin:
        time.sleep(0.1)
    assert not logger_running(), (tmp_path / 'run' / 'logger.log').read_text()[-2000:]


def test_bench_executable_answers_help():
    out = subprocess.run([str(resolve('emva_ros', 'bench')), '--help'], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0 and '--controller' in out.stdout


def test_plant_alone_publishes_clock_and_state(tmp_path, launch, ros_context, executor):
    """``plant`` as its own process: /clock and emva/state reach another process."""
    import rclpy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from emva_ros.wire.schema import STATE_LAYOUT
    proc = launch([resolve('emva_ros', 'plant')], cwd=tmp_path)
    node = rclpy.create_node('probe', context=ros_context)
    got = {'clock': [], 'state': []}
    node.create_subscription(Clock, '/clock', got['clock'].append, 10)
    node.create_subscription(JointState, '/emva/state', got['state'].append, 10)
    executor.add_node(node)
    spin_until(executor, lambda: got['clock'] and got['state'] or proc.poll() is not None,
               timeout=30, what='/clock and /emva/state from the plant process')
    assert proc.poll() is None, proc.communicate()[1].decode()
    state = got['state'][-1]
    assert tuple(state.name) == STATE_LAYOUT.joints
    assert got['clock'][-1].clock.sec >= 1  # simulated time starts above zero
    node.destroy_node()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 130, err.decode()[-3000:]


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


@pytest.mark.parametrize('exe,value,reason', [
    ('controller', 'controller_type:=bogus',
     "controller_type: 'bogus' is not one of ['open_loop', 'feedforward', 'pid', 'lqr', "
     "'learning']"),
    ('controller', 'flux.beta:=0.0', 'flux.beta: 0.0 is outside (0.0, 1.9] 1'),
    ('plant', 'actuator_seed:=-2', 'actuator_seed: Parameter actuator_seed out of range. Min: '
     '-1, Max: 2147483647, value: -2'),
    ('plant', 'control_period:=-1.0', 'control_period: Parameter control_period out of range '
     'Min: 1e-05, Max: 0.01, value: -1.0'),
    ('reference', 'rpm:=fast', "rpm: Trying to set parameter 'rpm' to 'fast' of type "
     "'STRING', expecting type 'DOUBLE'"),
])
def test_a_bad_start_up_value_is_refused_in_one_line(exe, value, reason, tmp_path):
    """``-p`` values pass the checks a live set does: one line naming the parameter (the
    reason a live set gets), exit 2, no traceback."""
    out = subprocess.run([str(resolve('emva_ros', exe)), '--ros-args', '-p', value],
                         capture_output=True, text=True, timeout=60, cwd=tmp_path)
    ours = [ln for ln in out.stderr.splitlines() if 'RTPS_TRANSPORT_SHM' not in ln
            and ln.strip()]
    assert out.returncode == 2, out.stderr
    assert ours == [f'error: /{exe}: {reason}']


def test_broken_bench_config_names_file_and_key(tmp_path):
    bad = tmp_path / 'bench.yaml'
    bad.write_text('parameters: nodes.yaml\nplant: paper.yaml\nactuator_seed: -1\n'
                   'sensing: sensors\nrpm: fast\ncycles: 2\ncontroller: pid\n'
                   'out: runs\nreal_time_factor: 0.0\n')
    out = subprocess.run([sys.executable, '-m', 'emva_ros.tools.bench', '--config', str(bad)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert out.stderr.strip() == f"error: {bad}: rpm: expected a number in [100.0, 12000.0] " \
        "rpm, got 'fast'"
