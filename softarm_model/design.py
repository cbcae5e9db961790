# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Arm designs: actuators, segments and arms as frozen, validated data (Section 2, Fig. 3).

Frames follow Fig. 3: the base frame sits at the base plate centre, z along the undeformed
arm, x toward actuator 1.  Cross-section positions are in m, masses in kg.
"""
from __future__ import annotations

import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._types import PathLike
from .actuators import ActuatorLaw, McKibbenLaw, law_from_mapping
from .channels import Calibration
from .errors import ConfigError
from .yamlio import load_yaml

__all__ = ['Actuator', 'Segment', 'Arm', 'load_arm', 'arm_from_mapping', 'bundled_arm_path',
           'BEND_PLANES']

_MIN_SPACING = 1e-6  # m: two actuators closer than this are coincident
BEND_PLANES = ('free', 'fixed')


@dataclass(frozen=True)
class Actuator:
    """One actuator passing through the cross-sections at (x, y) [m], driven by ``channel``."""

    x: float
    y: float
    channel: str


@dataclass(frozen=True)
class Segment:
    """A bending unit: actuators in parallel between plates (Section 2).

    ``plates`` are arc-length positions [m] from the segment base, base (0) and tip
    (``length``) included; ``plate_masses`` [kg] pair with them; ``mass`` [kg] is spread
    uniformly along the segment.
    """

    length: float
    actuators: tuple
    plates: tuple
    mass: float = 0.0
    plate_masses: tuple = ()

    def __post_init__(self):
        if not (math.isfinite(self.length) and self.length > 0.0):
            raise ConfigError(f'must be a finite length > 0 m, got {self.length!r}', key='length')
        if not (math.isfinite(self.mass) and self.mass >= 0.0):
            raise ConfigError(f'must be a finite mass >= 0 kg, got {self.mass!r}', key='mass')
        if not self.actuators:
            raise ConfigError('needs at least two actuators', key='actuators')
        pts = np.array([[a.x, a.y] for a in self.actuators], float)
        if not np.all(np.isfinite(pts)):
            raise ConfigError(f'actuator positions must be finite, got {pts.tolist()}',
                              key='actuators')
        if len(pts) < 2:
            raise ConfigError('needs at least two actuators to bend', key='actuators')
        d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)
        d[np.diag_indices(len(pts))] = np.inf
        if d.min() < _MIN_SPACING:
            i, j = np.unravel_index(np.argmin(d), d.shape)
            raise ConfigError(f'actuators {i + 1} and {j + 1} coincide at {pts[i].tolist()} m; '
                              'actuators must be distinct', key='actuators')
        plates = tuple(float(s) for s in self.plates)
        if not all(math.isfinite(v) for v in plates):
            raise ConfigError(f'plate positions must be finite, got {list(plates)}', key='plates')
        if (len(plates) < 2 or abs(plates[0]) > 1e-12 or abs(plates[-1] - self.length) > 1e-9
                or any(b <= a for a, b in zip(plates, plates[1:]))):
            raise ConfigError(f'plate positions must increase from 0 to length={self.length} m, '
                              f'got {list(plates)}', key='plates')
        object.__setattr__(self, 'plates', plates[:-1] + (self.length,))
        masses = tuple(float(m) for m in self.plate_masses) or (0.0,) * len(plates)
        if len(masses) != len(plates) or not all(math.isfinite(m) and m >= 0 for m in masses):
            raise ConfigError(f'needs {len(plates)} finite masses >= 0 kg (one per plate), '
                              f'got {list(self.plate_masses)}', key='plate_masses')
        object.__setattr__(self, 'plate_masses', masses)

    @property
    def positions(self) -> np.ndarray:
        """(n_actuators, 2) cross-section positions [m]."""
        return np.array([[a.x, a.y] for a in self.actuators], float)

    def is_mirror_symmetric(self) -> bool:
        """True if every actuator has a twin mirrored about the x-z plane on its channel."""
        keys = {(round(a.x, 9), round(a.y, 9), a.channel) for a in self.actuators}
        return all((round(a.x, 9), round(-a.y, 9), a.channel) in keys for a in self.actuators)

    def is_collinear(self) -> bool:
        """True if all actuators lie on one line (no spatial bend plane can be resolved)."""
        p = self.positions - self.positions.mean(axis=0)
        return np.linalg.svd(p, compute_uv=False)[-1] < _MIN_SPACING


@dataclass(frozen=True)
class Arm:
    """A chain of segments joined at plates, with one actuator law and named channels.

    ``planar`` arms bend in the x-z plane under in-plane loads (bend angle 0, Section 3.3);
    out-of-plane loads are solved in 3-D, where the actuators' y offsets give the
    out-of-plane stiffness, unless ``planar_only`` (the paper's assumption 4: drop them and
    warn).  ``bend_plane`` picks the spatial model: ``'free'`` (default) balances all three
    section equations (Eqs. 13-15) at every section, so the bend direction may turn along s;
    ``'fixed'`` is the paper's single bend plane per segment (assumption 4), which neglects
    the Eq. 15 residual along s.  ``channels`` fixes the order of pressure arrays.
    ``calibration``: a :class:`~softarm_model.channels.Calibration` of the pressure
    channels (measured -> model pressure) that the node and the replay apply to their
    inputs; :func:`~softarm_model.statics.solve` takes model pressures and ignores it.
    """

    name: str
    segments: tuple
    law: ActuatorLaw = field(default_factory=McKibbenLaw)
    planar: bool = True
    channels: tuple = ()
    bend_plane: str = 'free'
    planar_only: bool = False
    calibration: Calibration | None = None

    def __post_init__(self):
        if self.bend_plane not in BEND_PLANES:
            raise ConfigError(f'must be one of {list(BEND_PLANES)}, got {self.bend_plane!r}',
                              key='bend_plane')
        if not self.segments:
            raise ConfigError('needs at least one segment', key='segments')
        seen = []
        for seg in self.segments:
            for a in seg.actuators:
                if a.channel not in seen:
                    seen.append(a.channel)
        if self.channels:
            missing = [c for c in seen if c not in self.channels]
            if missing:
                raise ConfigError(f'actuators use channels {missing} not in channels '
                                  f'{list(self.channels)}', key='channels')
            dup = sorted({c for c in self.channels if self.channels.count(c) > 1})
            if dup:
                raise ConfigError(f'channel names must be distinct, {dup} repeated in '
                                  f'{list(self.channels)}', key='channels')
            unused = [c for c in self.channels if c not in seen]
            if unused:
                raise ConfigError(f'declared channels {unused} feed no actuator (actuators use '
                                  f'{seen})', key='channels')
        else:
            object.__setattr__(self, 'channels', tuple(seen))
        for k, seg in enumerate(self.segments):
            if self.planar and not seg.is_mirror_symmetric():
                raise ConfigError('planar arm needs every actuator mirrored about the x-z plane'
                                  ' on its channel (or planar: false)',
                                  key=f'segments[{k}].actuators')
            if not self.planar and seg.is_collinear():
                raise ConfigError('all actuators lie on one line: a spatial bend plane cannot '
                                  'be resolved; put the line on the x axis and use planar: true',
                                  key=f'segments[{k}].actuators')

    def __getstate__(self):
        state = dict(self.__dict__)
        state.pop('_compiled', None)        # solver arrays: rebuilt on demand, not pickled
        return state

    @property
    def length(self) -> float:
        """Total undeformed length [m]."""
        return float(sum(s.length for s in self.segments))

    @property
    def mass(self) -> float:
        """Total mass [kg], distributed plus plates."""
        return float(sum(s.mass + sum(s.plate_masses) for s in self.segments))

    @property
    def n_plates(self) -> int:
        """Plates in the arm (a segment's tip plate is the next segment's base plate)."""
        return 1 + sum(len(s.plates) - 1 for s in self.segments)

    @property
    def plate_s(self) -> np.ndarray:
        """Arc-length positions [m] of all plates from the arm base."""
        out, base = [0.0], 0.0
        for seg in self.segments:
            out.extend(base + s for s in seg.plates[1:])
            base += seg.length
        return np.array(out)


# --------------------------------------------------------------------------- YAML loading

_ARM_KEYS = {'name', 'actuator_law', 'planar', 'segments', 'channels', 'notes', 'bend_plane',
             'calibration'}
_SEG_KEYS = {'length', 'mass', 'plates', 'plate_mass', 'actuators', 'ring', 'pair', 'notes'}


def bundled_arm_path(name: str) -> Path:
    """Path of a bundled arm file (``config/arms/<name>.yaml``) in the source or share tree."""
    here = Path(__file__).resolve().parent
    share = Path('share') / 'softarm_ros' / 'config' / 'arms'
    prefixes = [Path(sys.prefix)] + [Path(p) for p in os.environ.get(
        'AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if len(here.parents) > 4:              # <prefix>/lib/pythonX.Y/site-packages/softarm_model
        prefixes.insert(0, here.parents[3])
    candidates = [here / 'arms', here.parent / 'config' / 'arms'] + [p / share for p in prefixes]
    for folder in candidates:
        path = folder / f'{name}.yaml'
        if path.is_file():
            return path
    names = sorted({p.stem for f in candidates if f.is_dir() for p in f.glob('*.yaml')})
    raise ConfigError(f'no bundled arm {name!r}; bundled: {names}', key='arm')


def load_arm(source: PathLike | Mapping[str, Any]) -> Arm:
    """Load an arm from a YAML path, a bundled arm name, or a mapping; validate it."""
    if isinstance(source, Mapping):
        return arm_from_mapping(source)
    path = Path(source)
    if not path.suffix and not path.exists():
        path = bundled_arm_path(str(source))
    data = load_yaml(path, what='arm file')
    if not isinstance(data, Mapping):
        raise ConfigError('top level must be a mapping', source=str(path))
    return arm_from_mapping(data, source=str(path))


MAX_PLATES = 1000            # per segment
MAX_ACTUATORS = 256         # per segment


def _number(value, source, key, *, positive=False, nonneg=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f'must be a number, got {value!r}', source=source, key=key)
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0) or (nonneg and v < 0):
        what = '> 0' if positive else '>= 0' if nonneg else 'finite'
        raise ConfigError(f'must be {what}, got {value!r}', source=source, key=key)
    return v


def _count(value, source, key, lo, hi) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(f'must be an integer in [{lo}, {hi}], got {value!r}', source=source,
                          key=key)
    return value


def _list(value, source, key, what, *, n=None) -> list:
    """A YAML list (not a string, a mapping or a scalar), of length ``n`` if given."""
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f'must be a list of {what}, got {value!r}', source=source, key=key)
    if n is not None and len(value) != n:
        raise ConfigError(f'needs {n} {what}, got {len(value)}: {value!r}', source=source,
                          key=key)
    return list(value)


def _channel(value, source, key) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(f'must be a channel name (a non-empty string), got {value!r}',
                          source=source, key=key)
    return value


def _channels(value, source, key, n=None) -> list:
    out = [_channel(c, source, f'{key}[{i}]')
           for i, c in enumerate(_list(value, source, key, 'channel names', n=n))]
    dup = sorted({c for c in out if out.count(c) > 1})
    if dup:
        raise ConfigError(f'channel names must be distinct, {dup} repeated in {out}',
                          source=source, key=key)
    return out


def _check_keys(data: Mapping, allowed, source, key):
    if not isinstance(data, Mapping):
        raise ConfigError(f'must be a mapping, got {data!r}', source=source, key=key)
    for k in data:
        if k not in allowed:
            raise ConfigError(f'unknown key {k!r}; allowed: {sorted(allowed)}',
                              source=source, key=f'{key}.{k}' if key else str(k))


def _layout(seg: Mapping, source: str, key: str) -> list:
    given = [k for k in ('actuators', 'ring', 'pair') if k in seg]
    if len(given) != 1:
        raise ConfigError(f'give exactly one of actuators, ring, pair; got {given}',
                          source=source, key=key)
    if 'ring' in seg:
        ring = seg['ring']
        _check_keys(ring, {'radius', 'count', 'channels', 'start_deg'}, source, key + '.ring')
        r = _number(ring.get('radius'), source, key + '.ring.radius', positive=True)
        n = _count(ring.get('count', 6), source, key + '.ring.count', 3, MAX_ACTUATORS)
        chans = _channels(ring.get('channels', [f'a{i + 1}' for i in range(n)]), source,
                          key + '.ring.channels', n)
        t0 = math.radians(_number(ring.get('start_deg', 0.0), source, key + '.ring.start_deg'))
        return [Actuator(r * math.cos(t0 + 2 * math.pi * i / n),
                         r * math.sin(t0 + 2 * math.pi * i / n), chans[i])
                for i in range(n)]
    if 'pair' in seg:
        pair = seg['pair']
        _check_keys(pair, {'width', 'y', 'channels'}, source, key + '.pair')
        w = _number(pair.get('width'), source, key + '.pair.width', positive=True)
        ys = [_number(y, source, f'{key}.pair.y[{i}]') for i, y in enumerate(_list(
            pair.get('y', [0.0]), source, key + '.pair.y', 'y offsets in m, e.g. [0.0035, '
            '-0.0035]'))]
        if not ys or len(ys) > MAX_ACTUATORS // 2:
            raise ConfigError(f'needs 1 to {MAX_ACTUATORS // 2} y offsets, got {ys}',
                              source=source, key=key + '.pair.y')
        chans = _channels(pair.get('channels', ['left', 'right']), source,
                          key + '.pair.channels', 2)
        return [Actuator(sx * w / 2, y, ch)
                for sx, ch in ((1.0, chans[1]), (-1.0, chans[0])) for y in ys]
    acts = _list(seg['actuators'], source, key + '.actuators', '{x, y, channel}')
    if len(acts) > MAX_ACTUATORS:
        raise ConfigError(f'at most {MAX_ACTUATORS} actuators, got {len(acts)}', source=source,
                          key=key + '.actuators')
    out = []
    for i, a in enumerate(acts):
        k = f'{key}.actuators[{i}]'
        _check_keys(a, {'x', 'y', 'channel'}, source, k)
        if 'channel' not in a:
            raise ConfigError('missing channel name', source=source, key=k + '.channel')
        out.append(Actuator(_number(a.get('x'), source, k + '.x'),
                            _number(a.get('y'), source, k + '.y'),
                            _channel(a['channel'], source, k + '.channel')))
    return out


def _segment(seg: Mapping, source: str, key: str) -> Segment:
    _check_keys(seg, _SEG_KEYS, source, key)
    length = _number(seg.get('length'), source, key + '.length', positive=True)
    plates = seg.get('plates', 2)
    if isinstance(plates, int) and not isinstance(plates, bool):
        plates = np.linspace(0.0, length, _count(plates, source, key + '.plates', 2,
                                                 MAX_PLATES)).tolist()
    elif isinstance(plates, (list, tuple)):
        if not 2 <= len(plates) <= MAX_PLATES:
            raise ConfigError(f'needs 2 to {MAX_PLATES} plate positions, got {len(plates)}',
                              source=source, key=key + '.plates')
        plates = [_number(v, source, f'{key}.plates[{i}]', nonneg=True)
                  for i, v in enumerate(plates)]
    else:
        raise ConfigError(f'must be a count (an integer >= 2) or a list of positions in m, '
                          f'got {plates!r}', source=source, key=key + '.plates')
    pm = seg.get('plate_mass', 0.0)
    if isinstance(pm, (list, tuple)):
        pm = [_number(v, source, f'{key}.plate_mass[{i}]', nonneg=True)
              for i, v in enumerate(pm)]
    else:
        pm = [_number(pm, source, key + '.plate_mass', nonneg=True)] * len(plates)
    if 'notes' in seg and not isinstance(seg['notes'], str):
        raise ConfigError(f'must be text, got {seg["notes"]!r}', source=source,
                          key=key + '.notes')
    try:
        return Segment(length=length, actuators=tuple(_layout(seg, source, key)),
                       plates=tuple(plates),
                       mass=_number(seg.get('mass', 0.0), source, key + '.mass', nonneg=True),
                       plate_masses=tuple(pm))
    except ConfigError as err:
        if err.key.startswith(key):             # raised here, already placed
            raise
        raise ConfigError(err.detail, source=source, key=f'{key}.{err.key}') from err


def arm_from_mapping(data: Mapping[str, Any], *, source: str = '<mapping>') -> Arm:
    """Build and validate an :class:`Arm` from the YAML schema (see README)."""
    _check_keys(data, _ARM_KEYS, source, '')
    segs = data.get('segments')
    if not isinstance(segs, (list, tuple)) or not segs:
        raise ConfigError(f'must be a non-empty list of segments, got {segs!r}', source=source,
                          key='segments')
    name = data.get('name', Path(source).stem)
    if not isinstance(name, str) or not name:
        raise ConfigError(f'must be a non-empty string, got {name!r}', source=source, key='name')
    if 'notes' in data and not isinstance(data['notes'], str):
        raise ConfigError(f'must be text, got {data["notes"]!r}', source=source, key='notes')
    law_spec = data.get('actuator_law')
    if law_spec is not None and not isinstance(law_spec, Mapping):
        raise ConfigError(f'must be a mapping such as {{type: mckibben}} or {{type: '
                          f'linear_elastic, stiffness: 30.0}}, got {law_spec!r}', source=source,
                          key='actuator_law')
    segments = tuple(_segment(s, source, f'segments[{k}]') for k, s in enumerate(segs))
    law = law_from_mapping(data.get('actuator_law'), source=source)
    planar = data.get('planar', 'auto')
    planar_only = planar is True
    bend_plane = data.get('bend_plane', 'free')
    if bend_plane not in BEND_PLANES:
        raise ConfigError(f'must be one of {list(BEND_PLANES)}, got {bend_plane!r}',
                          source=source, key='bend_plane')
    if planar == 'auto':
        planar = all(s.is_mirror_symmetric() for s in segments)
    elif not isinstance(planar, bool):
        raise ConfigError(f'must be true, false or auto, got {planar!r}', source=source,
                          key='planar')
    channels = tuple(_channels(data['channels'], source, 'channels')) if 'channels' in data \
        else ()
    try:
        arm = Arm(name=name, segments=segments, law=law,
                  planar=planar, channels=channels, bend_plane=bend_plane,
                  planar_only=planar_only)
    except ConfigError as err:
        raise ConfigError(err.detail, source=source, key=err.key) from err
    if data.get('calibration') is not None:
        from dataclasses import replace
        arm = replace(arm, calibration=Calibration.from_mapping(data['calibration'],
                                                                arm.channels, source))
    return arm
