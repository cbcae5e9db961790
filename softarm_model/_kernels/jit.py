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
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ['njit', 'JIT_ENABLED', 'REGISTRY', 'ALLOCATES', 'kernel_stamp']

#: Every kernel decorated with :func:`njit`, by name: its plain-Python function.  A
#: ``CustomLaw`` re-binds those that reach the law (``custom``): no hand-kept list.
REGISTRY: dict[str, Callable] = {}
#: Names of the kernels that create arrays (``njit(allocates=True)``).
ALLOCATES: set[str] = set()

JIT_ENABLED = False
_numba: Any = None
if os.environ.get('SOFTARM_NO_JIT', '') not in ('1', 'true', 'yes'):
    try:
        import numba as _numba
        JIT_ENABLED = True
    except ImportError:  # pragma: no cover - exercised by the pure-Python test
        _numba = None

_HERE = Path(__file__).resolve().parent
_STAMP: str | None = None


def kernel_stamp():
    """Content hash of every module of this package (and numba's version).

    numba validates a cached function against its own source file only, not against the
    functions it calls in other modules: a change to ``integrate_plane.py`` would leave a
    stale ``solve_packed`` in ``entry``'s cache.  Every kernel's cache entry is therefore
    stamped with this hash of the whole folder (:class:`_KernelCacheLocator`): an entry
    written by other sources is not read, and is replaced when the kernel is compiled."""
    global _STAMP
    if _STAMP is None:
        digest = hashlib.sha256(_numba.__version__.encode() if JIT_ENABLED else b'')
        for path in sorted(_HERE.glob('*.py')):
            digest.update(path.name.encode() + b'\0' + path.read_bytes())
        _STAMP = digest.hexdigest()
    return _STAMP


def _install_cache_locator():
    """Put :class:`_KernelCacheLocator` first in numba's locator list.  It answers only for
    this package's files (numba asks the next locator for any other), and stamps their
    entries with :func:`kernel_stamp` instead of the file's own hash."""
    from numba.core import caching
    in_tree = getattr(caching, 'InTreeCacheLocator', None) or caching._InTreeCacheLocator
    user_wide = getattr(caching, 'UserWideCacheLocator', None) or caching._UserWideCacheLocator

    class _Stamped:
        def get_source_stamp(self):
            return kernel_stamp()

        @classmethod
        def from_function(cls, py_func, py_file):
            if Path(py_file).resolve().parent != _HERE:
                return None
            return super().from_function(py_func, py_file)

    class _KernelCacheLocator(_Stamped, in_tree):
        """In the package's ``__pycache__`` (numba's default place)."""

    class _KernelUserCacheLocator(_Stamped, user_wide):
        """In the user's cache directory, where the install is read-only."""

    impl = getattr(caching, 'CacheImpl', None) or caching._CacheImpl
    impl._locator_classes = [_KernelCacheLocator, _KernelUserCacheLocator] + [
        c for c in impl._locator_classes if not issubclass(c, _Stamped)]


#: Compiled kernels are cached on disk (False where this numba's cache internals differ
#: from the ones the stamping locator needs: then every process compiles, never stale).
DISK_CACHE = False
if JIT_ENABLED:
    try:
        _install_cache_locator()
        DISK_CACHE = True
    except (AttributeError, ImportError, TypeError) as _err:  # pragma: no cover
        import warnings
        warnings.warn(f'softarm: numba {_numba.__version__} cache internals differ '
                      f'({_err}); kernels are compiled in every process, not cached',
                      RuntimeWarning, stacklevel=2)


def njit(func=None, *, inline=False, allocates=False):
    """Register ``func`` and compile it with ``numba.njit(cache=True)`` when available
    (:data:`DISK_CACHE`).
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
        return _numba.njit(cache=DISK_CACHE, error_model='numpy',
                           inline='always' if inline else 'never', _nrt=allocates)(func)
    return func
