# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Compile the solver kernels before the first real solve.

With numba the kernels compile on first use (tens of seconds on a fresh install) and are
cached on disk next to the sources, so later processes load them in well under a second.
:func:`warm_up` runs every solver path once: the set-up of ``make run``/``make test`` calls
it, and the node and the replay call it before they subscribe or read.
"""
from __future__ import annotations

import time
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .design import Arm

__all__ = ['warm_up']


def warm_up(arm: Arm | None = None) -> float:
    """Run every kernel path once (closed form, constant curvature, planar, fixed and free
    plane shooting, cables); returns the seconds it took.  ``arm``: also its own paths."""
    from .design import load_arm
    from .loads import Cable, Loads
    from .statics import solve
    t0 = time.perf_counter()
    planar, spatial = load_arm('planar_30mm'), load_arm('spatial_40mm')
    pull = Loads(tip_force=(-0.1, 0.0, 0.0))
    cable = Loads(cables=(Cable(0.1, (-0.3, 0.0, 0.2)),))
    solve(planar, {'right': 5e4})
    solve(planar, {'right': 5e4}, pull)
    solve(planar, {'right': 5e4}, cable)
    solve(spatial, {'a1': 5e4})
    for plane in ('free', 'fixed'):
        solve(spatial, {'a1': 5e4}, Loads(tip_force=(0.0, 0.01, -0.1)), bend_plane=plane)
        solve(spatial, {'a1': 5e4}, cable, bend_plane=plane)
    if arm is not None:
        _own(arm, solve, pull)
    return time.perf_counter() - t0


def _own(arm, solve, pull: object | None):
    p = {arm.channels[-1]: 0.5 * min(arm.law.p_max, 1e5)}
    solve(arm, p)
    solve(arm, p, pull)
