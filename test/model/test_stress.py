# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""A fast seeded subset of bench/stress.py: every solve ends converged or typed."""
import sys

from conftest import ROOT

sys.path.insert(0, str(ROOT / 'bench'))
import stress  # noqa: E402


def test_random_scenes_end_converged_or_typed():
    recs = [stress.one((10_000 + i, False)) for i in range(250)]
    bugs = [r for r in recs if r['outcome'] in ('BUG', 'input_error')]
    assert not bugs, bugs[:3]
    conv = [r for r in recs if r['outcome'] == 'converged']
    assert len(conv) > 0.7 * len(recs)
    assert all(r['residual'] <= 1e-8 for r in conv)
    failed = [r for r in recs if r['outcome'] == 'failed']
    assert all(r['reason'] in ('load_beyond_capacity', 'no_section_equilibrium',
                               'iteration_limit', 'stalled') for r in failed)
    assert max(r['evaluations'] for r in recs if 'evaluations' in r) < 20000
    # Families with loads out of any bend plane: all converge (side loads up to 0.5 N,
    # sideways mounting, tip torques with an axial part).
    for kind in ('side_load', 'horizontal_mount', 'tip_torque'):
        mine = [r for r in recs if r['kind'] == kind]
        assert mine and all(r['outcome'] == 'converged' for r in mine), kind


def test_failures_are_a_real_loss_of_equilibrium():
    """A sample of failing scenes: neither loading protocol at twice the resolution finds
    an equilibrium either (the full run, bench/stress.py, checks every failure)."""
    seeds = [10_000 + i for i in range(60)]
    failed = [r for r in (stress.one((s, False)) for s in seeds) if r['outcome'] == 'failed']
    assert failed
    for r in failed[:4]:
        assert stress.one((r['seed'], True))['confirmed'], r


def test_ramps_are_continuous_and_warm_equals_cold():
    # Jumps only where the solver flags a lost branch (a fold: the 20 mm segment under a
    # 0.5 N opposing load snaps through); elsewhere warm and cold solves agree.
    out = stress.ramps(4, seed=3)
    for r in out:
        assert r['converged'] > 0.5 * r['steps']
        assert r['jumps'] == r['flagged_jumps'] + r['steep_continuous'], r
        if r['jumps'] == 0:
            assert r['warm_cold_same_branch'] == r['compared'], r


def test_far_warm_starts_converge():
    res = stress.far_warm_starts(seed=1, n=30)
    assert res.get('converged', 0) == 30


def test_a_cold_path_that_leaves_its_branch_for_one_that_ends_is_followed_again():
    """Stress seeds 1134 (a 4-segment arm pulled along its axis) and 2996 (a side load):
    the load path's first step of half the load landed on a neighbouring stable branch
    that ends, going forward, where the kernel integrates no further (61 % and 90 %), and
    the solve said load_beyond_capacity.  Followed again in short steps, the answer is
    stable and is where a 400-step ramp of the load ends (both solved to 1e-8 N: they
    agree to 0.01 mm, measured 1e-5 mm)."""
    import numpy as np

    import softarm_model as sm
    for seed in (1134, 2996):
        rng = np.random.default_rng(seed)
        arm = stress.random_arm(rng)
        _kind, p, loads = stress.random_scene(rng, arm)
        st = sm.solve(arm, p, loads)
        assert st.converged and st.stable, (seed, st.failure)
        ramp = sm.ramp(arm, p, loads, protocol='load_at_pressure', n=400)
        assert np.linalg.norm(st.tip_position - ramp.tip_position) < 1e-5, seed
