"""ament_python package emva_ros: executables go to lib/emva_ros/ where `ros2 run` looks."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'emva_ros'
EXECUTABLES = {
    'plant': 'emva_ros.nodes.plant_node:main',
    'reference': 'emva_ros.nodes.reference_node:main',
    'controller': 'emva_ros.nodes.controller_node:main',
    'logger': 'emva_ros.nodes.logger_node:main',
    'bench': 'emva_ros.tools.bench:main',
    'report': 'emva_ros.tools.report:main',
    'sweep': 'emva_ros.tools.sweep:main',
    'reindex': 'emva_ros.tools.reindex:main',
    'stand': 'emva_ros.tools.stand:main',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/config/studies', glob('config/studies/*.yaml')),
        (f'share/{PACKAGE}/msg_docs', glob('msg_docs/*.md')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='emva_ros developers',
    maintainer_email='emva-ros@example.com',
    description='Virtual electromechanical engine-valve test bench on ROS 2',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={'console_scripts': [f'{k} = {v}' for k, v in EXECUTABLES.items()]},
)
