# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The numerical kernels: everything numba compiles, behind one boundary.

The rest of the package imports only three modules of this one:

- :mod:`.compile` flattens an :class:`~softarm_model.Arm` and its
  :class:`~softarm_model.Loads` into the packed arrays the kernels read;
- :mod:`.entry` is the packed entry point (``solve_packed``, ``cold_guess``, the Maslov
  index, the law evaluations Python asks for) and the mode flags;
- :mod:`.layout` is the interface as named data: every packed block's spec, the status
  codes, the law's coefficient layout.

Inside, by role: :mod:`.jit` (optional numba, the kernel registry and its cache stamp),
:mod:`.law` (force laws F(strain, pressure)), :mod:`.integrate_plane` (section solve, the
planar and fixed-plane RK4 integration), :mod:`.integrate_free` (the free bend plane),
the variational equations :mod:`.tangent_planar`, :mod:`.tangent_fixed`,
:mod:`.tangent_free` and :mod:`.tangent_common`, :mod:`.newton` (the shooting driver),
:mod:`.unloaded` (constant curvature and the closed form), :mod:`.maslov` (the stability
index) and :mod:`.custom` (a user law re-bound into every kernel that reaches the law).
``test/kernels/test_kernels.py`` checks the boundary.
"""
