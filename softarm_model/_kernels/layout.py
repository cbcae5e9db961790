# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The kernel interface as named data: one spec per packed block.

Every array that crosses into the compiled code is described here by a spec, a tuple of
(name, shape) whose sizes are numbers or symbols (``n`` nodes, ``st`` steps, ``seg``
segments, ``seg1`` = seg + 1, ``g`` actuator groups, ``a`` actuators, ``lc`` law
coefficients, ``cab`` cables, ``d`` tangent directions, ``res`` residual rows):

* :data:`INT_FIELDS` (the integer settings ``I``), :data:`GEOMETRY_FIELDS` (the arm's
  floats ``G``), :data:`LOAD_INT_FIELDS` and :data:`LOAD_FIELDS` (one load case, ``LI`` and
  ``LF``), :data:`OUT_FIELDS` (the float outputs) and :data:`TANGENT_FIELDS` (a
  :class:`PackedTangent`'s buffer).
* :func:`fields` resolves a spec for one arm into (name, start, stop, shape); :func:`pack`
  and :func:`unpack` build and read a block from it (``compile`` packs with them, the
  Python views read with them); :func:`offsets` gives the offsets the output kernel
  slices with (``OUT[off[F_X]:off[F_X + 1]]``).  The kernels read their inputs through
  ``entry.unpack_arm``, ``entry.unpack_loads`` and ``entry.unpack_tangent``, which
  ``test/kernels/test_kernels.py`` checks against these specs, block by block.
* :class:`ShootIn` and :class:`NodeOut` are the named records (numba compiles namedtuples)
  that the integrators take instead of long positional argument lists; :class:`ArmIn`
  and :class:`LoadIn` the unpacked input blocks.
* The status codes (``SH_*``) and the force law's coefficient layout (``LAW_*``,
  ``REGION_*``, ``MK_*``).
"""
import math
from collections import namedtuple

import numpy as np

__all__ = ['INT_FIELDS', 'GEOMETRY_FIELDS', 'LOAD_INT_FIELDS', 'LOAD_FIELDS', 'OUT_FIELDS',
           'TANGENT_FIELDS', 'fields', 'pack', 'unpack', 'offsets', 'out_fields',
           'out_offsets', 'out_views', 'ShootIn', 'NodeOut', 'ArmIn', 'LoadIn', 'Tangent',
           'NY', 'NS', 'SCRATCH', 'tangent', 'tip_force_components', 'PackedTangent',
           'packed_view', 'TANGENT_ARRAYS', 'tangent_shapes', 'MOMENT_ROWS']

#: The integer settings of a compiled arm (``CompiledArm.I``).
INT_FIELDS = (
    ('law_id', ()),                 # law kernel (LAW_*)
    ('spatial', ()),                # 1: the arm has a bend plane to resolve
    ('n_seg', ()), ('n_g', ()), ('n_st', ()), ('n_a', ()), ('n_lc', ()),
    ('seg_a', ('seg1',)),           # first actuator group of each segment (and the end)
    ('seg_st', ('seg1',)),          # first step of each segment
    ('seg_f', ('seg1',)),           # first actuator of each segment
    ('g_ch', ('g',)),               # channel of each actuator group
    ('a_ch', ('a',)),               # channel of each actuator
)
#: The floats of a compiled arm (``CompiledArm.G``).
GEOMETRY_FIELDS = (
    ('bounds', (4,)),               # solver strain bounds (lo, hi), law domain (lo, hi)
    ('lc', ('lc',)),                # law coefficients
    ('ax', ('g',)), ('ay', ('g',)),  # group offsets in the cross-section [m]
    ('aw', ('g',)),                 # actuators per group
    ('amaxs', ('seg',)),            # largest actuator offset per segment [m]
    ('h', ('st',)),                 # step lengths [m]
    ('fx', ('a',)), ('fy', ('a',)),  # actuator offsets [m]
)
#: The integer part of one load case (``CompiledLoads.LI``).
LOAD_INT_FIELDS = (
    ('n_f', ()),                    # shape-dependent tip-force unknowns
    ('n_cab', ()),                  # cables
)
#: The floats of one load case (``CompiledLoads.LF``).
LOAD_FIELDS = (
    ('fa', ('st', 3)), ('fm', ('st', 3)), ('fb', ('st', 3)),  # fixed distal force at step
                                                              # start, mid, end [N]
    ('qm', (3,)),                   # tip moment, base frame [N m]
    ('qm_loc', (3,)),               # follower tip moment, tip frame [N m]
    ('f_loc', (3,)),                # follower tip force, tip frame [N]
    ('cab_t', ('cab',)),            # cable tensions [N]
    ('cab_a', ('cab', 3)),          # cable anchors [m]
)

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


def fields(spec: tuple, dims: dict) -> tuple:
    """(name, start, stop, shape) of every entry of ``spec``, in buffer order, with the
    symbolic sizes taken from ``dims``."""
    out, o = [], 0
    for name, sym in spec:
        shape = tuple(dims[d] if isinstance(d, str) else d for d in sym)
        size = math.prod(shape)
        out.append((name, o, o + size, shape))
        o += size
    return tuple(out)


def offsets(spec: tuple, dims: dict) -> np.ndarray:
    """Start of every entry of ``spec`` and the block's size (length entries + 1)."""
    f = fields(spec, dims)
    return np.array([e[1] for e in f] + [f[-1][2]], np.int64)


