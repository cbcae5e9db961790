# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The kernel interface as named data: one spec per packed block.

* :data:`OUT_FIELDS` lays out the float output buffer: (name, shape) with symbolic sizes
  ``n`` (nodes), ``a`` (actuators) and ``seg`` (segments).  :func:`out_fields` resolves it
  for one arm; :func:`out_offsets` gives the offsets the kernel slices with
  (``OUT[off[F_X]:off[F_X + 1]]``, the output size is the last offset), and
  :func:`out_views` the Python views by name.
* :class:`ShootIn` and :class:`NodeOut` are the named records (numba compiles namedtuples)
  that the integrators take instead of long positional argument lists.
"""
import math
from collections import namedtuple

import numpy as np

__all__ = ['OUT_FIELDS', 'out_fields', 'out_offsets', 'out_views', 'ShootIn', 'NodeOut',
           'Tangent', 'NY', 'NS', 'SCRATCH', 'tangent', 'tip_force_components', 'PackedTangent',
           'packed_view', 'TANGENT_ARRAYS', 'tangent_shapes', 'MOMENT_ROWS']

OUT_FIELDS = (
    ('backbone', ('n', 3)),         # base-curve points [m]
    ('rotations', ('n', 3, 3)),     # cross-section frames
    ('stretch', ('n',)),            # lambda_c
    ('s_curvature', ('n',)),        # kappa_s [1/m] (signed in the fixed plane, |kappa| free)
    ('axial_force', ('n',)),        # N [N]
    ('bend_plane_residual', ('n',)),  # section moment imbalance [N m]
    ('internal_moment', ('n', 3)),  # moment of the distal loads [N m]
    ('curvature', ('n', 2)),        # curvature vector in the cross-section frame [1/m]
    ('bend_angle', ('seg',)),       # theta_b per segment [rad]
    ('strains', ('n', 'a')),
    ('forces', ('n', 'a')),         # [N]
    ('stats', (4,)),                # min strain, max strain, out-of-domain count, max bpr
)
_INDEX = {name: i for i, (name, _shape) in enumerate(OUT_FIELDS)}
F_POS = _INDEX['backbone']
F_ROT = _INDEX['rotations']
F_LAM = _INDEX['stretch']
F_KAP = _INDEX['s_curvature']
F_NAX = _INDEX['axial_force']
F_BPR = _INDEX['bend_plane_residual']
F_MOM = _INDEX['internal_moment']
F_CURV = _INDEX['curvature']
F_THB = _INDEX['bend_angle']
F_STRAIN = _INDEX['strains']
F_FORCE = _INDEX['forces']
F_STATS = _INDEX['stats']


def out_fields(n: int, n_a: int, n_seg: int) -> tuple:
    """(name, start, stop, shape) of every :data:`OUT_FIELDS` entry, in buffer order."""
    dims = {'n': n, 'a': n_a, 'seg': n_seg}
    out, o = [], 0
    for name, spec in OUT_FIELDS:
        shape = tuple(dims[d] if isinstance(d, str) else d for d in spec)
        size = math.prod(shape)
        out.append((name, o, o + size, shape))
        o += size
    return tuple(out)


def out_offsets(n: int, n_a: int, n_seg: int) -> np.ndarray:
    """Offsets of every :data:`OUT_FIELDS` entry (length fields + 1; the last is the size)."""
    fields = out_fields(n, n_a, n_seg)
    return np.array([f[1] for f in fields] + [fields[-1][2]], np.int64)


def out_views(buf: np.ndarray, fields: tuple) -> dict:
    """Named, shaped views into a packed output buffer laid out by :func:`out_fields`."""
    return {name: buf[a:b].reshape(shape) for name, a, b, shape in fields}


def packed_view(index: dict, buf: np.ndarray, reg: np.ndarray, name: str) -> np.ndarray:
    """One named, shaped view into the packed outputs (``buf`` floats, ``reg`` regions),
    by ``index`` = ``CompiledArm.view_index``: what the solver and a state's arrays use."""
    a, b, shape = index[name]
    return (reg if name == 'regions' else buf[a:b]).reshape(shape)


#: Inputs of one shooting integration (arm geometry, law, pressures, loads on the grid).
ShootIn = namedtuple('ShootIn', [
    'n_m',          # base-moment unknowns: 1 planar, 2 fixed plane, 3 free plane
    'n_f',          # shape-dependent tip-force unknowns
    'free',         # free bend plane (the 3-D kernel)
    'law_id', 'lc', 'lo', 'hi',            # law kernel, coefficients, solver strain bounds
    'seg_a', 'ax', 'ay', 'aw', 'amaxs',     # actuator groups per segment, offsets [m], weights
    'p',            # group pressures [Pa]
    'seg_st', 'h',  # step offsets per segment, step lengths [m]
    'fa', 'fm', 'fb',                       # fixed distal force at step start, mid, end [N]
    'alpha',        # load fraction (continuation)
    'qm', 'qm_loc', 'f_loc',                # tip moment, follower moment, follower force
    'cab_t', 'cab_a',                       # cable tensions [N], anchors [m]
    'spatial',      # the arm has a bend plane to resolve
    'an',           # scratch: in-plane normal offsets per group
    'tg',           # a Tangent: forward sensitivities to integrate alongside (nd = 0: none)
    'scr',          # scratch: the integrators' states and frames (SCRATCH floats)
])

