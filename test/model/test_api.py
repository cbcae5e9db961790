# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The public API: isolation from ROS, input errors, symmetry, and the pure-Python path."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import softarm_model as sm
from conftest import ROOT

ARM = sm.load_arm('planar_30mm')
SPATIAL = sm.load_arm('spatial_40mm')
FAST = settings(max_examples=40, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])


def test_importing_the_model_loads_no_ros():
    code = ('import sys, softarm_model as sm; sm.solve(sm.load_arm("planar_30mm"), [0, 5e4]);'
            'bad = [m for m in sys.modules if m.split(".")[0] in '
            '("rclpy", "rosbags", "mcap", "mcap_ros2", "matplotlib")]; print(bad)')
    out = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == '[]'


def test_pure_python_path_gives_the_same_answers():
    code = ('import json, softarm_model as sm;'
            'a = sm.load_arm("planar_30mm");'
            's = sm.solve(a, {"right": 8e4}, sm.Loads(tip_force=(-0.67, 0, 0)), steps=6);'
            'print(json.dumps([sm._kernels.jit.JIT_ENABLED, s.tip_position.tolist()]))')
    env = dict(os.environ, SOFTARM_NO_JIT='1')
    out = subprocess.run([sys.executable, '-c', 'import softarm_model._kernels.jit;' + code],
                         cwd=ROOT, capture_output=True, text=True, env=env, check=True)
    jit, tip = json.loads(out.stdout)
    assert jit is False
    ref = sm.solve(ARM, {'right': 8e4}, sm.Loads(tip_force=(-0.67, 0, 0)), steps=6)
    assert np.allclose(tip, ref.tip_position, atol=1e-12)


_LEAK_PROBE = r"""
import json, softarm_model as sm
from numba.core.runtime import rtsys
G = (0.0, 0.0, -9.81)
planar, two, spatial = (sm.load_arm(n) for n in ('planar_30mm', 'planar_two_segment',
                                                  'spatial_40mm'))
tip = sm.Loads(tip_force=(-0.67, 0, 0))
cable = sm.Loads(cables=(sm.Cable(0.67, (-0.30, 0.0, 0.235)),))
out_of_plane = sm.Loads(tip_force=(-0.2, 0.3, 0), gravity=G)
def paths():
    s = sm.solve(planar, {'right': 8e4}, tip)                       # cold: direct step
    sm.solve(planar, {'right': 8.1e4}, tip, start=s)                # warm, predictor
    sm.solve(planar, {'right': 8e4}, cable, sensitivities=True)     # planar tangents
    sm.solve(two, [8e4, 0, 8e4, 0], tip)
    sm.solve(planar, {'right': 5e4}, out_of_plane)                  # 3-D, continuation
    sm.solve(planar, {'right': 8e4}, sm.Loads(tip_force=(0, 0, -40.0)))   # fails
    sm.solve(planar, {'right': 8e4})                                # closed form
    sm.solve(spatial, {'a1': 6e4, 'a5': 3e4}, sm.Loads(tip_force=(0, 0, -0.29), gravity=G),
             sensitivities=True)                                    # free plane
    sm.solve(spatial, {'a1': 6e4, 'a5': 3e4}, sm.Loads(tip_force=(0, 0, -0.29)),
             bend_plane='fixed', sensitivities=True)                # fixed plane
paths()                                 # compiled and warmed
before = rtsys.get_allocation_stats()
for _ in range(3):
    paths()
after = rtsys.get_allocation_stats()
print(json.dumps([before.alloc, after.alloc - before.alloc, after.free - before.free,
                  after.mi_alloc - before.mi_alloc, after.mi_free - before.mi_free]))
"""


