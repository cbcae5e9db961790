# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""How a computation ended: one status for every result of the package.

:class:`Status` is what ``ArmState.status``, ``InverseResult.status``,
``BatchResult.status`` and ``CalibrationFit.status`` hold, as ``status`` in
``scipy.optimize.OptimizeResult``: ``CONVERGED`` (0) is success, every other member names
why not, and the result's ``message`` says more (where, how far).  The first seven are the
shooting kernel's own codes (``_kernels.layout.SH_*``).  ``Estimate.status`` (``sm.estimate``,
``sm.LoadFilter``) is one too.
"""
from __future__ import annotations

from enum import IntEnum

__all__ = ['Status']


class Status(IntEnum):
    """Outcome of a solve, an inverse, a batch sample or a calibration fit.

    ``status.reason`` (also ``str(status)``) is the lower-case name that messages start
    with (``'load_beyond_capacity (...)'``); compare with members (``status is
    Status.CONVERGED``), or read the result's ``converged``.
    """

    #: An equilibrium (a fit, a target) within the tolerance.
    CONVERGED = 0
    #: A cross-section has no equilibrium within the law's strain bounds.
    NO_SECTION_EQUILIBRIUM = 1
    #: The iteration, evaluation, step or snap budget was spent.
    ITERATION_LIMIT = 2
    #: No descent, even with a fresh Jacobian.
    STALLED = 3
    #: A non-finite value arose in the integration.
    NON_FINITE = 4
    #: The shooting Jacobian is singular.
    SINGULAR_JACOBIAN = 5
    #: A direct step's Newton left the guess's neighbourhood.
    NOT_CONTRACTING = 6
    #: The load (or input) path was followed until no stable equilibrium carries it.
    LOAD_BEYOND_CAPACITY = 7
    #: The fixed bend plane leaves a tip torque about the arm axis unbalanced.
    FIXED_PLANE_TWIST = 8
    #: A trust-region fit's steps shrank to nothing before it converged.
    DAMPING_LIMIT = 9
    #: The optimizer stopped with every free variable at its bound (the inverse).
    AT_BOUNDS = 10
    #: No equilibrium at any start (the inverse).
    NO_EQUILIBRIUM = 11
    #: Nothing to fit: the data do not excite any parameter (a calibration).
    NOTHING_TO_FIT = 12
    #: No measurement was fused: the estimate is the prior's prediction (a filter).
    PREDICTION_ONLY = 13

    def __str__(self) -> str:
        return self.reason

    def __format__(self, spec: str) -> str:
        return format(self.reason, spec)

    @property
    def reason(self) -> str:
        """The lower-case name (``'iteration_limit'``)."""
        return self.name.lower()

    @classmethod
    def of(cls, reason: int | str | Status) -> Status:
        """The status of a kernel code, or of a message that starts with a reason
        (``'load_beyond_capacity (equilibrium followed to 81 %)'``).  An unknown reason is
        a ``ValueError`` (a message every result must be able to name)."""
        if isinstance(reason, cls):
            return reason
        if isinstance(reason, int):
            return cls(reason)
        head = str(reason).strip().split(' ', 1)[0].split('(', 1)[0].upper()
        try:
            return cls[head]
        except KeyError:
            raise ValueError(f'no Status for {reason!r}') from None