#: Per-node outputs written by an integration.
NodeOut = namedtuple('NodeOut', ['pos', 'rot', 'lam', 'kap', 'curv', 'mom', 'nax', 'thb'])


NY = 15     # free-plane state: p, e_x, e_y, e_z, M (3 each, base frame)
NS = 22     # fixed-plane segment tangents: dR_k (9), dp_k (3), dR_b (9), dtheta_b
#: Floats of ``ShootIn.scr``: the free kernel's state, stage state, four stages and six
#: 3-vectors (``_free.integrate_free``); the fixed plane's frames need fewer.
SCRATCH = 6 * NY + 18

#: Forward sensitivities of an integration (variational equations).  ``nd`` directions:
#: the first ``n_u`` are the shooting unknowns; each direction sets the state tangent it
#: starts from at the base (``Y0``, in the kernel's own rows: a base-moment unknown, or a
#: rotation of the base frame for the stability index), how the group pressures (``dP``),
#: the distal force (``dF``: constant along s, the tip force and the shape-dependent
#: tip-force unknowns) and those unknowns themselves (``dFV``) move.  The planar kernel
#: integrates its in-plane rows for the first ``n_in`` directions and its out-of-plane
#: rows (``_tangent_planar``) for the others.  Outputs: ``node`` (n, NY, nd) state
#: tangents at every node, ``dres`` (n_res, nd) of the shooting residual.  ``Y``, ``Yt``,
#: ``K``, ``dfp`` and ``S`` (the fixed plane's segment tangents, ``_tangent_fixed``) are
#: scratch.
Tangent = namedtuple('Tangent', ['nd', 'n_u', 'n_in', 'Y0', 'dP', 'dF', 'dFV', 'Y', 'Yt', 'K',
                                 'node', 'dres', 'dfp', 'S'])


def tip_force_components(n_f: int) -> tuple:
    """Base-frame components of the shape-dependent tip-force unknowns: (x, z) for a planar
    arm's two, (x, y, z) for three."""
    return (0, 2) if n_f == 2 else tuple(range(n_f))


#: The float buffer of a packed tangent: the :class:`Tangent` arrays in this order.
TANGENT_ARRAYS = ('Y0', 'dP', 'dF', 'dFV', 'Y', 'Yt', 'K', 'node', 'dres', 'dfp', 'S')
#: Rows of a base-moment unknown in each kernel's tangent state (planar: theta, x, z, M_y;
#: fixed plane: ``_tangent_fixed``; free plane: p, e_x, e_y, e_z, M), by ``n_m``.
MOMENT_ROWS = {1: (3,), 2: (3, 4), 3: (12, 13, 14)}


def tangent_shapes(nd: int, n_nodes: int, n_groups: int, n_res: int) -> tuple:
    """Shapes of :data:`TANGENT_ARRAYS` (``_entry.unpack_tangent`` slices the same way)."""
    return ((NY, nd), (n_groups, nd), (3, nd), (3, nd), (NY, nd), (NY, nd), (4, NY, nd),
            (n_nodes, NY, nd), (n_res, nd), (n_groups,), (NS, nd))


class PackedTangent:
    """A :class:`Tangent` for the kernel entry: its arrays are views (by the same names) of
    one float buffer ``buf``, described by the integer ``header`` (nd, n_u, n_groups,
    n_nodes, n_res, n_in).  Two arrays cross into the compiled code instead of a namedtuple
    of fourteen fields, whose dispatch costs ~3 us per call on the 2-core VM."""

    __slots__ = ('header', 'buf', 'nd', 'n_u', 'n_in') + TANGENT_ARRAYS

    def __init__(self, nd, n_u, n_nodes, n_groups, n_res, n_in=None):
        n_nodes = n_nodes if nd else 0
        n_in = nd if n_in is None else n_in
        self.n_in = n_in
        self.header = np.array([nd, n_u, n_groups, n_nodes, n_res, n_in], np.int64)
        shapes = tangent_shapes(nd, n_nodes, n_groups, n_res)
        self.buf = np.zeros(sum(math.prod(sh) for sh in shapes))
        self.nd, self.n_u, o = nd, n_u, 0
        for name, sh in zip(TANGENT_ARRAYS, shapes):
            size = math.prod(sh)
            setattr(self, name, self.buf[o:o + size].reshape(sh))
            o += size


def tangent(nd: int, n_u: int, n_nodes: int, n_groups: int, n_res: int, n_m: int = 3,
            n_f: int = 0, n_in: int = None) -> PackedTangent:
    """Zeroed tangent arrays (``nd = 0``: the no-sensitivity placeholder;
    ``n_nodes = 0``: the residual's tangents only, for exact Newton steps).  The first
    ``n_m`` directions are the base-moment unknowns of the ``n_m`` kernel (their ``Y0``
    rows, :data:`MOMENT_ROWS`); the next ``n_f`` the tip-force unknowns (each moves the
    distal force and itself).  ``n_in``: see :class:`Tangent` (default all)."""
    tg = PackedTangent(nd, n_u, n_nodes, n_groups, n_res, n_in)
    if nd:
        for d, row in enumerate(MOMENT_ROWS[n_m][:nd]):
            tg.Y0[row, d] = 1.0
        for i, comp in enumerate(tip_force_components(n_f)):
            tg.dF[comp, n_m + i] = tg.dFV[comp, n_m + i] = 1.0
    return tg