def test_kernels_free_every_array_they_create():
    """The kernels that run without numba's reference counting (``_kernels.jit.njit``) must not
    hold an array a callee created: each solve path, run three times, frees what it
    allocates (numba's allocation counters, on in the subprocess)."""
    env = dict(os.environ, NUMBA_NRT_STATS='1')
    out = subprocess.run([sys.executable, '-c', _LEAK_PROBE], cwd=ROOT, capture_output=True,
                         text=True, env=env, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    warm_up, alloc, free, mi_alloc, mi_free = json.loads(out.stdout.strip().splitlines()[-1])
    assert warm_up > 0 and alloc > 100          # the counters are on and count something
    assert (alloc, mi_alloc) == (free, mi_free)


@pytest.mark.parametrize('pressures,pattern', [
    ({'middle': 1.0}, r"unknown channel\(s\) \['middle'\].*\['left', 'right'\]"),
    ([1.0], r'expected 2 pressures'),
    ([1.0, math.nan], r'finite'),
    ([1.0, math.inf], r'finite'),
    ([-1.0, 0.0], r'>= 0 Pa'),
    ('abc', r'numbers in Pa'),
])
def test_bad_pressures_raise_input_error(pressures, pattern):
    with pytest.raises(sm.InputError, match=pattern):
        sm.solve(ARM, pressures)


def test_bad_loads_and_options_raise_input_error():
    with pytest.raises(sm.InputError, match='tip_force must be finite'):
        sm.Loads(tip_force=(math.nan, 0, 0))
    with pytest.raises(sm.InputError, match='3 numbers'):
        sm.Loads(gravity=(0, 0))
    with pytest.raises(sm.InputError, match='tension'):
        sm.Cable(-1.0, (0, 0, 0))
    with pytest.raises(sm.InputError, match='out of range'):
        sm.solve(ARM, [0, 0], sm.Loads(point_forces=(sm.PointForce(99, (1, 0, 0)),)))
    with pytest.raises(sm.InputError, match='method'):
        sm.solve(ARM, [0, 0], method='magic')
    with pytest.raises(sm.InputError, match='steps'):
        sm.solve(ARM, [0, 0], steps=0)
    with pytest.raises(sm.InputError, match='needs an unloaded arm'):
        sm.solve(ARM, [0, 0], sm.Loads(tip_force=(1, 0, 0)), method='closed_form')
    assert issubclass(sm.InputError, ValueError)


def test_pressure_above_p_max_is_flagged_not_rejected():
    st = sm.solve(ARM, {'right': 110e3})
    assert st.converged and not st.validity.in_domain
    assert any('p_max' in w for w in st.warnings)


def test_impossible_load_fails_typed_without_raising():
    st = sm.solve(ARM, {'right': 100e3}, sm.Loads(tip_force=(-30.0, 0, 0)))
    assert not st.converged and st.failure
    assert not bool(st)
    assert np.all(np.isnan(st.backbone))


@FAST
@given(pl=st.floats(0, 100e3), pr=st.floats(0, 100e3), fx=st.floats(-0.8, 0.8),
       fz=st.floats(-0.5, 0.5), my=st.floats(-0.03, 0.03))
def test_mirrored_inputs_give_a_mirrored_shape(pl, pr, fx, fz, my):
    a = sm.solve(ARM, {'left': pl, 'right': pr},
                 sm.Loads(tip_force=(fx, 0, fz), tip_moment=(0, my, 0)))
    b = sm.solve(ARM, {'left': pr, 'right': pl},
                 sm.Loads(tip_force=(-fx, 0, fz), tip_moment=(0, -my, 0)))
    assert a.converged == b.converged
    if a.converged:
        assert np.allclose(a.backbone * [-1, 1, 1], b.backbone, atol=1e-8)


@FAST
@given(p=st.lists(st.floats(0, 60e3), min_size=6, max_size=6), fz=st.floats(-0.3, 0.0),
       k=st.integers(0, 5))
def test_spatial_rotational_symmetry(p, fz, k):
    # Rotating the pressures by k actuators rotates the shape by k * 60 deg about z.  Kept
    # to moderate pressures: near 100 kPa with a tip load the curled arm is close to a fold
    # with several equilibria, where branch choice (not symmetry) decides the answer.
    # The load is followed from the unloaded shape (a cold solve's Newton may land on either
    # of two equilibria where there are two, e.g. three actuators at 17/49/49 kPa under
    # 0.25 N: that choice is not rotation-covariant; the followed path is).
    loads = sm.Loads(tip_force=(0, 0, fz), gravity=(0, 0, -9.81))
    a = sm.ramp(SPATIAL, p, loads, protocol='load_at_pressure', n=8)
    b = sm.ramp(SPATIAL, p[-k:] + p[:-k] if k else p, loads, protocol='load_at_pressure', n=8)
    assert a.converged == b.converged
    if a.converged:
        c, s = math.cos(k * math.pi / 3), math.sin(k * math.pi / 3)
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        # The ring and its grid are exactly rotation-covariant; the Newton/Broyden path is
        # not (finite-difference steps along the base axes), so both answers are
        # tolerance-limited (1e-8 N): measured <= 6e-10 m, cold solves 3e-13 m.
        assert np.allclose(a.tip_position @ rot.T, b.tip_position, atol=3e-8)


@FAST
@given(values=st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                                 st.integers(-10, 10), st.text(max_size=3), st.none()),
                       min_size=0, max_size=4))
def test_any_pressure_input_is_solved_or_rejected_with_input_error(values):
    try:
        st_ = sm.solve(ARM, values)
    except sm.InputError:
        return
    assert st_.converged or st_.failure
    if st_.converged:
        assert np.all(np.isfinite(st_.backbone))


def test_readme_example_runs():
    arm = sm.load_arm(ROOT / 'config' / 'arms' / 'planar_30mm.yaml')
    assert arm.channels == ('left', 'right')
    state = sm.solve(arm, {'right': 80e3, 'left': 0.0},
                     sm.Loads(tip_force=(-0.67, 0.0, 0.0), gravity=(0.0, 0.0, -9.81)))
    assert state.tip_position.shape == (3,) and state.plate_positions.shape == (7, 3)
    assert state.plate_poses.shape == (7, 7) and state.converged


