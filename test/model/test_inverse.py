# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Inverse statics (issue 12): targets made by forward solves at random pressures are
recovered; unreachable targets give the closest tip; every answer is re-checked by an
independent forward solve of the returned pressures."""
import dataclasses

import numpy as np
import pytest

import softarm_model as sm

G = (0.0, 0.0, -9.81)
SCENES = {
    'planar': ('planar_30mm', sm.Loads(tip_force=(-0.3, 0.0, 0.0))),
    'spatial': ('spatial_40mm', sm.Loads(gravity=G, tip_force=(0.0, 0.0, -0.1))),
}


def _targets(arm, loads, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        st = sm.solve(arm, rng.uniform(0, arm.law.p_max, len(arm.channels)), loads)
        if st.converged:
            out.append(st.tip_position)
    return out


@pytest.mark.parametrize('scene', sorted(SCENES))
def test_reachable_random_targets_are_recovered(scene):
    """>= 99 % of 100 reachable targets to <= 0.1 mm (measured: 100 %, median 3 and 5
    forward solves, 2.3 and 4.8 ms planar and spatial on this machine).  Each answer is
    re-solved truly cold (no start, no shooting unknowns of the inverse's): where that
    reaches the target the inverse says 'unique', elsewhere 'multiple', and its state is
    stable."""
    name, loads = SCENES[scene]
    arm = sm.load_arm(name)
    hits = 0
    for target in _targets(arm, loads, 100, seed=11):
        r = sm.inverse(arm, target, loads)
        cold = sm.solve(arm, r.pressures, loads)       # independent forward solve
        at = cold.converged and np.linalg.norm(cold.tip_position - target) <= 1e-4
        ok = (r.reachable and r.stable and r.branch == ('unique' if at else 'multiple')
              and (at or np.linalg.norm(r.state.tip_position - target) <= 1e-4)
              and np.all(r.pressures >= 0) and np.all(r.pressures <= arm.law.p_max))
        hits += ok
    assert hits >= 99


@pytest.mark.parametrize('scene', sorted(SCENES))
def test_tracking_a_path_warm(scene):
    name, loads = SCENES[scene]
    arm = sm.load_arm(name)
    st = sm.solve(arm, np.full(len(arm.channels), 30e3), loads)
    r = sm.inverse(arm, st.tip_position, loads)
    for k in range(60):
        d = np.array([0.01 * np.sin(k / 20), 0.0 if arm.planar else 0.01 * np.sin(k / 30),
                      0.005 * (np.cos(k / 25) - 1)])
        r = sm.inverse(arm, st.tip_position + d, loads, start=r)
        assert r.reachable and r.tip_error <= 1e-4 and r.evaluations <= 8


def test_tip_model_starts_each_call_on_its_exact_slope(monkeypatch):
    """The inverse's forward model starts each call at the last answer moved along its
    exact d(unknowns)/d(pressures).  Along small pressure steps its tips and Jacobians
    must equal solve()'s (the statics front end and the sensitivities module, an
    independent path), with fewer integrations than from the last answer itself."""
    from softarm_model import sensitivity
    arm = sm.load_arm('spatial_40mm')
    loads = sm.Loads(gravity=(0.0, 0.0, -9.81), tip_force=(0.0, 0.0, -0.1))
    path = [np.array([40e3 + 300 * k, 20e3 + 150 * k, 0, 0, 10e3, 0]) for k in range(30)]

    def track(predict):
        model = sensitivity.TipModel(arm, loads, steps=sm.DEFAULT_STEPS, tol=sm.DEFAULT_TOL)
        if not predict:
            monkeypatch.setattr(model, '_predicted', lambda p: None)
        count, real = [0], sensitivity._shoot

        def spy(*args, **kw):
            res = real(*args, **kw)
            count[0] += res[2]
            return res
        monkeypatch.setattr(sensitivity, '_shoot', spy)
        out = [model(p) for p in path]
        monkeypatch.setattr(sensitivity, '_shoot', real)
        return out, count[0]
    predicted, n_predicted = track(True)
    plain, n_plain = track(False)
    assert n_predicted < 0.8 * n_plain, (n_predicted, n_plain)    # measured 59 vs 88
    for p, (ok, tip, jac) in zip(path, predicted):
        st = sm.solve(arm, p, loads, sensitivities='pressures')
        assert ok and st.converged
        # Both converged to tol = 1e-8 N: measured 6e-11 m and 8e-10 relative apart.
        assert np.abs(tip - st.tip_position).max() < 5e-9
        assert np.abs(jac - st.tip_jacobian).max() < 1e-7 * np.abs(st.tip_jacobian).max()


def test_an_unreachable_target_gives_the_closest_tip_found():
    """A target 1 m away: no exception, reachable False, and the tip is at least as close
    as the best of 300 independent forward solves at random pressures (+0.1 mm)."""
    name, loads = SCENES['planar']
    arm = sm.load_arm(name)
    target = np.array([1.0, 0.0, 0.2])
    r = sm.inverse(arm, target, loads)
    assert not r.reachable and r.state.converged
    assert r.tip_error == pytest.approx(np.linalg.norm(r.state.tip_position - target),
                                        abs=1e-6)
    brute = min(np.linalg.norm(t - target) for t in _targets(arm, loads, 300, seed=5))
    assert r.tip_error <= brute + 1e-4
    # A reachable in-plane tip moved 30 mm out of the plane: a planar arm (in-plane loads)
    # cannot leave y = 0, so the closest tip is the in-plane one, 30 mm away.
    inplane = sm.solve(arm, [20e3, 60e3], loads).tip_position
    off_plane = sm.inverse(arm, inplane + [0.0, 0.03, 0.0], loads)
    assert not off_plane.reachable and off_plane.tip_error == pytest.approx(0.03, abs=1e-4)


def test_channel_subsets_and_bounds():
    name, loads = SCENES['planar']
    arm = sm.load_arm(name)
    target = sm.solve(arm, [20e3, 60e3], loads).tip_position
    r = sm.inverse(arm, target, loads, channels=['right'], start=[20e3, 0.0])
    assert r.reachable and r.pressures[0] == 20e3 and r.pressures[1] == pytest.approx(
        60e3, rel=1e-3)
    capped = sm.inverse(arm, target, loads, p_bounds=(0.0, 40e3))
    assert np.all(capped.pressures <= 40e3)
    for bad in ([np.nan, 0, 0.1], [0.1, 0.2], 'tip'):
        with pytest.raises(sm.InputError, match='target_tip'):
            sm.inverse(arm, bad, loads)
    with pytest.raises(sm.InputError, match='channels'):
        sm.inverse(arm, target, loads, channels=['middle'])
    with pytest.raises(sm.InputError, match='p_bounds'):
        sm.inverse(arm, target, loads, p_bounds=(50e3, 10e3))


def test_fixed_bend_plane_arms_invert_through_solve():
    """bend_plane: fixed: the inverse runs through solve() and its fixed-plane
    sensitivities (which check the tip twist), with the same answer quality.  (One
    channel: with several, most pressures leave a tip torque the fixed plane cannot
    carry, and those solves fail by design.)"""
    name, loads = SCENES['spatial']
    arm = dataclasses.replace(sm.load_arm(name), bend_plane='fixed')
    target = sm.solve(arm, [50e3, 0, 0, 0, 0, 0], loads).tip_position
    r = sm.inverse(arm, target, loads, channels=['a1'], start=np.zeros(6), max_starts=2)
    assert r.reachable and np.linalg.norm(r.state.tip_position - target) <= 1e-4
    assert r.state.bend_plane == 'fixed'


def test_softarm_design_inverse_writes_pressures_for_a_csv_of_targets(tmp_path):
    import csv
    import subprocess
    import sys

    from conftest import ROOT
    arm = sm.load_arm('planar_30mm')
    tips = [sm.solve(arm, [20e3, p]).tip_position for p in (40e3, 50e3, 60e3)]
    path = tmp_path / 'targets.csv'
    path.write_text('x_m,y_m,z_m\n' + ''.join(f'{t[0]},{t[1]},{t[2]}\n' for t in tips)
                    + '2.0,0.0,0.0\n')

    def run(*args, force=()):
        return subprocess.run([sys.executable, '-m', 'softarm_model.cli.design', '--out',
                               str(tmp_path / 'out'), *force, 'inverse', '--arm', 'planar_30mm',
                               *map(str, args)], cwd=ROOT, capture_output=True, text=True,
                              timeout=300)
    res = run('--targets', path)
    assert res.returncode == 0, res.stderr
    rows = list(csv.DictReader(open(tmp_path / 'out' / 'inverse.csv')))
    assert [int(r['reachable']) for r in rows] == [1, 1, 1, 0]
    for r, t in zip(rows[:3], tips):
        p = [float(r['p_left_pa']), float(r['p_right_pa'])]
        assert np.linalg.norm(sm.solve(arm, p).tip_position - t) <= 1e-4
    (tmp_path / 'bad.csv').write_text('x,y\n1,2\n')
    again = run('--targets', path)
    assert again.returncode == 2 and 'exists; give --force' in again.stderr
    bad = run('--targets', tmp_path / 'bad.csv', force=['--force'])
    assert bad.returncode == 2 and bad.stderr.count('\n') == 1 and 'x,y,z' in bad.stderr
    # A failed run, even with --force, leaves the earlier folder whole and nothing else.
    assert not any(p.name.startswith('.out.') for p in tmp_path.iterdir())
    assert len(list(csv.DictReader(open(tmp_path / 'out' / 'inverse.csv')))) == 4


@pytest.mark.parametrize('text, match', [
    ('x,y,z\n0.1,0,0.2\n1_0,0,0\n', 'line 3'),                # Python's float takes 1_0
    ('x,y,z\n0.1,0,0.2\n0.1,0,0.2\n0.1,0,0.2\n1e300,0,0\n', 'line 5'),
    ('x,y,z\n0.1,0,nan\n', 'line 2'),
    ('x,y,z\n0.1,0\n', 'line 2'),
    ('x,y,z\n0.1,0,0.2,4\n', 'line 2'),
    ('0.1,0,0.2\n0.2,0,0.2\n', 'line 1 must be the header'),   # was taken as data
    ('x,y,zz\n0.1,0,0.2\n', 'line 1 must be the header'),      # a typo: was dropped
    ('x,y,z\n', 'no target rows'),
])
def test_the_targets_csv_names_the_bad_line_and_drops_no_row(tmp_path, text, match):
    from softarm_model.cli.design import _targets
    path = tmp_path / 't.csv'
    path.write_text(text)
    with pytest.raises(sm.InputError, match=match):
        _targets(path)


def test_the_targets_csv_takes_excels_utf8_byte_order_mark(tmp_path):
    from softarm_model.cli.design import _targets
    path = tmp_path / 't.csv'
    path.write_bytes('\ufeffx,y,z\r\n0.1,0,0.2\r\n\r\n-0.05,0.01,0.15\r\n'.encode())
    np.testing.assert_array_equal(_targets(path), [[0.1, 0, 0.2], [-0.05, 0.01, 0.15]])
    path.write_bytes('\ufeffx_m,y_m,z_m\n0.1,0,0.2\n'.encode())
    np.testing.assert_array_equal(_targets(path), [[0.1, 0, 0.2]])


def test_redundant_channels_give_the_least_pressure_that_reaches_the_target():
    """planar_two_segment has four channels for a 2-D target: a 2-D set of pressures puts
    the tip there.  The inverse returns the least (|p| smallest).  Brute force, sharing no
    inverse code: a 21 x 21 grid of the two left channels (0-40 kPa), the two right ones
    solved for the target by Newton on forward solves with forward differences; the
    grid's best is within its spacing (2 kPa) of the continuous optimum, so the inverse's
    |p| must be no larger than the grid's and its pressures within 2.5 kPa of them."""
    arm = sm.load_arm('planar_two_segment')
    target = sm.solve(arm, [20e3, 60e3, 10e3, 30e3]).tip_position

    def complete(bl, tl, y):
        prev = None
        for _ in range(30):
            st = sm.solve(arm, [bl, y[0], tl, y[1]], start=prev, tol=1e-12)
            if not st.converged:
                return None
            prev = st
            r = (st.tip_position - target)[[0, 2]]
            if np.linalg.norm(r) < 1e-7:
                return np.array([bl, y[0], tl, y[1]])
            jac = np.zeros((2, 2))
            for k in range(2):
                d = np.eye(2)[k] * 50.0
                a = sm.solve(arm, [bl, y[0] + d[0], tl, y[1] + d[1]], start=st, tol=1e-12)
                jac[:, k] = (a.tip_position - st.tip_position)[[0, 2]] / 50.0
            step = np.linalg.solve(jac, -r)
            y = np.clip(y + step * min(1.0, 20e3 / np.abs(step).max()), 0.0, 99e3)
        return None
    brute = None
    for bl in np.linspace(0, 40e3, 21):
        for tl in np.linspace(0, 40e3, 21):
            p = complete(bl, tl, np.array([60e3, 30e3]))
            if p is not None and (brute is None or p @ p < brute @ brute):
                brute = p
    r = sm.inverse(arm, target)
    assert r.reachable and np.linalg.norm(r.state.tip_position - target) <= 1e-5
    assert np.linalg.norm(r.pressures) <= np.linalg.norm(brute) + 1.0      # Pa
    assert np.abs(r.pressures - brute).max() <= 2.5e3, (r.pressures, brute)
    # Tracking: the nearest the start's pressures, not the least.
    start = sm.inverse(arm, target, start=[30e3, 50e3, 20e3, 40e3])
    assert start.reachable and np.linalg.norm(start.pressures - [30e3, 50e3, 20e3, 40e3]) \
        < np.linalg.norm(r.pressures - [30e3, 50e3, 20e3, 40e3])