def pack(spec: tuple, dims: dict, values: dict, dtype=float) -> np.ndarray:
    """One block laid out by ``spec``: ``values[name]`` (anything of the entry's size) in
    order.  A missing, extra or wrongly sized entry is a ValueError (a packing bug)."""
    f = fields(spec, dims)
    if set(values) != {e[0] for e in f}:
        raise ValueError(f'block entries {sorted(values)} != spec {[e[0] for e in f]}')
    buf = np.empty(f[-1][2] if f else 0, dtype)
    for name, a, b, shape in f:
        v = np.asarray(values[name], dtype).ravel()
        if v.size != b - a:
            raise ValueError(f'{name}: {v.size} values for shape {shape}')
        buf[a:b] = v
    return buf


def unpack(spec: tuple, dims: dict, buf: np.ndarray) -> dict:
    """Named, shaped views into a block laid out by ``spec`` (scalars as numbers)."""
    f = fields(spec, dims)
    if len(buf) != (f[-1][2] if f else 0):
        raise ValueError(f'block of {len(buf)} entries, spec needs {f[-1][2] if f else 0}')
    return {name: (buf[a] if shape == () else buf[a:b].reshape(shape))
            for name, a, b, shape in f}


def arm_dims(n_seg: int, n_g: int, n_st: int, n_a: int, n_lc: int) -> dict:
    """The symbolic sizes of an arm's blocks."""
    return {'seg': n_seg, 'seg1': n_seg + 1, 'g': n_g, 'st': n_st, 'n': n_st + 1, 'a': n_a,
            'lc': n_lc}


def out_fields(n: int, n_a: int, n_seg: int) -> tuple:
    """(name, start, stop, shape) of every :data:`OUT_FIELDS` entry, in buffer order."""
    return fields(OUT_FIELDS, {'n': n, 'a': n_a, 'seg': n_seg})


def out_offsets(n: int, n_a: int, n_seg: int) -> np.ndarray:
    """Offsets of every :data:`OUT_FIELDS` entry (length fields + 1; the last is the size)."""
    return offsets(OUT_FIELDS, {'n': n, 'a': n_a, 'seg': n_seg})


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

