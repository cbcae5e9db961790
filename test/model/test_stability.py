# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The stability index against an independent energy model, and the stable default answer.

The oracle (``energy_model.py``) shares no kernel code: small elements, the McKibben law
written out again and integrated to a strain energy, dead loads and cables as potentials,
its own Newton for the equilibrium and its Hessian's negative eigenvalues for the index.
"""
import math

import numpy as np
import pytest

import softarm_model as sm
from energy_model import attach_state_map, build, check_state

G = (0.0, 0.0, -9.81)
#: The energy model's elements (4 per plate interval) put its equilibria within ~1e-4 m of
#: the solver's (measured: 2e-6 to 7e-5 m at the tip); a state it cannot find within this
#: distance is another equilibrium, not the same one.
SAME_STATE = 2e-3
#: Indices are compared away from critical points: where the energy model's smallest
#: eigenvalue is this small relative to the largest, its coarser grid may sit on the other
#: side of the critical point (measured margins on the sets below: 0.005 and more).
CRITICAL = 1e-3

UPRIGHT = [({'left': left, 'right': right}, fx)
           for left in (0.0, 5e3) for right in (20e3, 40e3, 60e3, 80e3)
           for fx in (-0.67, -0.3, 0.3, 0.67)]


def _agrees(arm, state, loads):
    idx, rel, dist, ok, _em, _q = check_state(arm, state, loads)
    assert ok and dist < SAME_STATE, (dist, ok)
    return idx, rel


def _check_index(arm, state, loads):
    idx, rel = _agrees(arm, state, loads)
    if abs(rel) > CRITICAL:
        assert state.stability_index == idx, (state.stability, idx, rel)
    return idx


@pytest.mark.slow
@pytest.mark.parametrize('p, fx', UPRIGHT[::2])
def test_upright_planar_index_matches_the_energy_model(p, fx):
    """planar_30mm upright under its weight and an in-plane tip load: the direct answer
    (``allow_unstable``: what Newton finds from the cold guess) and the default answer
    get the energy model's index; the default one is stable."""
    arm = sm.load_arm('planar_30mm')
    loads = sm.Loads(tip_force=(fx, 0.0, 0.0), gravity=G)
    direct = sm.solve(arm, p, loads, allow_unstable=True)
    if direct.converged:                  # Newton from the cold guess may find none
        _check_index(arm, direct, loads)
    state = sm.solve(arm, p, loads)
    assert state.converged and state.stable is True and state.stability_index == 0
    assert _check_index(arm, state, loads) == 0
    if direct.converged and direct.stability_index:
        assert state.snapped and state.snaps
        assert np.linalg.norm(state.tip_position - direct.tip_position) > 1e-3


def test_the_issue_example_rests_where_the_arm_falls_sideways():
    # planar_30mm at (5, 80) kPa under its weight and -0.67 N along x: Newton's in-plane
    # answer (130.0, 0, 118.2) mm has index 1 (out of the plane); the arm falls sideways
    # and hangs at (15.7, +-45.3, -53.7) mm (the energy model's descent, and a side load
    # stepped down to zero).
    arm = sm.load_arm('planar_30mm')
    loads = sm.Loads(tip_force=(-0.67, 0.0, 0.0), gravity=G)
    direct = sm.solve(arm, {'left': 5e3, 'right': 80e3}, loads, allow_unstable=True)
    assert np.allclose(direct.tip_position * 1e3, (130.0, 0.0, 118.2), atol=0.1)
    assert direct.stability_index == 1 and direct.stable is False
    assert direct.stability.out_of_plane == 1 and direct.stability.in_plane == 0
    state = sm.solve(arm, {'left': 5e3, 'right': 80e3}, loads)
    tip = state.tip_position * 1e3
    assert np.allclose([tip[0], abs(tip[1]), tip[2]], (15.7, 45.3, -53.7), atol=0.1)
    assert state.stable and state.snapped and state.bend_plane == 'free'
    assert any(ev.mode == 'out-of-plane' for ev in state.snaps)
    assert any('snapped' in w for w in state.warnings)


@pytest.mark.slow
@pytest.mark.parametrize('k', range(8))
def test_random_3d_scenes_default_answers_are_stable(k):
    """Seeded 3-D scenes (``bench/load_path.py``'s generator): the default answer is
    stable by the energy model and by its own index."""
    rng = np.random.default_rng(2000 + k)
    names = ('planar_20mm', 'planar_40mm', 'spatial_40mm', 'planar_60mm')
    arm = sm.load_arm(names[k % len(names)])
    p = [0.0 if rng.random() < 0.25 else float(rng.uniform(0, 90e3)) for _ in arm.channels]
    loads = sm.Loads(tip_force=tuple(float(x) for x in rng.normal(size=3) * 0.3),
                     gravity=G if k % 2 else None)
    state = sm.solve(arm, p, loads)
    assert state.converged, state.failure
    assert state.stability_index == 0
    assert _check_index(arm, state, loads) == 0


