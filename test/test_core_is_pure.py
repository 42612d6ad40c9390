"""The core imports no rclpy (one model for nodes, tests, benchmarks, studies)."""
import subprocess
import sys


def test_core_imports_without_rclpy():
    code = ('import sys; sys.modules["rclpy"] = None\n'
            'import emva_ros.core.params, emva_ros.core.magnet, emva_ros.core.plant, '
            'emva_ros.core.linear, emva_ros.core.controller, emva_ros.core.reference, '
            'emva_ros.core.events, emva_ros.core.simulation\n'
            'assert not any(m == "rclpy" or m.startswith("rclpy.") for m in sys.modules '
            'if sys.modules[m] is not None)\n')
    subprocess.run([sys.executable, '-c', code], check=True)
