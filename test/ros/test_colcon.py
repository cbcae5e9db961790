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
    skip = shutil.ignore_patterns('.venv', '.git', 'build', 'install', 'log', '*.egg-info',
                                  'out', '.pytest_cache', '.hypothesis', '.mypy_cache')

    def ignore(folder, names):
        # The kernels' numba cache travels, as in a lab's clone after `make setup` (its
        # files are valid for the installed kernels: the same sources); no other cache.
        keep = Path(folder).name == '_kernels'
        return set(skip(folder, names)) | {n for n in names if n == '__pycache__' and not keep}
    shutil.copytree(ROOT, src, ignore=ignore)
    ws = tmp_path / 'ws'
    res = subprocess.run([str(COLCON), 'build', '--event-handlers', 'console_direct+'],
                         cwd=ws, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stdout + res.stderr
    # The install step prepared the kernels in the install space (copied, nothing to
    # compile: well under the minutes a compile takes).
    ready = [ln for ln in res.stdout.splitlines() if 'softarm: kernels ready in' in ln]
    assert ready and float(ready[0].split(' in ')[1].split()[0]) < 60.0, res.stdout[-2000:]
    assert str(ws / 'install' / 'softarm_ros') in ready[0]     # the installed package's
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
    code = ('import time; t0 = time.perf_counter(); '
            'import softarm_model as sm, softarm_ros; print(sm.__file__); '
            'print(sm.bundled_arm_path("spatial_40mm")); '
            'arm = sm.load_arm("spatial_40mm"); '
            'st = sm.solve(arm, {"a1": 60e3}, sm.Loads(gravity=(0, 0, -9.81), '
            'tip_force=(0, 0, -0.29)), sensitivities=True); '
            'print(st.converged, time.perf_counter() - t0)')
    env = dict(os.environ, PYTHONPATH=str(site))
    out = subprocess.run([sys.executable, '-c', code], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert str(site) in out.stdout.splitlines()[0]
    # A fresh process on the install space: import to a loaded 3-D estimate with its
    # sensitivities in seconds (measured ~1-2 s; a compile would take minutes).
    ok, seconds = out.stdout.splitlines()[2].split()
    assert ok == 'True' and float(seconds) < 10.0, out.stdout
    assert list((site / 'softarm_model' / '_kernels' / '__pycache__').glob('*.nbi'))
