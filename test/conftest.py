# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Shared fixtures and the suite's tolerances (defined once)."""
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import softarm_model as sm  # noqa: E402

#: relative tolerance for closed forms (issue: 1e-6)
CLOSED_FORM_RTOL = 1e-6
#: tip agreement between two exact paths of the same model [m]
PATH_ATOL = 1e-9
#: elastica agreement, relative to the arm length
ELASTICA_RTOL = 1e-5


@pytest.fixture(scope='session')
def arms():
    """Every bundled arm, by name."""
    names = [p.stem for p in (ROOT / 'config' / 'arms').glob('*.yaml')]
    return {n: sm.load_arm(n) for n in names}


def ros_env(domain_id: int) -> dict:
    """Environment for a ROS process in a test: loopback discovery, a private domain."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    env['PYTHONUNBUFFERED'] = '1'
    return env


# ----------------------------------------------------------------- no silent skips in CI
#: ``make test`` sets SOFTARM_NO_SKIP=1: a skipped test (a missing dependency) fails the run.
#: A user's bare ``pytest`` without the extras still skips, and ``-ra`` lists the skips.
NO_SKIP = os.environ.get('SOFTARM_NO_SKIP', '') == '1'


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if NO_SKIP and rep.skipped:
        rep.outcome = 'failed'
        rep.longrepr = f'skipped under make test (SOFTARM_NO_SKIP=1): {rep.longrepr}'


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    rep = outcome.get_result()
    if NO_SKIP and rep.skipped:
        rep.outcome = 'failed'
        rep.longrepr = f'module skipped under make test (SOFTARM_NO_SKIP=1): {rep.longrepr}'
