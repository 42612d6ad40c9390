"""A smoke run of the benchmark suite with tiny sizes: it runs and reports every figure.
Speeds are not asserted (noisy machines); only that each measurement happened."""
import json
import subprocess
import sys

import pytest


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_benchmark_quick_run(tmp_path):
    out = tmp_path / 'b.json'
    proc = subprocess.run([sys.executable, '-m', 'emva_ros.tools.benchmark', '--quick', '--json',
                           str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads(out.read_text())
    assert r['ping_pong']['events_round_trips_per_s'] > 0
    assert r['bench']['steps_per_s'] > 0 and r['bench']['messages_lost'] == 0
    assert r['processes']['steps_per_s'] > 0
    assert r['plant_core']['plant_us_per_period'] > 0
    assert r['logger']['lost'] == 0 and r['logger']['recorded'] == r['logger']['sent']
    assert r['logger_batched']['lost'] == 0 and r['logger_batched']['batch'] == 40
    for name, t in r['topologies'].items():  # every arrangement records all it is sent
        assert t['real_time_factor'] > 0 and t['recorded'] == t['published'] > 0, name
    assert 'growth_mb' in r['memory']
    assert r['sweep']['points_per_s_1'] > 0 and r['sweep']['points_per_s_2'] > 0
    assert r['sweep']['worker_rss_mb_2'] > 0 and r['sweep']['bench_vs_point'] > 0
    assert r['compression']['zstd']['bytes'] < r['compression']['none']['bytes']