#: The arm blocks as the kernels read them (``entry.unpack_arm``): :data:`INT_FIELDS`, with
#: ``spatial`` a bool, then :data:`GEOMETRY_FIELDS` with ``bounds`` as four numbers.
ArmIn = namedtuple('ArmIn', [name for name, _ in INT_FIELDS]  # type: ignore[misc]
                   + ['lo', 'hi', 'dom_lo', 'dom_hi']
                   + [name for name, _ in GEOMETRY_FIELDS if name != 'bounds'])
#: One load case as the kernels read it (``entry.unpack_loads``).
LoadIn = namedtuple('LoadIn',  # type: ignore[misc]
                    [name for name, _ in LOAD_INT_FIELDS + LOAD_FIELDS])


NY = 15     # free-plane state: p, e_x, e_y, e_z, M (3 each, base frame)
NS = 22     # fixed-plane segment tangents: dR_k (9), dp_k (3), dR_b (9), dtheta_b
#: Floats of ``ShootIn.scr``: the free kernel's state, stage state, four stages and six
#: 3-vectors (``integrate_free.integrate_free``); the fixed plane's frames need fewer.
SCRATCH = 6 * NY + 18

#: Forward sensitivities of an integration (variational equations).  ``nd`` directions:
#: the first ``n_u`` are the shooting unknowns; each direction sets the state tangent it
#: starts from at the base (``Y0``, in the kernel's own rows: a base-moment unknown, or a
#: rotation of the base frame for the stability index), how the group pressures (``dP``),
#: the distal force (``dF``: constant along s, the tip force and the shape-dependent
#: tip-force unknowns) and those unknowns themselves (``dFV``) move.  The planar kernel
#: integrates its in-plane rows for the first ``n_in`` directions and its out-of-plane
#: rows (``tangent_planar``) for the others.  Outputs: ``node`` (n, NY, nd) state
#: tangents at every node, ``dres`` (n_res, nd) of the shooting residual.  ``Y``, ``Yt``,
#: ``K``, ``dfp`` and ``S`` (the fixed plane's segment tangents, ``tangent_fixed``) are
#: scratch.
Tangent = namedtuple('Tangent', ['nd', 'n_u', 'n_in', 'Y0', 'dP', 'dF', 'dFV', 'Y', 'Yt', 'K',
                                 'node', 'dres', 'dfp', 'S'])


def tip_force_components(n_f: int) -> tuple:
    """Base-frame components of the shape-dependent tip-force unknowns: (x, z) for a planar
    arm's two, (x, y, z) for three."""
    return (0, 2) if n_f == 2 else tuple(range(n_f))


#: The float buffer of a packed tangent: the :class:`Tangent` arrays in this order.
TANGENT_FIELDS = (
    ('Y0', ('NY', 'd')),            # state tangent at the base, per direction
    ('dP', ('g', 'd')),             # group pressures' motion
    ('dF', (3, 'd')),               # distal force's motion
    ('dFV', (3, 'd')),              # tip-force unknowns' motion
    ('Y', ('NY', 'd')), ('Yt', ('NY', 'd')), ('K', (4, 'NY', 'd')),   # RK4 scratch
    ('node', ('n', 'NY', 'd')),     # state tangents at every node (n = 0: not kept)
    ('dres', ('res', 'd')),         # the shooting residual's tangents
    ('dfp', ('g',)),                # scratch: dF/dP per group
    ('S', ('NS', 'd')),             # fixed-plane segment tangents
)
TANGENT_ARRAYS = tuple(name for name, _ in TANGENT_FIELDS)
#: Rows of a base-moment unknown in each kernel's tangent state (planar: theta, x, z, M_y;
#: fixed plane: ``tangent_fixed``; free plane: p, e_x, e_y, e_z, M), by ``n_m``.
MOMENT_ROWS = {1: (3,), 2: (3, 4), 3: (12, 13, 14)}


def tangent_shapes(nd: int, n_nodes: int, n_groups: int, n_res: int) -> tuple:
    """Shapes of :data:`TANGENT_FIELDS` (``entry.unpack_tangent`` slices the same way)."""
    dims = {'NY': NY, 'NS': NS, 'd': nd, 'g': n_groups, 'n': n_nodes, 'res': n_res}
    return tuple(f[3] for f in fields(TANGENT_FIELDS, dims))