@pytest.mark.slow
def test_side_load_sweep_keeps_a_stable_branch_and_flags_every_jump():
    """A 0.3 N side load swept around the upright arm at (5, 80) kPa, warm from the
    previous state (across the kernel change where the load enters the arm's plane):
    every state is stable, by its own index and (a sample) by the energy model.  A tip
    jump of more than 30 mm between neighbouring angles is either a flagged snap or the
    end of the same sweep in 2-degree steps (a steep but continuous path)."""
    arm = sm.load_arm('planar_30mm')
    p = {'left': 5e3, 'right': 80e3}

    def loads_at(a):
        return sm.Loads(tip_force=(0.3 * math.cos(a), 0.3 * math.sin(a), 0.0), gravity=G)
    prev, states = None, []
    angles = np.radians(np.arange(0.0, 361.0, 20.0))
    for a in angles:
        st = sm.solve(arm, p, loads_at(a), start=prev)
        assert st.converged and st.stable, (math.degrees(a), st.failure, st.stability)
        states.append(st)
        prev = st
    for k in range(1, len(states)):
        jump = float(np.linalg.norm(states[k].tip_position - states[k - 1].tip_position))
        if jump <= 0.03 or states[k].snapped:
            continue
        fine = states[k - 1]
        for a in np.linspace(angles[k - 1], angles[k], 11)[1:]:
            fine = sm.solve(arm, p, loads_at(a), start=fine)
            assert fine.converged and fine.stable
        # Both end on one branch, to the solve tolerance (1e-8 N at ~1 m/N).
        assert np.linalg.norm(fine.tip_position - states[k].tip_position) < 1e-6, jump
    for k in (0, 5, 9, 13):
        assert _check_index(arm, states[k], loads_at(angles[k])) == 0


def test_warm_following_keeps_its_branch_across_kernels():
    """A load moving into the plane of a planar arm that has fallen sideways stays on the
    fallen branch (3-D), not on the in-plane one; moving out again keeps it too."""
    arm = sm.load_arm('planar_30mm')
    p = {'left': 5e3, 'right': 80e3}
    side = sm.solve(arm, p, sm.Loads(tip_force=(-0.3, 0.05, 0.0), gravity=G))
    assert side.converged and side.stable and side.bend_plane == 'free'
    inplane = sm.solve(arm, p, sm.Loads(tip_force=(-0.3, 0.0, 0.0), gravity=G), start=side)
    assert inplane.converged and inplane.bend_plane == 'free' and inplane.stable
    assert np.linalg.norm(inplane.tip_position - side.tip_position) < 0.03
    assert abs(inplane.tip_position[1]) > 0.01        # still out of its plane


def _minimize(em, q0):
    """The energy model's own descent: L-BFGS on its total energy (variables scaled by the
    strain Hessian's diagonal), then its Newton to polish; (q, converged)."""
    from scipy.optimize import minimize
    _g, hs = em._strain_parts(q0)
    d = np.sqrt(np.maximum(np.abs(np.diag(hs)), 1e-12))
    res = minimize(lambda y: em.energy(y / d), q0 * d, jac=lambda y: em.gradient(y / d) / d,
                   method='L-BFGS-B', options=dict(maxiter=3000, gtol=1e-10))
    return em.equilibrium(res.x / d)


def test_snap_targets_are_confirmed_by_an_energy_descent():
    """The issue example's two snaps.  The bifurcation: the energy model's Hessian at the
    last stable in-plane state, at a load just past the critical one, has one negative
    eigenvalue whose mode leaves the plane, and its own descent along that mode (either
    side: the arm can fall either way) ends where the solver's snap ended or at its mirror
    image.  The fold: from the last stable state before it, at a load just past it, the
    energy model's descent (no push needed past a fold) ends at the solver's target."""
    arm = sm.load_arm('planar_30mm')
    p = {'left': 5e3, 'right': 80e3}
    loads = sm.Loads(tip_force=(-0.67, 0.0, 0.0), gravity=G)
    state = sm.solve(arm, p, loads)
    kinds = [ev.kind for ev in state.snaps]
    assert kinds[0] == 'bifurcation' and state.snaps[0].mode == 'out-of-plane'
    assert 'fold' in kinds
    for ev in state.snaps:
        assert ev.path == 'load' and 0.0 < ev.fraction < 1.0
        before = sm.ramp(arm, p, loads.scaled(ev.fraction - 3e-3), protocol='load_at_pressure',
                         n=60)
        assert before.converged and before.stable
        past = loads.scaled(min(1.0, ev.fraction + 2e-3))
        em = attach_state_map(build(arm, before.pressures, past), before)
        q0 = em.from_state(before)
        if ev.kind == 'bifurcation':
            w, vec = np.linalg.eigh(em.hessian(q0))
            n = len(em.h)
            mode = vec[:, 0]
            assert w[0] < 0 < w[1]
            assert np.abs(mode[2 * n:]).max() > 0.9 * np.abs(mode).max()   # ky: sideways
            # Past a supercritical bifurcation the stable states lie next to the critical
            # one, and a descent from the critical state crawls (the energy falls by the
            # square of the distance); the target is checked as an equilibrium instead:
            # the same ramp's end (which snaps the same way), by the energy model a
            # stable equilibrium at the solver's target.
            after = sm.ramp(arm, p, past, protocol='load_at_pressure', n=60)
            idx, _rel, dist, ok, em2, q = check_state(arm, after, past)
            assert ok and dist < SAME_STATE and idx == 0
            tips = [em2.tip(q)]
        else:
            q, ok = _minimize(em, q0)
            assert ok and em.index(q)[0] == 0
            tips = [em.tip(q)]
        target = np.asarray(ev.tip_after)
        mirror = target * np.array([1.0, -1.0, 1.0])
        # The discretizations differ by ~1e-4 m at the tip (SAME_STATE); a different
        # basin would be centimetres away.
        assert min(np.linalg.norm(t - x) for t in tips for x in (target, mirror)) < SAME_STATE


