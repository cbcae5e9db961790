# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The solved arm shape: immutable arrays plus the solver's diagnostics (OptimizeResult-like)."""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from ._kernels.layout import packed_view
from .actuators import REGION_NAMES
from .kinematics import bend_direction, rotation_to_quaternion
from .status import Status

if TYPE_CHECKING:
    from .loads import Loads
    from .sensitivity import Sensitivities
    from .stability import Stability

__all__ = ['ArmState', 'Validity']


@dataclass(frozen=True)
class Validity:
    """How far the solution trusts the model's assumptions.

    ``in_domain`` is False where a pressure or an actuator strain leaves the characterized
    domain of the law (counts in ``out_of_domain``); ``bend_plane_residual`` [N m] is the
    largest Eq. 15 imbalance along s that the single-bend-plane assumption neglects;
    ``out_of_plane_load`` [N or N m] is the largest load component a planar arm ignored.
    """

    in_domain: bool = True
    out_of_domain: int = 0
    max_strain: float = 0.0
    min_strain: float = 0.0
    bend_plane_residual: float = 0.0
    out_of_plane_load: float = 0.0

    @classmethod
    def _build(cls, in_domain, out_of_domain, max_strain, min_strain, bend_plane_residual,
               out_of_plane_load) -> Validity:
        """The solver's constructor (every field, in order, one step; see ArmState._adopt)."""
        obj = object.__new__(cls)
        object.__setattr__(obj, '__dict__', {
            'in_domain': in_domain, 'out_of_domain': out_of_domain, 'max_strain': max_strain,
            'min_strain': min_strain, 'bend_plane_residual': bend_plane_residual,
            'out_of_plane_load': out_of_plane_load})
        return obj


