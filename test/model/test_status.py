# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""One status for every result: the kernel's codes, the reasons messages start with, and
each result type's ``status`` / ``message`` against what its computation did."""
import warnings

import numpy as np
import pytest

import softarm_model as sm
from softarm_model import calibration
from softarm_model._kernels import layout as kl


def test_the_kernel_codes_are_the_first_members():
    for code, reason in enumerate(kl.SH_REASONS):
        assert sm.Status(code).reason == reason
        assert sm.Status.of(code) is sm.Status(code)
    assert sm.Status.CONVERGED == kl.SH_CONVERGED == 0


@pytest.mark.parametrize('message, status', [
    ('load_beyond_capacity (equilibrium followed to 81.0 % of the load)',
     sm.Status.LOAD_BEYOND_CAPACITY),
    ('no_section_equilibrium at s = 0.0000 m', sm.Status.NO_SECTION_EQUILIBRIUM),
    ('iteration_limit (400 continuation steps)', sm.Status.ITERATION_LIMIT),
    ('fixed_plane_twist (3e-05 N m of tip torque)', sm.Status.FIXED_PLANE_TWIST),
    ('damping_limit', sm.Status.DAMPING_LIMIT),
    ('no_equilibrium (no column for x)', sm.Status.NO_EQUILIBRIUM),
])
def test_a_message_names_its_status(message, status):
    assert sm.Status.of(message) is status
    assert str(status) == f'{status}' == status.reason == message.split(' ')[0]


def test_an_unknown_reason_is_refused():
    with pytest.raises(ValueError, match='no Status'):
        sm.Status.of('it went wrong')


def test_a_state_carries_status_and_message_and_failure_derives_from_them():
    arm = sm.load_arm('planar_30mm')
    ok = sm.solve(arm, {'right': 50e3}, sm.Loads(tip_force=(-0.3, 0, 0)))
    assert ok.status is sm.Status.CONVERGED and ok.message == 'converged'
    assert ok.failure is None
    # An unpressurized upright column far past Euler's load (0.048 N) has no stable state
    # to snap to: beyond capacity (the buckling the energy model checks in test_stability).
    bad = sm.solve(sm.load_arm('planar_30mm'), [0.0, 0.0], sm.Loads(tip_force=(0, 0, -40.0)))
    assert not bad.converged
    assert bad.status is not sm.Status.CONVERGED
    assert sm.Status.of(bad.message) is bad.status
    assert bad.failure == bad.message


def test_a_batch_carries_one_status_per_sample():
    arm = sm.load_arm('planar_30mm')
    res = sm.batch_solve(arm, [[0.0, 50e3], [0.0, 0.0]],
                         [sm.Loads(tip_force=(-0.3, 0, 0)), sm.Loads(tip_force=(0, 0, -40.0))],
                         warm=False)
    assert res.status.dtype.kind == 'i' and res.status[0] == sm.Status.CONVERGED
    assert res.status[1] != sm.Status.CONVERGED
    assert sm.Status.of(res.messages[1]) == res.status[1]
    assert res.failures == (None, res.messages[1])


def test_the_inverse_says_how_it_ended():
    arm = sm.load_arm('planar_30mm')
    reach = sm.solve(arm, {'right': 60e3}).tip_position
    got = sm.inverse(arm, reach)
    assert got.status is sm.Status.CONVERGED and got.converged and got.message == 'converged'
    far = sm.inverse(arm, reach + np.array([0.5, 0.0, 0.0]))      # 0.5 m out of reach
    assert not far.converged and far.status in (sm.Status.AT_BOUNDS, sm.Status.STALLED,
                                                sm.Status.ITERATION_LIMIT)


def test_a_calibration_fit_with_nothing_to_fit_says_so():
    arm = sm.load_arm('planar_30mm')
    t = np.linspace(0.0, 1.0, 6)
    p = np.zeros((6, 2))                           # never pressurized: nothing excites it
    plates = np.tile(sm.solve(arm, [0.0, 0.0]).plate_positions, (6, 1, 1))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        fit = calibration.fit(arm, t, p, np.arange(6), [sm.Loads()] * 6, plates)
    assert fit.status is sm.Status.NOTHING_TO_FIT and fit.message.startswith('nothing')
