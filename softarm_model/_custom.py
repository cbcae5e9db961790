# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Kernels for a user law: the same kernel source, re-bound to the user's scalar kernel.

The solver kernels call the module-level ``law_eval``.  For a :class:`CustomLaw` we rebuild
every kernel function from its code object in a namespace where ``law_eval`` calls the
user's kernel, and compile them (not disk-cached: about 80 s on the 2-core VM, once per law
and process).  One source, no second solver.
"""
import types

from . import _entry, _jit, _law_kernels  # noqa: F401 - importing fills the registry

_SKIP = ('law_eval', 'mckibben_eval', 'mckibben_unscaled', 'linear_eval', 'evaluate_many')
_CACHE = {}


def _compile(func, ns, inline=False, allocates=False):
    g = types.FunctionType(func.__code__, ns, func.__name__, func.__defaults__)
    if _jit.JIT_ENABLED:
        return _jit._numba.njit(error_model='numpy', inline='always' if inline else 'never',
                                _nrt=allocates)(g)
    return g


def solve_packed_for(kernel):
    """A ``solve_packed`` whose law is ``kernel(c, strain, p_pa) -> (F, dF/de, dF/dP, r)``.

    Every registered kernel (:data:`._jit.REGISTRY`) is rebuilt in one namespace where
    ``law_eval`` calls the user's kernel.
    """
    hit = _CACHE.get(kernel)
    if hit is not None:
        return hit
    ns = {}
    for func in _jit.REGISTRY.values():
        ns.update(__import__(func.__module__, fromlist=['_']).__dict__)
    # The user's code may create arrays: it keeps numba's reference-counted runtime.
    ns['user_kernel'] = _compile(getattr(kernel, 'py_func', kernel), ns, allocates=True)

    def law_eval(law_id, c, eps, p_pa):
        return user_kernel(c, eps, p_pa)  # noqa: F821 - bound in ns
    ns['law_eval'] = _compile(law_eval, ns, inline=True)
    # The law is inlined into its callers (its call cost dominates otherwise); the other
    # helpers are not: inlining them too made this compile 110 s instead of 77 s here.
    for name, func in _jit.REGISTRY.items():
        if name not in _SKIP:
            ns[name] = _compile(func, ns, False, name in _jit.ALLOCATES)
    _CACHE[kernel] = ns['solve_packed']
    return ns['solve_packed']

