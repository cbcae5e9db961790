# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Design analysis (Section 5): batch solves, workspaces, load capacity along the reach.
The paper's qualitative findings must come out of the model."""
import json
import subprocess
import sys

import numpy as np
import pytest

import softarm_model as sm
from conftest import ROOT
from softarm_model import analysis as an
from softarm_model.batch import batch_solve

WIDTHS = (20, 30, 40, 50, 60)


@pytest.fixture(scope='module')
def reach():
    return {w: an.reach_capacity(sm.load_arm(f'planar_{w}mm'), 'right') for w in WIDTHS}


def test_batch_equals_single_solves_in_and_out_of_process():
    # On the table (planar: true): free in space this ramp tips the arm out of its plane at
    # 90 kPa, where the warm chunk and a cold solve then rest on two stable states.
    import dataclasses
    arm = dataclasses.replace(sm.load_arm('planar_30mm'), planar_only=True)
    p = np.column_stack([np.zeros(12), np.linspace(0, 100e3, 12)])
    loads = sm.Loads(tip_force=(-0.3, 0, 0))
    one = batch_solve(arm, p, loads, processes=1)
    two = batch_solve(arm, p, loads, processes=2, chunks=3)
    ref = np.array([sm.solve(arm, r, loads).tip_position for r in p])
    assert one.converged.all() and two.converged.all()
    # Warm-started chunks against cold single solves: both tolerance-limited (1e-8 N),
    # measured 4e-9 m; the two process layouts differ by 1e-9 m.
    assert np.allclose(one.tip_positions, ref, atol=1e-7)
    assert np.allclose(two.tip_positions, one.tip_positions, atol=1e-7)
    assert one.plate_poses.shape == (12, 7, 7)


def test_batch_on_a_local_dask_cluster(monkeypatch):
    distributed = pytest.importorskip('distributed')
    from distributed.comm import inproc
    # In-process cluster: keep dask from probing a route to 8.8.8.8 for its own address.
    monkeypatch.setattr(inproc, 'get_ip', lambda *a, **k: '127.0.0.1')
    arm = sm.load_arm('planar_30mm')
    p = np.column_stack([np.zeros(8), np.linspace(0, 80e3, 8)])
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        res = batch_solve(arm, p, backend='dask', client=client, chunks=2)
    ref = batch_solve(arm, p)
    assert np.allclose(res.tip_positions, ref.tip_positions, atol=1e-12)


def test_capacity_grows_with_width_and_every_width_holds_half_a_newton(reach):
    caps = [reach[w].capacity for w in WIDTHS]
    assert all(a < b for a, b in zip(caps, caps[1:])), caps
    assert min(caps) > 0.5


def test_reach_for_a_given_load_narrows_with_width(reach):
    r = {w: reach[w].reach_for(0.5) for w in WIDTHS}
    assert r[20] > r[60]                               # the paper: 0.23 m vs 0.09 m
    assert r[30] > r[40] > r[50] > r[60]


def test_reach_capacity_curve_is_what_the_arm_carries(reach):
    """Independent solves: the far end of the reach is the unloaded shape, each point of the
    curve is an equilibrium at its load, and 5 % beyond the capacity none is found."""
    for w, rc in reach.items():
        arm = sm.load_arm(f'planar_{w}mm')
        p = {'right': arm.law.p_max}
        free = sm.solve(arm, p)
        far = np.argmax(rc.s)
        assert np.linalg.norm(rc.tips[far] - free.tip_position) < 1e-7, w
        sign = float(np.sign(free.tip_position[0]) or 1.0)
        for i in np.linspace(0, len(rc.load) - 1, 4).astype(int):
            st = sm.ramp(arm, p, an.follower_load(rc.load[i], True, sign),
                         protocol='load_at_pressure', n=40)
            assert st.converged, (w, rc.load[i])
            assert np.linalg.norm(st.tip_position - rc.tips[i]) < 1e-6, (w, i)
        beyond = sm.ramp(arm, p, an.follower_load(1.05 * rc.capacity, True, sign),
                         protocol='load_at_pressure', n=40)
        assert not beyond.converged or np.linalg.norm(beyond.tip_position
                                                      - rc.tips[0]) > 0.01, w


def test_tapered_arm_reaches_more_and_holds_more_than_the_constant_arm():
    res = {}
    for name in ('four_segment_40mm', 'four_segment_tapered'):
        arm = sm.load_arm(name)
        ws = an.workspace(arm, n=2000, seed=1)
        p = {c: 100e3 for c in arm.channels if c.endswith('right')}
        cap = an.capacity(arm, p, lambda f: an.follower_load(f, True, 1.0),
                          f_max=5.0).branch_capacity
        res[name] = (ws.region_area, cap)
    assert res['four_segment_tapered'][0] > res['four_segment_40mm'][0]
    assert res['four_segment_tapered'][1] > res['four_segment_40mm'][1]


