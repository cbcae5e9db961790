# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Kernels for a user law: the same kernel source, re-bound to the user's scalar kernel.

The solver kernels call the module-level ``law_eval``.  For a :class:`CustomLaw` every
kernel that reaches it is rebuilt from its code object in a namespace where ``law_eval``
calls the user's kernel, and compiled (not disk-cached: about 80 s on the 2-core VM, once per law
and process).  One source, no second solver.
"""
import types

from . import entry, jit, law  # noqa: F401 - importing fills the registry

_CACHE: dict = {}


def _names(code):
    """Global names a code object (and any nested one) refers to."""
    out = set(code.co_names)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            out |= _names(c)
    return out


def law_dependents():
    """Names of the registered kernels that call ``law_eval``, directly or through other
    kernels: the ones a user law must re-bind (the others, and the built-in laws, keep
    their compiled versions).  Read from the kernels' code, so no list can go stale."""
    calls = {name: _names(f.__code__) & jit.REGISTRY.keys()
             for name, f in jit.REGISTRY.items()}
    reach = {'law_eval'}
    for _ in range(len(calls)):                       # a fixed point within that many rounds
        more = {name for name, callees in calls.items() if callees & reach} - reach
        if not more:
            break
        reach |= more
    return frozenset(reach - {'law_eval'})


def _compile(func, ns, inline=False, allocates=False):
    g = types.FunctionType(func.__code__, ns, func.__name__, func.__defaults__)
    if jit.JIT_ENABLED:
        return jit._numba.njit(error_model='numpy', inline='always' if inline else 'never',
                                _nrt=allocates)(g)
    return g


def solve_packed_for(kernel):
    """A ``solve_packed`` whose law is ``kernel(c, strain, p_pa) -> (F, dF/de, dF/dP, r)``.

    Every registered kernel (:data:`.jit.REGISTRY`) that reaches the law
    (:func:`law_dependents`) is rebuilt in one namespace where ``law_eval`` calls the
    user's kernel.
    """
    hit = _CACHE.get(kernel)
    if hit is not None:
        return hit
    ns = {}
    for func in jit.REGISTRY.values():
        ns.update(__import__(func.__module__, fromlist=['_']).__dict__)
    # The user's code may create arrays: it keeps numba's reference-counted runtime.
    ns['user_kernel'] = _compile(getattr(kernel, 'py_func', kernel), ns, allocates=True)

    def law_eval(law_id, c, eps, p_pa):
        return user_kernel(c, eps, p_pa)  # noqa: F821 - bound in ns
    ns['law_eval'] = _compile(law_eval, ns, inline=True)
    # The law is inlined into its callers (its call cost dominates otherwise); the other
    # helpers are not: inlining them too made this compile 110 s instead of 77 s here.
    for name in law_dependents():
        ns[name] = _compile(jit.REGISTRY[name], ns, False, name in jit.ALLOCATES)
    _CACHE[kernel] = ns['solve_packed']
    return ns['solve_packed']