class PackedTangent:
    """A :class:`Tangent` for the kernel entry: its arrays are views (by the same names) of
    one float buffer ``buf``, described by the integer ``header`` (nd, n_u, n_groups,
    n_nodes, n_res, n_in).  Two arrays cross into the compiled code instead of a namedtuple
    of fourteen fields, whose dispatch costs ~3 us per call on the 2-core VM."""

    __slots__ = ('header', 'buf', 'nd', 'n_u', 'n_in') + TANGENT_ARRAYS
    header: np.ndarray
    buf: np.ndarray
    Y0: np.ndarray
    dP: np.ndarray
    dF: np.ndarray
    dFV: np.ndarray
    Y: np.ndarray
    Yt: np.ndarray
    K: np.ndarray
    node: np.ndarray
    dres: np.ndarray
    dfp: np.ndarray
    S: np.ndarray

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
            n_f: int = 0, n_in: int | None = None) -> PackedTangent:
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


# Shooting status codes (what ``newton.shoot`` and ``entry.solve_packed`` return; the
# package-wide :class:`softarm_model.status.Status` names them).
SH_CONVERGED = 0
SH_LOCAL_FAIL = 1       # no section equilibrium at the starting guess
SH_MAX_ITER = 2
SH_STALLED = 3          # no descent even with a fresh Jacobian
SH_NONFINITE = 4
SH_SINGULAR = 5
SH_NOT_CONTRACTING = 6  # a direct step's Newton left the guess's neighbourhood (contract)
SH_REASONS = ('converged', 'no_section_equilibrium', 'iteration_limit', 'stalled',
              'non_finite', 'singular_jacobian', 'not_contracting')


# Law identifiers (dispatch in ``law.law_eval``).
LAW_MCKIBBEN = 0
LAW_LINEAR = 1

# Region codes (Appendix A, Fig. 4).
REGION_C = 0      # passive / pressurized compression below P_crit: F = F_C (A.1, A.7, A.10)
REGION_E = 1      # passive extension, P = 0 (A.2)
REGION_AR = 2     # actuation region (A.3)
REGION_PE = 3     # pressurized extension (A.5)
REGION_PC_A = 4   # pressurized compression above P_crit, strain >= eps_limit (A.8)
REGION_PC_B = 5   # pressurized compression above P_crit, strain < eps_limit (A.11, A.12)
REGION_LINEAR = 6  # linear-elastic law
REGION_NAMES = ('C', 'E', 'AR', 'PE', 'PC-A', 'PC-B', 'linear')

# McKibben coefficient layout.
MK_C = 0          # k_C,1..4 (A.1)
MK_E = 4          # k_E,1..3 (A.2)
MK_AR = 7         # k_AR,1..2 (A.3)
MK_FC = 9         # k_FC,1..4 (A.4), kPa
MK_PE = 13        # k_PE,1..3 (A.5)
MK_PCA = 16       # k_PC-A,1..2 (A.8)
MK_PCB1 = 18      # k_PC-B,1 (A.12)
MK_EPS_LIMIT = 19
MK_EPS_CRIT = 20
MK_PE_B = 21      # derived: k_PE,B from continuity with AR at zero strain (corrected A.6)
MK_PCB_B = 22     # derived: k_PC-B,B (A.13)
MK_PCRIT_B = 23   # derived: P_crit of PC-B, the PC-A critical pressure at eps_limit (kPa)
MK_SCALE = 24     # force scale (a lab's calibration of its actuators): F -> s F
MK_SIZE = 25

#: Scratch floats of ``maslov.maslov_index``.
MASLOV_SCRATCH = 6 * 6 + 6 * 3 + 6 * 6 + 3 * 3 * 4 + 6