def test_spatial_workspace_covers_every_direction():
    arm = sm.load_arm('spatial_40mm')
    ws = an.workspace(arm, n=600, seed=2, loads=sm.Loads(gravity=(0, 0, -9.81)))
    ang = np.degrees(np.arctan2(ws.tips[:, 1], ws.tips[:, 0]))
    assert ws.converged.all() and np.histogram(ang, bins=12, range=(-180, 180))[0].min() > 0
    assert ws.region_area > 0.01


def test_unloaded_tip_path_shortens_with_stretch():
    arm = sm.load_arm('planar_30mm')
    path = an.pressure_tip_path(arm, 'right', n=11)
    flat = an.inextensible_tip(path[-1])
    assert np.linalg.norm(path[-1].tip_position) < np.linalg.norm(flat)   # compressive stretch


def test_random_pressures_modes():
    arm = sm.load_arm('four_segment_tapered')
    p = an.random_pressures(arm, 100, seed=0)
    per_seg = p.reshape(100, 4, 2)
    assert np.all((per_seg > 0).sum(axis=2) <= 1) and p.max() <= 100e3
    assert an.random_pressures(arm, 10, mode='all').shape == (10, 8)
    ring = sm.load_arm('spatial_40mm')
    q = an.random_pressures(ring, 200, seed=1)                # auto: adjacent pairs
    assert np.all((q > 0).sum(axis=1) <= 2) and (q > 0).sum(axis=1).mean() > 1.9
    with pytest.raises(sm.InputError):
        an.random_pressures(arm, 10, mode='most')


@pytest.mark.parametrize('cmd', [['workspace', '--n', '300', '--processes', '1'],
                                 ['tip-paths', '--loads', '0.2'],
                                 ['capacity', '--arms', 'planar_30mm', 'planar_60mm'],
                                 ['compare', '--n', '300', '--loads', '0.2',
                                  '--processes', '1']])
def test_design_cli(tmp_path, cmd):
    out = tmp_path / 'out'
    res = subprocess.run([sys.executable, '-m', 'softarm_model.cli.design', '--out',
                          str(out), *cmd], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    data = json.loads((out / f'{cmd[0]}.json').read_text())
    assert data
    assert list(out.glob('*.png'))


def test_batch_on_a_dask_cluster_of_worker_processes():
    """A real LocalCluster: two worker processes on loopback, so the arm, the chunks and the
    results cross process boundaries (serialization is exercised)."""
    import distributed
    arm = sm.load_arm('spatial_40mm')
    p = np.zeros((6, 6))
    p[:, 0] = np.linspace(0, 80e3, 6)
    loads = sm.Loads(gravity=(0, 0, -9.81))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host='127.0.0.1', dashboard_address=None,
                                  worker_dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        assert all(a.startswith('tcp://127.0.0.1') for a in client.scheduler_info()['workers'])
        res = batch_solve(arm, p, loads, backend='dask', client=client, chunks=3)
    ref = batch_solve(arm, p, loads, processes=1, chunks=3)
    # The same chunks, warm-started the same way, in other processes: equal to rounding.
    assert res.converged.all() and np.allclose(res.tip_positions, ref.tip_positions, atol=1e-12)


def test_branch_capacity_of_a_column_is_its_euler_load_and_the_arm_snaps_past_it():
    """The unpressurized planar_30mm under axial compression: the straight branch loses
    its stability at the out-of-plane Euler load pi^2 EI / (4 L^2), EI = 4 k y^2 (four
    actuators at y = +-3.5 mm with the law's compression slope k at zero strain; the
    0.1 % axial shortening at that load neglected).  Expected error: the 1e-5 N bracket,
    that shortening and the grid, below 1 % (measured 0.6 % low); allowed 1 %.  Past it
    the arm snaps sideways to a stable bent state, and the end says so."""
    arm = sm.load_arm('planar_30mm')
    k = float(arm.law.evaluate(np.array([-1e-9]), np.array([0.0])).dforce_dstrain[0])
    ys = [a.y for a in arm.segments[0].actuators]
    ei = k * sum(y * y for y in ys)
    euler = np.pi ** 2 * ei / (4.0 * arm.segments[0].length ** 2)
    cap = an.capacity(arm, [0.0, 0.0], lambda f: sm.Loads(tip_force=(0.0, 0.0, -f)),
                      f_max=0.1, n=10, tol=1e-5)
    assert cap.end == 'bifurcation'
    assert cap.branch_capacity == pytest.approx(euler, rel=0.01)
    assert all(st.stable and abs(st.tip_position[1]) < 1e-9 for st in cap.states)
    assert cap.after.stable and abs(cap.after.tip_position[1]) > 1e-3