_ARM = sm.load_arm('planar_30mm')
_T = [0.0, 0.0, 0.2]


@pytest.mark.parametrize('call, message', [
    (lambda: sm.inverse('x', _T), 'arm must be an Arm, got str'),
    (lambda: sm.inverse(_ARM, [0, 0.2]),
     'target_tip must be 3 finite coordinates [m], got [0, 0.2]'),
    (lambda: sm.inverse(_ARM, [0, 0, float('nan')]),
     'target_tip must be 3 finite coordinates [m], got [0, 0, nan]'),
    (lambda: sm.inverse(_ARM, [0, 0, 1e6]), 'target_tip [0.0, 0.0, 1000000.0] m lies more than '
     '235 m from the base (1000 arm lengths; the arm is 0.235 m long)'),
    (lambda: sm.inverse(_ARM, _T, tol=0), 'tol must be a number in [1e-12, 1], got 0'),
    (lambda: sm.inverse(_ARM, _T, tol=2.0), 'tol must be a number in [1e-12, 1], got 2.0'),
    (lambda: sm.inverse(_ARM, _T, max_starts=0),
     'max_starts must be an integer in [1, 100], got 0'),
    (lambda: sm.inverse(_ARM, _T, max_starts=2.0),
     'max_starts must be an integer in [1, 100], got 2.0'),
    (lambda: sm.inverse(_ARM, _T, seed=-1), 'seed must be an integer in [0, 9.22337e+18], got -1'),
    (lambda: sm.inverse(_ARM, _T, steps=0), 'steps must be an integer in [1, 2000], got 0'),
    (lambda: sm.inverse(_ARM, _T, solve_tol=1.0),
     'solve_tol must be a number in [1e-14, 0.0001], got 1.0'),
    (lambda: sm.inverse(_ARM, _T, loads=3), 'loads must be a softarm_model.Loads, got int'),
    (lambda: sm.inverse(_ARM, _T, channels='left'),
     "channels must be a list of names of ['left', 'right']; got 'left'"),
    (lambda: sm.inverse(_ARM, _T, channels=['up']),
     "channels must be distinct names of ['left', 'right']; got ['up']"),
    (lambda: sm.inverse(_ARM, _T, channels=['left', 'left']),
     "channels must be distinct names of ['left', 'right']; got ['left', 'left']"),
    (lambda: sm.inverse(_ARM, _T, channels=[]),
     "channels must be distinct names of ['left', 'right']; got []"),
    (lambda: sm.inverse(_ARM, _T, start=[1e6, 0]),
     'start pressures must be 2 values in [0, p_max = 100000] Pa, got [1000000.0, 0.0]'),
    (lambda: sm.inverse(_ARM, _T, p_bounds=(10, 5)),
     'p_bounds must satisfy 0 <= low < high (finite, Pa); got (10, 5)'),
    (lambda: sm.inverse(_ARM, _T, p_bounds=(-1, 5)),
     'p_bounds must satisfy 0 <= low < high (finite, Pa); got (-1, 5)'),
    (lambda: sm.inverse(_ARM, _T, p_bounds=([0, 0, 0], 5)),
     "p_bounds must be (low, high) in Pa, each one number or one per channel ['left', "
     "'right']; got ([0, 0, 0], 5)"),
    (lambda: sm.inverse(_ARM, _T, p_bounds=(0, 1e9)),
     "p_bounds high [1000000000.0, 1000000000.0] Pa exceeds the law's p_max = 100000 Pa "
     "(its characterized range)"),
])
def test_bad_arguments_are_named_with_their_allowed_range(call, message):
    """Every argument check of sm.inverse says which argument, its allowed range or
    values and the unit, verbatim (mutation testing: moved bounds and changed messages
    went unnoticed)."""
    with pytest.raises(sm.InputError) as err:
        call()
    assert str(err.value) == message