def test_zero_pressure_arm_buckles_sideways_under_axial_load():
    """An unpressurized planar arm under 0.05 N of axial compression is past its
    out-of-plane Euler load (pi^2 EI / 4 L^2 with EI = 4 x 21.9 N x (3.5 mm)^2: 0.048 N):
    the straight state has index 1 and the default answer is bent sideways."""
    arm = sm.load_arm('planar_30mm')
    loads = sm.Loads(tip_force=(0.0, 0.0, -0.05))
    straight = sm.solve(arm, [0.0, 0.0], loads, allow_unstable=True)
    assert straight.stability_index == 1 and straight.stability.out_of_plane == 1
    assert np.allclose(straight.tip_position[:2], 0.0, atol=1e-12)
    state = sm.solve(arm, [0.0, 0.0], loads)
    assert state.stable and state.snapped and abs(state.tip_position[1]) > 1e-3
    # Below the Euler load the straight state is stable and kept.
    light = sm.solve(arm, [0.0, 0.0], sm.Loads(tip_force=(0.0, 0.0, -0.04)))
    assert light.stable and not light.snapped
    assert np.allclose(light.tip_position[:2], 0.0, atol=1e-12)


@pytest.mark.parametrize('f, index', [(1.0, 0), (2.0, 2), (4.0, 2)])
def test_upright_spatial_column_counts_double_buckling(f, index):
    """The straight unpressurized spatial arm under axial load: six actuators on a 20 mm
    ring give EI = 6 x 21.9 N x R^2 / 2, so the cantilever buckles in two directions at
    once at pi^2 EI / 4 L^2 = 1.17 N (and again at 9 x that): a double conjugate point,
    which the determinant's sign cannot see (index 2, det > 0)."""
    arm = sm.load_arm('spatial_40mm')
    st = sm.solve(arm, [0.0] * 6, sm.Loads(tip_force=(0.0, 0.0, -f)), allow_unstable=True)
    assert st.stability_index == index
    assert np.linalg.det(st.jacobian) > 0


def test_planar_only_arm_is_assessed_in_its_plane():
    arm = sm.load_arm('planar_30mm')
    flat = sm.arm_from_mapping({**_mapping(arm), 'planar': True})
    loads = sm.Loads(tip_force=(-0.67, 0.0, 0.0), gravity=G)
    st = sm.solve(flat, {'left': 5e3, 'right': 80e3}, loads)
    assert st.bend_plane == 'planar' and st.stable and not st.snapped
    assert st.stability.out_of_plane is None


def _mapping(arm):
    import yaml
    return yaml.safe_load(open(sm.bundled_arm_path(arm.name)))


def test_follower_loads_are_not_assessed():
    arm = sm.load_arm('spatial_40mm')
    st = sm.solve(arm, {'a1': 60e3}, sm.Loads(tip_force_local=(0.1, 0.0, 0.0)))
    assert st.converged and st.stable is None and st.stability_index is None
    assert 'conservative' in st.stability.detail


def test_a_warm_step_across_the_sideways_bifurcation_is_counted_at_its_answer():
    # planar_30mm at (20, 60) kPa, no gravity: the in-plane branch loses its sideways
    # stability between these two tip loads (0.008 N apart).  The warm step takes 3 Newton
    # iterations; its first evaluation's tangent (at the start's unknowns) counted 0, the
    # answer's own count and the energy model say 1: the default answer must not be that
    # state, and whatever it returns is stable by the energy model.
    arm = sm.load_arm('planar_30mm')
    p = {'left': 20e3, 'right': 60e3}
    before = sm.Loads(tip_force=(-0.29200182, 0.0, -0.03009778))
    after = sm.Loads(tip_force=(-0.28808021, 0.0, -0.03744736))
    start = sm.solve(arm, p, before)
    assert start.converged and start.stability_index == 0 and start.bend_plane == 'planar'
    assert _check_index(arm, start, before) == 0
    unstable = sm.solve(arm, p, after, start=start, allow_unstable=True)
    assert unstable.stability_index == 1 and _check_index(arm, unstable, after) == 1
    state = sm.solve(arm, p, after, start=start)
    assert state.converged and state.stable
    assert _check_index(arm, state, after) == 0
    assert state.snapped and state.bend_plane == 'free'
