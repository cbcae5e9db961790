"""ament_python's build script: the install-space files (data_files) colcon and ``ros2``
look for.  Everything else (metadata, dependencies, entry points) is in pyproject.toml."""
from glob import glob

from setuptools import setup

PACKAGE = 'softarm_ros'

setup(
    # Here, not in pyproject.toml: colcon reads setup()'s arguments back as Python literals,
    # and pyproject's requires-python arrives as a SpecifierSet it cannot parse.
    python_requires='>=3.10',
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/arms', glob('config/arms/*.yaml')),
        ('share/' + PACKAGE + '/config/foxglove', glob('config/foxglove/*.json')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
        ('share/' + PACKAGE + '/rviz', glob('rviz/*.rviz')),
    ],
)