def test_plain_install_without_extras_gives_a_working_model(tmp_path):
    """`pip install .` (no extras): the installed package solves with numpy/scipy only."""
    target = tmp_path / 'site'
    subprocess.run([sys.executable, '-m', 'pip', 'install', '--quiet', '--no-deps',
                    '--no-build-isolation', '--target', str(target), str(ROOT)], check=True,
                    capture_output=True, timeout=300)
    code = ('import sys; sys.modules["numba"] = None; sys.path.insert(0, sys.argv[1]);'
            'import softarm_model as sm; assert sm.__file__.startswith(sys.argv[1]);'
            'assert not sm._kernels.jit.JIT_ENABLED;'
            's = sm.solve(sm.load_arm("planar_30mm"), {"right": 5e4},'
            '             sm.Loads(tip_force=(-0.2, 0, 0)), steps=6);'
            'print(s.converged, [m for m, v in sys.modules.items() if v is not None and'
            '      m.split(".")[0] in ("numba", "rclpy", "rosbags", "mcap")])')
    out = subprocess.run([sys.executable, '-c', code, str(target)], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[0] == 'True' and out.stdout.strip().endswith('[]')


@pytest.mark.parametrize('jit', ['1', '0'])
def test_custom_law_runs_in_the_solver_and_matches_the_builtin_twin(jit):
    """Every kernel path (closed form, shooting, the free plane) re-bound to a user law, with
    numba and without: the registry leaves no kernel on the built-in law."""
    code = '''
import dataclasses, json, softarm_model as sm
def kern(c, e, p):
    return c[0] * (e - c[1] * p), c[0], -c[0] * c[1], 6
out = []
for name, p, loads in (("planar_30mm", {"right": 5e4}, sm.Loads(tip_force=(-0.3, 0, 0))),
                       ("planar_30mm", {"right": 5e4}, None),
                       ("spatial_40mm", {"a1": 5e4}, sm.Loads(tip_force=(0, 0.05, 0)))):
    arm = sm.load_arm(name)
    custom = dataclasses.replace(arm, law=sm.CustomLaw(kern, [400.0, -2e-6]))
    twin = dataclasses.replace(arm, law=sm.LinearElasticLaw(400.0, -2e-6))
    a = sm.solve(custom, p, loads, steps=6)
    b = sm.solve(twin, p, loads, steps=6)
    out.append([a.converged, a.method, b.method, a.tip_position.tolist(),
                b.tip_position.tolist()])
print(json.dumps(out))
'''
    env = dict(os.environ, SOFTARM_NO_JIT='0' if jit == '1' else '1')
    out = subprocess.run([sys.executable, '-c', code], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    for ok, ma, mb, a, b in json.loads(out.stdout):
        # Same source, same arithmetic: equal to rounding (measured 0).
        assert ok and ma == mb and np.allclose(a, b, atol=1e-12)


ARRAY_FIELDS = ('backbone', 'rotations', 'stretch', 's_curvature', 'internal_moment',
                'axial_force', 'bend_angle', 'strains', 'forces', 'regions', 'curvature')


def test_state_arrays_made_on_access_survive_later_solves_copies_and_replace():
    """A state makes its per-node arrays on first access, from its own output buffers: later
    solves must not touch them, and pickles (``solve_batch`` workers), copies and
    ``replace`` must carry them, whether made yet or not."""
    import copy
    import dataclasses
    import pickle
    loads = sm.Loads(tip_force=(-0.3, 0.0, 0.0))
    for arm, p, other in ((ARM, [20e3, 60e3], [70e3, 0.0]),
                          (SPATIAL, [60e3, 0, 0, 0, 30e3, 0], [0, 50e3, 0, 0, 0, 10e3])):
        eager = sm.solve(arm, p, loads)
        want = {name: getattr(eager, name).copy() for name in ARRAY_FIELDS}
        lazy = [sm.solve(arm, p, loads) for _ in range(5)]
        sm.solve(arm, other, loads)             # another answer, before any array is read
        made = lazy[4]
        made.backbone                           # noqa: B018 - one made, the others not yet
        copies = [pickle.loads(pickle.dumps(lazy[0])), copy.deepcopy(lazy[1]),
                  dataclasses.replace(lazy[2], warnings=('edited',)),
                  lazy[3]._replace(warnings=('edited',)), made._replace(branch='unique'),
                  lazy[3]]
        for state in copies:
            for name in ARRAY_FIELDS:
                np.testing.assert_array_equal(getattr(state, name), want[name], err_msg=name)
        assert copies[2].warnings == copies[3].warnings == ('edited',)
        assert copies[4].branch == 'unique' and not np.shares_memory(eager.backbone,
                                                                       copies[4].backbone)
    with pytest.raises(AttributeError, match="no attribute 'backbones'"):
        eager.backbones                         # noqa: B018
