"""Build script: one distribution holding softarm_model (pure) and softarm_ros (ROS edge)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'softarm_ros'

setup(
    name=PACKAGE,
    version='0.2.0',
    packages=find_packages(include=['softarm_model', 'softarm_model.*',
                                    'softarm_ros', 'softarm_ros.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/arms', glob('config/arms/*.yaml')),
        ('share/' + PACKAGE + '/config/foxglove', glob('config/foxglove/*.json')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
        ('share/' + PACKAGE + '/rviz', glob('rviz/*.rviz')),
    ],
    package_data={'softarm_model': ['arms/*.yaml']},   # arms/ links to config/arms
    python_requires='>=3.10',
    install_requires=['numpy>=1.24', 'scipy>=1.10', 'pyyaml>=6'],
    extras_require={
        'fast': ['numba>=0.59'],
        'ros': ['ros-jazzy-rclpy', 'ros-jazzy-common-interfaces',
                'ros-jazzy-rmw-fastrtps-cpp', 'rosbags>=0.10', 'mcap>=1.1',
                'mcap-ros2-support>=0.5'],
        'plot': ['matplotlib>=3.7', 'tqdm>=4'],
        'test': ['pytest>=7', 'hypothesis>=6', 'colcon-common-extensions', 'wheel', 'ruff'],
        'dask': ['dask>=2024', 'distributed>=2024'],
        'mutate': ['mutmut>=3.8'],
    },
    zip_safe=True,
    maintainer='softarm developers',
    maintainer_email='softarm@example.com',
    description='Euler-Bernoulli shape estimation for fluid-driven soft robot arms.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'softarm_estimator = softarm_ros.estimator_node:main',
            'softarm_inverse = softarm_ros.inverse_node:main',
            'softarm-replay = softarm_ros.replay.cli:main',
            'softarm-calibrate = softarm_ros.calibrate:main',
            'softarm-synth-log = softarm_ros.synthetic:main',
            'softarm-play = softarm_ros.player:main',
            'softarm-demo = softarm_ros.demo:main',
            'softarm-design = softarm_model.cli_design:main',
        ],
    },
)