@dataclass(frozen=True, eq=False)
class ArmState:
    """Equilibrium shape of an arm, in the arm base frame (SI units).

    Per node along the arm (``s`` [m], base to tip): ``backbone`` (n, 3) [m] base-curve
    points, ``rotations`` (n, 3, 3) cross-section frames, ``stretch`` lambda_c,
    ``s_curvature`` kappa_s = d theta / ds [1/m] (Eq. 1), ``internal_moment`` (n, 3) [N m] of
    the distal loads, ``axial_force`` [N]; per node and actuator ``strains``, ``forces`` [N]
    and ``regions`` (codes, see :data:`REGION_NAMES`); an actuator that does not cross a
    node's section (another segment's) has strain and force 0 and region -1, see
    :attr:`actuator_mask`.  A converged state holds no NaN.
    ``curvature`` (n, 2) [1/m] is the curvature vector (kappa_x, kappa_y) in the
    cross-section frame; in the free bend plane ``s_curvature`` is its magnitude.
    Per segment ``bend_angle`` theta_b [rad] (at the segment base) and ``segment_nodes``
    (its base node).  ``bend_plane``: ``'planar'`` (the 2-D path), ``'fixed'`` (the paper's
    single bend plane) or ``'free'`` (all three section equations at every section).
    ``start``: ``'cold'`` or ``'warm'``.  ``stability``: a
    :class:`~softarm_model.Stability` (``stable``, ``stability_index``: the unstable
    directions of the energy's second variation, counted by conjugate points).
    ``snapped`` is True where the followed branch lost its stability and the arm snapped
    to another equilibrium; ``snaps`` holds one :class:`~softarm_model.SnapEvent` each
    (where, from which tip to which, fold or bifurcation, in or out of the plane).  ``branch``:
    ``'unchecked'``, ``'unique'`` or ``'multiple'`` (``solve(..., check_branch=True)``: the
    cold path ends elsewhere, at ``alternate_tip`` [m], or at a fold when that is None).
    ``sensitivities`` (``solve(..., sensitivities=True)``): first derivatives in the
    pressures and the tip force, also as ``tip_jacobian`` and friends.  ``loads``: the
    :class:`~softarm_model.Loads` it was solved under.  ``unknowns_slope`` (n_unknowns,
    n_channels): a secant estimate of d(shooting_unknowns)/d(pressures) [N m/Pa, N/Pa]
    along a warm-started sequence under one load (Broyden's update of consecutive
    states); the next warm start predicts its unknowns with it.
    Solver diagnostics: ``converged``, ``status`` (:class:`~softarm_model.Status`:
    ``CONVERGED`` or why not) and ``message`` (``'converged'``, or the reason and where,
    ``'load_beyond_capacity (equilibrium followed to 81.0 % ...)'``), ``residual``
    (scaled, N), ``iterations``,
    ``evaluations`` (integrations of the arm), ``method`` (the path that computed it) and
    ``warnings``.  The per-node arrays are views into the state's own output buffers, made
    on first access (a solve that reads only the tip pays for no others).
    """

    converged: bool
    method: str
    residual: float
    iterations: int
    evaluations: int
    status: Status
    message: str
    pressures: np.ndarray
    s: np.ndarray
    backbone: np.ndarray
    rotations: np.ndarray
    stretch: np.ndarray
    s_curvature: np.ndarray
    internal_moment: np.ndarray
    axial_force: np.ndarray
    bend_angle: np.ndarray
    strains: np.ndarray
    forces: np.ndarray
    regions: np.ndarray
    curvature: np.ndarray
    plate_index: np.ndarray
    segment_nodes: np.ndarray
    validity: Validity = field(default_factory=Validity)
    warnings: tuple = ()
    shooting_unknowns: np.ndarray | None = None
    jacobian: np.ndarray | None = field(default=None, repr=False)
    arm_name: str = ''
    bend_plane: str = 'planar'
    start: str = 'cold'
    snapped: bool = False
    branch: str = 'unchecked'
    alternate_tip: np.ndarray | None = None
    sensitivities: Sensitivities | None = field(default=None, repr=False)
    loads: Loads | None = field(default=None, repr=False)
    unknowns_slope: np.ndarray | None = field(default=None, repr=False)
    stability: Stability | None = None
    snaps: tuple = ()

    @classmethod
    def _build(cls, **values) -> ArmState:
        """The solver's constructor: every field given (checked), set in one step instead of
        the frozen ``__init__``'s one ``object.__setattr__`` per field (7 us of a 50 us
        unloaded solve on the 2-core VM)."""
        obj = object.__new__(cls)
        if len(values) != len(_FIELD_NAMES):
            missing = sorted(set(_FIELD_NAMES) - set(values))
            raise TypeError(f'ArmState._build: missing fields {missing}')
        obj.__dict__.update(values)
        return obj

    @classmethod
    def _adopt(cls, values: dict) -> ArmState:
        """The solver's constructor: the state takes over ``values``, a dict of every field
        but the arrays of :data:`_VIEW_FIELDS`, plus ``'_packed'``: (``view_index``, float
        buffer, region buffer) of its compiled arm's outputs.  Those arrays are made on first
        access (:meth:`__getattr__`): a dict literal costs a fifth of 35 keyword arguments,
        and the eleven views half of what is left (an unloaded solve read whole)."""
        if len(values) != _N_ADOPT or '_packed' not in values:
            missing = sorted(set(_FIELD_NAMES) - _VIEW_FIELDS - set(values))
            raise TypeError(f'ArmState._adopt: missing fields {missing} or _packed')
        obj = object.__new__(cls)
        object.__setattr__(obj, '__dict__', values)
        return obj

    def __getattr__(self, name):
        # Called only where the normal lookup fails: an array field not made yet.
        packed = self.__dict__.get('_packed') if name in _VIEW_FIELDS else None
        if packed is None:
            prop = getattr(type(self), name, None)
            if isinstance(prop, (property, cached_property)):
                return prop.__get__(self, type(self))   # raises the property's own error
            raise AttributeError(f'{type(self).__name__!r} object has no attribute {name!r}')
        view = packed_view(*packed, name)
        self.__dict__[name] = view
        return view

    def _replace(self, **changes) -> ArmState:
        """``dataclasses.replace`` for the solver's own fields (no cached properties are
        carried over; arrays not made yet stay so), without the frozen ``__init__``."""
        unknown = set(changes) - set(_FIELD_NAMES)
        if unknown:
            raise TypeError(f'ArmState._replace: unknown fields {sorted(unknown)}')
        own = self.__dict__
        if '_packed' not in own:
            values = {name: getattr(self, name) for name in _FIELD_NAMES}
            values.update(changes)
            return ArmState._build(**values)
        values = {name: own[name] for name in _FIELD_NAMES if name not in _VIEW_FIELDS}
        values['_packed'] = own['_packed']
        values.update({k: v for k, v in changes.items() if k not in _VIEW_FIELDS})
        obj = ArmState._adopt(values)
        for name in _VIEW_FIELDS:                   # made already, or given
            if name in changes or name in own:
                obj.__dict__[name] = changes.get(name, own.get(name))
        return obj

    @property
    def failure(self) -> str | None:
        """None where the solve converged, else :attr:`message`.

        Deprecated: read :attr:`status` (and :attr:`message`); ``failure`` stays for one
        release."""
        return None if self.status is Status.CONVERGED else self.message

    @property
    def stable(self) -> bool | None:
        """True where the equilibrium is stable (stability index 0), False where it is not,
        None where it was not assessed (:class:`~softarm_model.Stability`)."""
        return None if self.stability is None else self.stability.stable

    @property
    def stability_index(self) -> int | None:
        """Unstable directions of the second variation of the energy (0: stable; None:
        not assessed)."""
        return None if self.stability is None else self.stability.index

    def _sens(self):
        if self.sensitivities is None:
            if not self.converged:
                raise AttributeError(f'no sensitivities: the solve did not converge '
                                     f'({self.message})')
            raise AttributeError('no sensitivities: solve(..., sensitivities=True)')
        return self.sensitivities

    @property
    def tip_jacobian(self) -> np.ndarray:
        """(3, n_channels) d(tip position)/d(pressure) [m/Pa]; needs
        ``solve(..., sensitivities=True)`` (see :class:`~softarm_model.Sensitivities`)."""
        return self._sens().tip

    @property
    def plate_jacobian(self) -> np.ndarray:
        """(n_plates, 3, n_channels) d(plate positions)/d(pressure) [m/Pa]."""
        return self._sens().plates

    @property
    def tip_force_jacobian(self) -> np.ndarray:
        """(3, 3) d(tip position)/d(tip force) [m/N] (``Loads.tip_force``)."""
        return self._sens().tip_force

    @property
    def plate_force_jacobian(self) -> np.ndarray:
        """(n_plates, 3, 3) d(plate positions)/d(tip force) [m/N]."""
        return self._sens().plates_force

    @property
    def tip_position(self) -> np.ndarray:
        """(3,) tip plate centre [m]."""
        return self.backbone[-1]

    @property
    def plate_positions(self) -> np.ndarray:
        """(n_plates, 3) plate centres [m], base plate first."""
        return self.backbone[self.plate_index]

    @cached_property
    def plate_poses(self) -> np.ndarray:
        """(n_plates, 7) plate poses ``x y z qx qy qz qw`` [m], base plate first."""
        quat = rotation_to_quaternion(self.rotations[self.plate_index])
        return np.concatenate([self.plate_positions, quat], axis=1)

    @property
    def tip_rotation(self) -> np.ndarray:
        """(3, 3) tip plate frame in the base frame."""
        return self.rotations[-1]

    @property
    def base_curvature(self) -> np.ndarray:
        """kappa_c = kappa_s / lambda_c [1/m] per node (Eq. 1)."""
        return self.s_curvature / self.stretch

    @property
    def bend_direction(self) -> np.ndarray:
        """Bend direction [rad] per segment: theta_b flipped by pi where curvature < 0."""
        return bend_direction(self.bend_angle, self.s_curvature[self.segment_nodes])

    @property
    def node_bend_direction(self) -> np.ndarray:
        """Bend direction [rad] per node: atan2(kappa_y, kappa_x) in the cross-section frame
        (whose x axis is actuator 1's direction carried along without twist)."""
        return np.arctan2(self.curvature[:, 1], self.curvature[:, 0])

    @property
    def segment_bend_direction(self) -> np.ndarray:
        """(n_segments, 2) bend direction [rad] at each segment's base and tip node."""
        tips = np.append(self.segment_nodes[1:], len(self.s) - 1)
        d = self.node_bend_direction
        return np.column_stack([d[self.segment_nodes], d[tips]])

    @property
    def actuator_mask(self) -> np.ndarray:
        """(n, n_actuators) bool: the actuator crosses the node's section (its segment)."""
        return self.regions >= 0

    @property
    def region_names(self) -> np.ndarray:
        """Region names per node and actuator ('' off the node's segment)."""
        names = np.asarray(REGION_NAMES + ('',), dtype=object)
        return names[np.where(self.regions < 0, len(REGION_NAMES), self.regions)]

    def __bool__(self) -> bool:
        return bool(self.converged)


_FIELD_NAMES = tuple(f.name for f in fields(ArmState))
#: A solved state's per-node arrays: views into its packed outputs, made on first access.
_VIEW_FIELDS = frozenset({'backbone', 'rotations', 'stretch', 's_curvature', 'internal_moment',
                          'axial_force', 'bend_angle', 'strains', 'forces', 'regions',
                          'curvature'})
_N_ADOPT = len(_FIELD_NAMES) - len(_VIEW_FIELDS) + 1
