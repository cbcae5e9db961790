# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Optional numba compilation of the scalar kernels.

The kernels are plain Python written in numba's subset.  With numba installed (extra
``[fast]``) they are compiled and cached on disk; without it, or with the environment
variable ``SOFTARM_NO_JIT=1``, the very same source runs as pure Python (slower, same
answers to rounding).
"""
import hashlib
import os
from pathlib import Path

__all__ = ['njit', 'JIT_ENABLED', 'REGISTRY', 'ALLOCATES']

# numba validates a cached function against its own source file only, not against the
# functions it calls in other modules: a change to _kernels.py would leave a stale
# solve_packed in _newton's cache.  All kernel files are therefore hashed together and
# their cache entries dropped when any of them changes.
_KERNEL_FILES = ('_jit.py', '_layout.py', '_law_kernels.py', '_kernels.py', '_tangent.py',
                 '_tangent_common.py', '_tangent_planar.py', '_tangent_fixed.py', '_free.py',
                 '_newton.py', '_unloaded.py', '_entry.py', '_stability.py')

#: Every kernel decorated with :func:`njit`, by name: its plain-Python function.  A
#: ``CustomLaw`` re-binds all of them (``_custom``), so no hand-kept list can miss one.
REGISTRY = {}
#: Names of the kernels that create arrays (``njit(allocates=True)``).
ALLOCATES = set()

JIT_ENABLED = False
if os.environ.get('SOFTARM_NO_JIT', '') not in ('1', 'true', 'yes'):
    try:
        import numba as _numba
        JIT_ENABLED = True
    except ImportError:  # pragma: no cover - exercised by the pure-Python test
        _numba = None


def _drop_stale_cache():
    here = Path(__file__).resolve().parent
    try:
        digest = hashlib.sha256(b''.join((here / f).read_bytes() for f in _KERNEL_FILES)
                                + _numba.__version__.encode()).hexdigest()
        cache = here / '__pycache__'
        stamp = cache / 'softarm_kernels.sha256'
        if stamp.is_file() and stamp.read_text() == digest:
            return
        for f in _KERNEL_FILES:
            for old in cache.glob(f'{f[:-3]}.*.nb[ic]'):
                old.unlink()
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # pragma: no cover - read-only install: numba uses its user cache
        pass


if JIT_ENABLED:
    _drop_stale_cache()


def njit(func=None, *, inline=False, allocates=False):
    """Register ``func`` and compile it with ``numba.njit(cache=True)`` when available.
    ``inline=True``: numba inlines it into its callers (small hot helpers).

    ``allocates``: the kernel creates arrays (or calls one that returns an array), so it
    runs on numba's reference-counted runtime.  The others are compiled without it: each
    array a compiled function takes, slices or reads from a record otherwise costs an
    atomic increment and decrement, which took half of an integration's time on the
    2-core VM (found with perf; a planar integration 24.6 -> 13.6 us).  Such a kernel must
    not return an array nor keep one that a callee returns (it would never be freed);
    numba refuses to compile one that allocates."""
    if func is None:
        return lambda f: njit(f, inline=inline, allocates=allocates)
    old = REGISTRY.get(func.__name__)
    if old is not None and old.__module__ != func.__module__:
        raise RuntimeError(f'two kernels named {func.__name__!r}')  # pragma: no cover
    REGISTRY[func.__name__] = func
    if allocates:
        ALLOCATES.add(func.__name__)
    if JIT_ENABLED:
        return _numba.njit(cache=True, error_model='numpy',
                           inline='always' if inline else 'never', _nrt=allocates)(func)
    return func
