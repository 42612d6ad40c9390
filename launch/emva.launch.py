"""The emva_ros test stand: plant, reference, controller and logger, one launch.

    ros2 launch emva_ros emva.launch.py controller:=lqr rpm:=4000 output_dir:=runs

For machines with a ROS 2 install (launch and launch_ros); where ROS comes from the
package index, `ros2 run emva_ros stand` starts the same four processes with the same
arguments. Every node reads the shared parameter file (`params_file`, by default the
installed config/nodes.yaml), then the arguments below.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory('emva_ros')
    args = {
        'params_file': (os.path.join(share, 'config', 'nodes.yaml'),
                        "the nodes' parameters (--params-file layout)"),
        'plant': ('paper.yaml', 'the actuator design (plant file)'),
        'controller': ('pid', 'flight law: open_loop, feedforward, pid, lqr, learning'),
        'rpm': ('3000.0', 'engine speed [rpm]'),
        'real_time_factor': ('1.0', 'simulated / wall time (0: as fast as possible)'),
        'output_dir': ('runs', 'the logger writes its bag directory here'),
    }
    declared = [DeclareLaunchArgument(k, default_value=v, description=d)
                for k, (v, d) in args.items()]
    cfg = {k: LaunchConfiguration(k) for k in args}
    own = {
        'plant': {'config': cfg['plant'], 'real_time_factor': cfg['real_time_factor']},
        'reference': {'config': cfg['plant'], 'rpm': cfg['rpm']},
        'controller': {'config': cfg['plant'], 'controller_type': cfg['controller']},
        'logger': {'output_dir': cfg['output_dir']},
    }
    nodes = [Node(package='emva_ros', executable=name, name=name, output='screen',
                  parameters=[cfg['params_file'], values])
             for name, values in own.items()]
    return LaunchDescription(declared + nodes)
