# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Kernels for a user law: the same kernel source, re-bound to the user's scalar kernel.

The solver kernels call the module-level ``law_eval``.  For a :class:`CustomLaw` we rebuild
every kernel function from its code object in a namespace where ``law_eval`` calls the
user's kernel, and compile them (not disk-cached).  One source, no second solver.
"""
import types

from . import _jit, _kernels, _law_kernels, _newton

_KERNELS = ('_section_residual', '_solve3', 'section_solve', '_rot_bend', '_section_frame',
            '_stage', '_record', 'actuator_pass',
            'integrate', '_residual', '_run', '_norm', '_fd_jacobian',
            'shoot', 'constant_curvature', '_stats', 'solve_packed')
_CACHE = {}


def _py(func):
    return getattr(func, 'py_func', func)


def _compile(func, ns):
    f = _py(func)
    g = types.FunctionType(f.__code__, ns, f.__name__, f.__defaults__)
    if _jit.JIT_ENABLED:
        return _jit._numba.njit(error_model='numpy')(g)
    return g


def solve_packed_for(kernel):
    """A ``solve_packed`` whose law is ``kernel(c, strain, p_pa) -> (F, dF/de, dF/dP, r)``."""
    hit = _CACHE.get(kernel)
    if hit is not None:
        return hit
    ns = {}
    ns.update(_law_kernels.__dict__)
    ns.update(_kernels.__dict__)
    ns.update(_newton.__dict__)
    ns['user_kernel'] = _compile(kernel, ns)

    def law_eval(law_id, c, eps, p_pa):
        return user_kernel(c, eps, p_pa)  # noqa: F821 - bound in ns
    ns['law_eval'] = _compile(law_eval, ns)
    for name in _KERNELS:
        src = getattr(_kernels, name, None) or getattr(_newton, name)
        ns[name] = _compile(src, ns)
    _CACHE[kernel] = ns['solve_packed']
    return ns['solve_packed']
