# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Property-based fuzzing of every public input (issue 10).

Each property: the result is a typed error (``sm.SoftarmError``) or a valid object; a
converged state holds no NaN, has a residual within its tolerance, applies every given
channel, and balances every given load.  The load balance is checked independently of the
solver: the moment of all loads about the base, summed on the solved shape, must equal the
state's base moment (Eqs. 11-12 at s = 0).
"""
import math

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import softarm_model as sm

FUZZ = settings(max_examples=150, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
SOLVES = settings(max_examples=300, deadline=None, derandomize=True,
                  suppress_health_check=[HealthCheck.too_slow])

ARMS = {n: sm.load_arm(n) for n in ('planar_30mm', 'spatial_40mm', 'planar_two_segment')}

junk = st.one_of(st.none(), st.booleans(), st.text(max_size=4), st.integers(-5, 5),
                 st.floats(allow_nan=True, allow_infinity=True),
                 st.lists(st.integers(-2, 2), max_size=4), st.dictionaries(
                     st.text(max_size=3), st.integers(), max_size=2))
number = st.one_of(st.floats(-1.0, 1.0), st.integers(-3, 3), junk)
vec = st.one_of(st.lists(number, min_size=0, max_size=4), junk)


def _maybe(strategy, valid):
    return st.one_of(valid, valid, strategy)


# ---------------------------------------------------------------------- arm files

segment = st.fixed_dictionaries({
    'length': _maybe(junk, st.floats(0.05, 0.3)),
}, optional={
    'mass': _maybe(junk, st.floats(0, 0.1)),
    'plates': _maybe(junk, st.one_of(st.integers(-1, 12), st.lists(st.floats(0, 0.3),
                                                                    max_size=5))),
    'plate_mass': _maybe(junk, st.floats(0, 0.01)),
    'pair': _maybe(junk, st.fixed_dictionaries(
        {'width': _maybe(junk, st.floats(0.01, 0.06))},
        optional={'y': _maybe(junk, st.lists(st.floats(-0.01, 0.01), max_size=3)),
                  'channels': _maybe(junk, st.lists(st.sampled_from(['l', 'r', 'x']),
                                                    min_size=1, max_size=3))})),
    'ring': _maybe(junk, st.fixed_dictionaries(
        {'radius': _maybe(junk, st.floats(0.005, 0.05))},
        optional={'count': _maybe(junk, st.integers(1, 8)),
                  'start_deg': _maybe(junk, st.floats(-90, 90))})),
    'extra': junk,
})
arm_mapping = st.fixed_dictionaries({'name': _maybe(junk, st.just('fuzz')),
                                     'segments': _maybe(junk, st.lists(segment, min_size=1,
                                                                       max_size=2))},
                                    optional={'planar': _maybe(junk, st.sampled_from(
                                        [True, False, 'auto'])),
                                        'bend_plane': _maybe(junk, st.sampled_from(
                                            ['free', 'fixed'])),
                                        'channels': _maybe(junk, st.lists(st.sampled_from(
                                            ['l', 'r', 'a1', 'a2']), max_size=3)),
                                        'actuator_law': _maybe(junk, st.just(
                                            {'type': 'mckibben'}))})


@FUZZ
@given(data=arm_mapping)
def test_arm_mappings_give_an_arm_or_a_config_error(data):
    try:
        arm = sm.arm_from_mapping(data)
    except sm.ConfigError:
        return
    assert isinstance(arm, sm.Arm) and arm.channels
    used = {a.channel for s in arm.segments for a in s.actuators}
    assert set(arm.channels) == used and len(set(arm.channels)) == len(arm.channels)
    assert all(math.isfinite(p) for s in arm.segments for p in s.plates)


# ---------------------------------------------------------------------- scenes and loads

scene_mapping = st.dictionaries(
    st.sampled_from(['tip_force', 'tip_moment', 'gravity', 'cables', 'point_forces',
                     'friction', 'tip_force_local', 'wind']),
    st.one_of(vec, st.lists(st.fixed_dictionaries({'tension': number, 'anchor': vec}),
                            max_size=2),
              st.lists(st.fixed_dictionaries({'plate': number, 'force': vec}), max_size=2),
              st.fixed_dictionaries({'mu': number, 'direction': vec})),
    max_size=4)


@FUZZ
@given(data=st.one_of(scene_mapping, junk))
def test_scene_mappings_give_loads_or_a_config_error(data):
    try:
        loads = sm.loads_from_mapping(data)
    except sm.ConfigError:
        return
    assert isinstance(loads, sm.Loads)
    for v in (loads.tip_force, loads.tip_moment, loads.tip_force_local):
        assert len(v) == 3 and all(math.isfinite(x) for x in v)


@FUZZ
@given(tip=vec, grav=st.one_of(st.none(), vec), tension=number, anchor=vec, plate=number)
def test_load_objects_are_valid_or_an_input_error(tip, grav, tension, anchor, plate):
    try:
        loads = sm.Loads(tip_force=tip, gravity=grav, cables=(sm.Cable(tension, anchor),),
                         point_forces=(sm.PointForce(plate, (0.0, 0.0, 0.1)),))
    except sm.InputError:
        return
    assert isinstance(loads.point_forces[0].plate, int)
    assert all(isinstance(x, float) for x in loads.tip_force + loads.cables[0].anchor)


# ------------------------------------------------------------- solves and their answers

def _base_moment_of_loads(arm, st_, loads):
    """Moment [N m] about the base of every load on the solved shape (independent sum)."""
    pos, rot, tip = st_.backbone, st_.rotations, st_.backbone[-1]
    g = np.zeros(3) if loads.gravity is None else np.asarray(loads.gravity)
    m = np.cross(tip, loads.tip_force) + loads.tip_moment + rot[-1] @ loads.tip_moment_local
    m += np.cross(tip, rot[-1] @ loads.tip_force_local)
    for c in loads.cables:
        d = np.asarray(c.anchor) - tip
        m += np.cross(tip, c.tension * d / np.linalg.norm(d))
    plates = st_.plate_positions
    for p in loads.point_forces:
        m += np.cross(plates[p.plate], p.force)
    plate_mass, i = np.zeros(len(plates)), 0          # a joint plate carries both masses
    for seg in arm.segments:
        plate_mass[i:i + len(seg.plate_masses)] += seg.plate_masses
        i += len(seg.plate_masses) - 1
    m += np.cross(plates, plate_mass[:, None] * g).sum(axis=0)
    # Distributed mass, uniform in s: Simpson's rule per step, the midpoint from the cubic
    # Hermite curve through the nodes and their tangents lam e_z (O(h^4) in all).
    ends = np.cumsum([seg.length for seg in arm.segments])
    k = np.minimum(np.searchsorted(ends, st_.s[:-1] + 1e-12, side='right'),
                   len(arm.segments) - 1)
    density = np.array([seg.mass / seg.length for seg in arm.segments])[k]
    h = np.diff(st_.s)
    lam0, lam1 = st_.stretch[:-1], st_.stretch[1:].copy()
    joint = np.isin(np.arange(1, len(st_.s)), st_.segment_nodes)
    lam1[joint] = lam0[joint]        # the stretch jumps at a joint: keep the step's own
    m0 = (lam0 * h)[:, None] * rot[:-1, :, 2]
    m1 = (lam1 * h)[:, None] * rot[1:, :, 2]
    mid = 0.5 * (pos[1:] + pos[:-1]) + (m0 - m1) / 8.0
    centroid = (pos[:-1] + 4.0 * mid + pos[1:]) / 6.0
    return m + np.cross(centroid, (density * h)[:, None] * g).sum(axis=0)


valid_pressure = st.one_of(st.floats(0, 100e3), st.just(0.0), st.just(100e3))
pressure_value = st.one_of(valid_pressure, junk, st.floats(-1e3, -1e-9),
                           st.sampled_from(['0', '5e4', True, False]))


@SOLVES
@given(name=st.sampled_from(sorted(ARMS)), data=st.data(),
       tip=st.lists(st.floats(-0.4, 0.4), min_size=3, max_size=3),
       torque=st.lists(st.floats(-0.01, 0.01), min_size=3, max_size=3),
       gravity=st.one_of(st.none(), st.sampled_from([(0, 0, -9.81), (-9.81, 0, 0),
                                                     (0, 6.9, -6.9)])),
       cable=st.one_of(st.none(), st.tuples(st.floats(0, 0.5), st.lists(
           st.floats(-1e3, 1e3), min_size=3, max_size=3))))
def test_solves_are_typed_errors_or_valid_states_that_balance_every_load(
        name, data, tip, torque, gravity, cable):
    arm = ARMS[name]
    value = data.draw(st.sampled_from([valid_pressure] * 5 + [pressure_value]))
    pressures = data.draw(st.one_of(
        st.fixed_dictionaries({c: value for c in arm.channels}),
        st.lists(value, min_size=len(arm.channels), max_size=len(arm.channels)),
        st.just({}), junk))
    cables = () if cable is None or np.allclose(cable[1], 0.0) else (sm.Cable(*cable),)
    loads = sm.Loads(tip_force=tip, tip_moment=torque, gravity=gravity, cables=cables)
    try:
        state = sm.solve(arm, pressures, loads)
    except sm.InputError:
        event('input error')
        return
    event('converged' if state.converged else 'failed')
    given_p = (np.array([pressures.get(c, 0.0) for c in arm.channels], float)
               if isinstance(pressures, dict) else np.asarray(pressures, float))
    assert np.array_equal(state.pressures, given_p)          # no channel lost
    if not state.converged:
        assert state.failure and np.isnan(state.backbone).all()    # failure is data
        return
    arrays = (state.backbone, state.rotations, state.stretch, state.s_curvature,
              state.internal_moment, state.strains, state.forces, state.curvature)
    assert all(np.isfinite(a).all() for a in arrays)
    assert state.residual <= sm.DEFAULT_TOL
    if state.validity.out_of_plane_load:
        return                                       # planar_only arms drop, and say so
    # Every load is balanced at the base.  Tolerance: the shooting tolerance (1e-8 N x L,
    # 2e-9 N m) plus the O(h^4) consistency of RK4 with the quadrature above: measured 3e-7
    # relative on typical shapes and 1.5e-5 on a two-segment arm curled out of plane at 18
    # steps (falling 16x per doubling).  A dropped load shows as an O(1) discrepancy.
    expect = _base_moment_of_loads(arm, state, loads)
    scale = 1e-8 + 1e-4 * np.linalg.norm(expect)
    assert np.linalg.norm(state.internal_moment[0] - expect) < scale, (
        state.internal_moment[0], expect)


@SOLVES
@given(tol=st.one_of(st.floats(1e-16, 10.0), junk), steps=st.one_of(st.integers(-2, 60), junk),
       max_iter=st.one_of(st.integers(-1, 80), junk),
       method=st.one_of(st.sampled_from(sm.METHODS), junk),
       plane=st.one_of(st.none(), st.sampled_from(['free', 'fixed']), junk),
       check=st.one_of(st.booleans(), junk))
def test_solve_arguments_are_checked(tol, steps, max_iter, method, plane, check):
    arm = ARMS['spatial_40mm']
    loads = sm.Loads(gravity=(0, 0, -9.81))
    try:
        state = sm.solve(arm, {'a1': 50e3}, loads, tol=tol, steps=steps, max_iter=max_iter,
                         method=method, bend_plane=plane, check_branch=check)
    except sm.InputError:
        return
    assert sm.TOL_RANGE[0] <= tol <= sm.TOL_RANGE[1]
    if state.converged:
        assert state.residual <= tol
        assert np.isfinite(state.backbone).all()
