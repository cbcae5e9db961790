# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""External loads on an arm (Section 3.1 Eqs. 10-12, Section 4.3 Eqs. 29-30).

All vectors are in the arm base frame unless the name says ``_local`` (the tip plate's
frame, a follower load).  Forces in N, moments in N m, gravity in m/s^2, points in m.
Loads combine freely; the solver evaluates them on the deformed shape.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ._check import integer, real, vec3
from .errors import InputError

__all__ = ['Loads', 'Cable', 'PointForce', 'Friction', 'loads_from_mapping']


def _vec3(value, name: str) -> tuple:
    return vec3(value, name)


@dataclass(frozen=True)
class Cable:
    """A line from the tip to a fixed ``anchor`` [m] pulled with ``tension`` [N] (a pulley)."""

    tension: float
    anchor: tuple

    def __post_init__(self):
        object.__setattr__(self, 'tension', real(self.tension, 'Cable.tension', lo=0.0,
                                                 unit='N'))
        object.__setattr__(self, 'anchor', _vec3(self.anchor, 'Cable.anchor'))


@dataclass(frozen=True)
class PointForce:
    """A fixed-direction ``force`` [N] applied at plate ``plate`` (0 = base ... -1 = tip)."""

    plate: int
    force: tuple

    def __post_init__(self):
        object.__setattr__(self, 'plate', integer(self.plate, 'PointForce.plate', lo=-10 ** 6,
                                                  hi=10 ** 6))
        object.__setattr__(self, 'force', _vec3(self.force, 'PointForce.force'))


@dataclass(frozen=True)
class Friction:
    """Friction-equivalent tip load of Eq. 30: magnitude mu m g / 2 along ``direction``.

    ``direction`` (base frame, normalized here) should oppose the tip's motion;
    ``g`` [m/s^2] is the magnitude of gravity pressing the arm on its support.
    """

    mu: float
    direction: tuple
    g: float = 9.81

    def __post_init__(self):
        object.__setattr__(self, 'mu', real(self.mu, 'Friction.mu', lo=0.0))
        object.__setattr__(self, 'g', real(self.g, 'Friction.g', lo=0.0, unit='m/s^2'))
        d = np.asarray(_vec3(self.direction, 'Friction.direction'))
        n = np.linalg.norm(d)
        if n == 0.0:
            raise InputError('Friction.direction must be a non-zero vector')
        object.__setattr__(self, 'direction', tuple(float(x) for x in d / n))

    def tip_force(self, arm_mass: float) -> np.ndarray:
        """Equivalent tip force [N] for an arm of ``arm_mass`` [kg] (Eq. 30)."""
        return 0.5 * self.mu * arm_mass * self.g * np.asarray(self.direction)


#: A 3-vector as the public interface takes it (stored as a tuple of floats).
Vector = Sequence[float] | np.ndarray


@dataclass(frozen=True)
class Loads:
    """Every external load on the arm; the default is no load at all."""

    tip_force: Vector = (0.0, 0.0, 0.0)
    tip_moment: Vector = (0.0, 0.0, 0.0)
    tip_force_local: Vector = (0.0, 0.0, 0.0)
    tip_moment_local: Vector = (0.0, 0.0, 0.0)
    gravity: Vector | None = None
    cables: tuple = ()
    point_forces: tuple = ()
    friction: Friction | None = None

    def __post_init__(self):
        for name in ('tip_force', 'tip_moment', 'tip_force_local', 'tip_moment_local'):
            object.__setattr__(self, name, _vec3(getattr(self, name), f'Loads.{name}'))
        if self.gravity is not None:
            object.__setattr__(self, 'gravity', _vec3(self.gravity, 'Loads.gravity'))
        for name, kind in (('cables', Cable), ('point_forces', PointForce)):
            items = getattr(self, name)
            if not isinstance(items, (tuple, list)):
                raise InputError(f'Loads.{name} must be a tuple of {kind.__name__} (e.g. '
                                 f'({kind.__name__}(...),)), got {items!r}')
            items = tuple(items)
            bad = [x for x in items if not isinstance(x, kind)]
            if bad:
                raise InputError(f'Loads.{name} must hold {kind.__name__} items, got {bad[0]!r}')
            object.__setattr__(self, name, items)
        if self.friction is not None and not isinstance(self.friction, Friction):
            raise InputError(f'Loads.friction must be a Friction, got {self.friction!r}')

    @property
    def has_shape_dependent_force(self) -> bool:
        """True if a tip force depends on the tip pose (cables, follower force)."""
        return bool(self.cables) or any(self.tip_force_local)

    def is_unloaded(self, arm_mass: float) -> bool:
        """True if no load acts (zero forces and moments, no gravity on a massive arm)."""
        memo = self.__dict__.get('_unloaded_memo')     # immutable: the answer per mass
        if memo is not None and memo[0] == arm_mass:
            return memo[1]
        answer = self._is_unloaded(arm_mass)
        object.__setattr__(self, '_unloaded_memo', (arm_mass, answer))
        return answer

    def _is_unloaded(self, arm_mass: float) -> bool:
        grav = self.gravity is not None and any(self.gravity) and arm_mass > 0.0
        fric = self.friction is not None and self.friction.mu * arm_mass * self.friction.g > 0
        return not (any(self.tip_force) or any(self.tip_moment) or any(self.tip_force_local)
                    or any(self.tip_moment_local) or grav or fric
                    or any(c.tension > 0 for c in self.cables)
                    or any(any(p.force) for p in self.point_forces))

    def scaled(self, factor: float) -> Loads:
        """These loads with every force and moment (and gravity) multiplied by ``factor``."""
        f = float(factor)
        return Loads(
            tip_force=np.multiply(self.tip_force, f), tip_moment=np.multiply(self.tip_moment, f),
            tip_force_local=np.multiply(self.tip_force_local, f),
            tip_moment_local=np.multiply(self.tip_moment_local, f),
            gravity=None if self.gravity is None else np.multiply(self.gravity, f),
            cables=tuple(Cable(c.tension * f, c.anchor) for c in self.cables),
            point_forces=tuple(PointForce(p.plate, np.multiply(p.force, f))
                               for p in self.point_forces),
            friction=None if self.friction is None else Friction(
                self.friction.mu * f, self.friction.direction, self.friction.g))


