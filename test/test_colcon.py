# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The lab-machine path: colcon builds the package (ament_python) into an install space."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

COLCON = Path(sys.executable).parent / 'colcon'


@pytest.mark.skipif(not COLCON.exists(), reason='colcon-common-extensions not installed')
def test_colcon_build_installs_marker_model_and_executables(tmp_path, monkeypatch):
    src = tmp_path / 'ws' / 'src' / 'softarm_ros'
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        '.venv', '.git', 'build', 'install', 'log', '__pycache__', '*.egg-info', 'out',
        '.pytest_cache', '.hypothesis'))
    ws = tmp_path / 'ws'
    res = subprocess.run([str(COLCON), 'build', '--event-handlers', 'console_direct-'],
                         cwd=ws, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    inst = ws / 'install' / 'softarm_ros'
    assert (inst / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'softarm_ros').is_file()
    assert (inst / 'share' / 'softarm_ros' / 'package.xml').is_file()
    assert (inst / 'share' / 'softarm_ros' / 'config' / 'arms' / 'planar_30mm.yaml').is_file()
    exe = inst / 'lib' / 'softarm_ros' / 'softarm_estimator'
    assert exe.is_file() and os.access(exe, os.X_OK)      # where `ros2 run` looks
    # The installed launch file runs (against stand-ins of launch and launch_ros, which
    # are not installable here), and every file it names exists in the install space.
    from test_launch import launch_file
    share = inst / 'share' / 'softarm_ros'
    declared, build = launch_file(monkeypatch, share)
    nodes = build(dict(declared, rviz='true', with_inverse='true'))
    files = [nodes[0].kwargs['parameters'][0],
             next(n for n in nodes if n.kwargs['executable'] == 'rviz2').kwargs['arguments'][1]]
    assert files == [f'{share}/config/softarm_estimator.yaml', f'{share}/rviz/softarm.rviz']
    assert all(Path(f).is_file() for f in files), files
    for n in nodes:
        if n.kwargs['package'] == 'softarm_ros':
            assert (inst / 'lib' / 'softarm_ros' / n.kwargs['executable']).is_file()
    import yaml
    rviz = yaml.safe_load((inst / 'share' / 'softarm_ros' / 'rviz' / 'softarm.rviz').read_text())
    topics = {d['Topic']['Value'] for d in rviz['Visualization Manager']['Displays']
              if 'Topic' in d}
    assert topics == {'markers', 'backbone', 'plate_poses', 'tip'}   # the node's outputs
    site = next(inst.glob('lib/python3*/site-packages'))
    code = ('import softarm_model as sm, softarm_ros; print(sm.__file__); '
            'print(sm.bundled_arm_path("spatial_40mm"))')
    env = dict(os.environ, PYTHONPATH=str(site))
    out = subprocess.run([sys.executable, '-c', code], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert str(site) in out.stdout.splitlines()[0]
