# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Optional numba compilation of the scalar kernels.

The kernels are plain Python written in numba's subset.  With numba installed (extra
``[fast]``) they are compiled and cached on disk; without it, or with the environment
variable ``SOFTARM_NO_JIT=1``, the very same source runs as pure Python (slower, same
answers to rounding).
"""
import os

__all__ = ['njit', 'JIT_ENABLED']

JIT_ENABLED = False
if os.environ.get('SOFTARM_NO_JIT', '') not in ('1', 'true', 'yes'):
    try:
        import numba as _numba
        JIT_ENABLED = True
    except ImportError:  # pragma: no cover - exercised by the pure-Python test
        _numba = None


def njit(func):
    """Compile ``func`` with ``numba.njit(cache=True)`` when available, else return it."""
    if JIT_ENABLED:
        return _numba.njit(cache=True, error_model='numpy')(func)
    return func