def interpolate_loads(a: Loads, b: Loads, t: float, arm_mass: float = 0.0) -> Loads:
    """The loads ``(1 - t) a + t b`` (a path between two load cases, ``t`` in [0, 1]):
    vectors and gravity blend, cables and point forces of both act with scaled
    tensions and forces.  Friction blends its coefficient where both share a direction;
    otherwise each acts as its equivalent tip force (Eq. 30) on an arm of ``arm_mass``
    [kg]."""
    t = float(t)
    if t == 0.0:
        return a
    if t == 1.0:
        return b
    s = 1.0 - t

    def blend(x, y):
        return tuple(s * float(u) + t * float(v) for u, v in zip(x, y))
    ga, gb = a.gravity, b.gravity
    gravity = None if ga is None and gb is None else blend(ga or (0.0, 0.0, 0.0),
                                                          gb or (0.0, 0.0, 0.0))
    tip = np.asarray(blend(a.tip_force, b.tip_force))
    fa, fb = a.friction, b.friction
    friction = None
    if fa is not None and fb is not None and fa.direction == fb.direction and fa.g == fb.g:
        friction = Friction(s * fa.mu + t * fb.mu, fa.direction, fa.g)
    else:
        if fa is not None:
            tip = tip + s * fa.tip_force(arm_mass)
        if fb is not None:
            tip = tip + t * fb.tip_force(arm_mass)
    return Loads(tip_force=tuple(tip), tip_moment=blend(a.tip_moment, b.tip_moment),
                 tip_force_local=blend(a.tip_force_local, b.tip_force_local),
                 tip_moment_local=blend(a.tip_moment_local, b.tip_moment_local),
                 gravity=gravity,
                 cables=tuple(Cable(s * c.tension, c.anchor) for c in a.cables)
                 + tuple(Cable(t * c.tension, c.anchor) for c in b.cables),
                 point_forces=tuple(PointForce(q.plate, tuple(s * x for x in q.force))
                                    for q in a.point_forces)
                 + tuple(PointForce(q.plate, tuple(t * x for x in q.force))
                         for q in b.point_forces),
                 friction=friction)


_SCENE_KEYS = {'tip_force', 'tip_moment', 'tip_force_local', 'tip_moment_local', 'gravity',
               'cables', 'point_forces', 'friction', 'notes'}


def loads_from_mapping(data: Mapping | None, *, source: str = '<mapping>') -> Loads:
    """Build :class:`Loads` from a scene mapping (YAML).

    For example::

        gravity: [0, 0, -9.81]                  # m/s^2, base frame
        tip_force: [0, 0, -0.29]                # N, base frame
        cables: [{tension: 0.67, anchor: [-0.3, 0, 0.235]}]
        point_forces: [{plate: 3, force: [0.1, 0, 0]}]
        friction: {mu: 0.3, direction: [-1, 0, 0]}
    """
    from .errors import ConfigError
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(f'a scene must be a mapping of load names, got {data!r}; allowed '
                          f'keys: {sorted(_SCENE_KEYS)}', source=source)
    data = dict(data)
    for key in data:
        if key not in _SCENE_KEYS:
            raise ConfigError(f'unknown key {key!r}; allowed: {sorted(_SCENE_KEYS)}',
                              source=source, key=key)
    data.pop('notes', None)
    for key, kind, fields in (('cables', Cable, ('tension', 'anchor')),
                              ('point_forces', PointForce, ('plate', 'force'))):
        items = data.get(key)
        if items is None:
            data.pop(key, None)
            continue
        if not isinstance(items, (list, tuple)):
            raise ConfigError(f'must be a list of {{{", ".join(fields)}}}, got {items!r}',
                              source=source, key=key)
        built = []
        for i, item in enumerate(items):
            if not isinstance(item, Mapping) or set(item) != set(fields):
                raise ConfigError(f'must be a mapping with exactly the keys {list(fields)}, got '
                                  f'{item!r}', source=source, key=f'{key}[{i}]')
            try:
                built.append(kind(**item))
            except InputError as err:
                raise ConfigError(str(err), source=source, key=f'{key}[{i}]') from err
        data[key] = tuple(built)
    if data.get('friction') is not None:
        fr = data['friction']
        if not isinstance(fr, Mapping) or not {'mu', 'direction'} <= set(fr) <= {
                'mu', 'direction', 'g'}:
            raise ConfigError(f'must be {{mu, direction[, g]}}, got {fr!r}', source=source,
                              key='friction')
        try:
            data['friction'] = Friction(**fr)
        except InputError as err:
            raise ConfigError(str(err), source=source, key='friction') from err
    try:
        return Loads(**data)
    except InputError as err:
        raise ConfigError(str(err), source=source, key='loads') from err
