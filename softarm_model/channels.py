# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Pressure channels: the calibrated map from measured to model pressure an arm carries.

Per channel, ``p_model = max(0, gain * lag(p_measured) + offset_pa)`` where ``lag`` is a
first-order filter with a rise and a fall time constant (the inflation lag behind the
paper's mid-pressure errors, Fig. 7), applied to the measured series before solving.
:class:`Calibration` is the immutable block an arm file carries (``calibration:``,
read by :mod:`softarm_model.design`); :class:`LagFilter` is its streaming form for a live
input stage, :func:`lag_filter` its form for a series.  Fitting one to a log is
:func:`softarm_model.calibration.fit`.
"""
from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ._types import ArrayLike
from .errors import ConfigError, InputError

__all__ = ['ChannelCalibration', 'Calibration', 'LagFilter', 'lag_filter', 'BOUNDS']

#: Allowed range of each channel parameter ([Pa], gain 1, [s]).
BOUNDS = {'offset_pa': (-30e3, 30e3), 'gain': (0.5, 2.0), 'lag_rise_s': (0.0, 10.0),
          'lag_fall_s': (0.0, 10.0)}


@dataclass(frozen=True)
class ChannelCalibration:
    """One channel: ``p_model = max(0, gain * lag(p) + offset_pa)`` [Pa, s]."""

    offset_pa: float = 0.0
    gain: float = 1.0
    lag_rise_s: float = 0.0
    lag_fall_s: float = 0.0

    def __post_init__(self):
        for name, (lo, hi) in BOUNDS.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (
                    math.isfinite(v) and lo <= v <= hi):
                raise InputError(f'{name}={v!r} must be a number in [{lo:g}, {hi:g}]')


@dataclass(frozen=True)
class Calibration:
    """Per-channel calibrations, by channel name (absent channels: identity), and the
    model error left on the fit's held-out samples, ``model_position_sigma_m`` [m] per
    axis (None: not known): the floor that, added to the predicted pressure noise and the
    motion capture's, puts 95 % of the held-out tips inside their 95 % ellipsoids
    (``softarm-calibrate``); the node's tip covariance floor."""

    channels: tuple = ()          # ((name, ChannelCalibration), ...)
    model_position_sigma_m: float | None = None

    def __post_init__(self):
        r = self.model_position_sigma_m
        if r is not None and (isinstance(r, bool) or not isinstance(r, numbers.Real)
                              or not (math.isfinite(r) and 0.0 <= r <= 1.0)):
            raise InputError(f'model_position_sigma_m={r!r} must be a number in [0, 1] m')

    def channel(self, name: str) -> ChannelCalibration:
        return dict(self.channels).get(name, ChannelCalibration())

    @property
    def has_lag(self) -> bool:
        return any(c.lag_rise_s > 0 or c.lag_fall_s > 0 for _n, c in self.channels)

    def to_mapping(self) -> dict:
        """The ``calibration:`` block of an arm file."""
        out = {}
        for name, c in self.channels:
            d = {'offset_pa': float(c.offset_pa), 'gain': float(c.gain)}
            if c.lag_rise_s or c.lag_fall_s:
                d.update(lag_rise_s=float(c.lag_rise_s), lag_fall_s=float(c.lag_fall_s))
            out[name] = d
        block: dict = {'channels': out}
        if self.model_position_sigma_m is not None:
            block['model_error'] = {'position_sigma_m': float(self.model_position_sigma_m)}
        return block

    @classmethod
    def from_mapping(cls, data: Mapping, channels: Sequence[str],
                     source: str = '<mapping>') -> Calibration:
        """Validated ``calibration:`` block; errors name the source and the key."""
        if not isinstance(data, Mapping) or set(data) - {'channels', 'model_error'}:
            raise ConfigError(f'calibration must be a mapping with the keys channels and '
                              f'(optional) model_error, got {data!r}', source=source,
                              key='calibration')
        error = data.get('model_error')
        if error is not None and (not isinstance(error, Mapping)
                                  or set(error) != {'position_sigma_m'}):
            raise ConfigError(f'allowed keys: [\'position_sigma_m\']; got {error!r}',
                              source=source, key='calibration.model_error')
        chans = data.get('channels')
        chans = {} if chans is None else chans
        if not isinstance(chans, Mapping):
            raise ConfigError('calibration.channels must map channel -> {offset_pa, gain, '
                              'lag_rise_s, lag_fall_s}', source=source,
                              key='calibration.channels')
        out = []
        for name, block in chans.items():
            key = f'calibration.channels.{name}'
            if name not in channels:
                raise ConfigError(f'unknown channel {name!r}; allowed: {list(channels)}',
                                  source=source, key=key)
            if not isinstance(block, Mapping) or set(block) - set(BOUNDS):
                raise ConfigError(f'allowed keys: {sorted(BOUNDS)}; got {block!r}',
                                  source=source, key=key)
            for field_name, value in block.items():        # name the field that is wrong
                try:
                    ChannelCalibration(**{field_name: value})
                except InputError as err:
                    raise ConfigError(str(err), source=source,
                                      key=f'{key}.{field_name}') from err
            out.append((name, ChannelCalibration(**dict(block))))
        try:
            return cls(tuple(out), None if error is None else error['position_sigma_m'])
        except InputError as err:
            raise ConfigError(str(err), source=source,
                              key='calibration.model_error.position_sigma_m') from err

    def apply(self, t_s: np.ndarray, series: np.ndarray, names: Sequence[str]) -> np.ndarray:
        """Model pressures [Pa] of a measured series (n, n_channels) at times ``t_s``."""
        series = np.asarray(series, float)
        out = np.empty_like(series)
        for k, name in enumerate(names):
            c = self.channel(name)
            x = lag_filter(t_s, series[:, k], c.lag_rise_s, c.lag_fall_s)
            out[:, k] = np.maximum(c.gain * x + c.offset_pa, 0.0)
        return out


def _lag_step(prev: float, x: float, dt: float, tau_rise: float, tau_fall: float) -> float:
    """One step of the first-order lag over ``dt`` >= 0 [s] (exact for a held input)."""
    tau = tau_rise if x > prev else tau_fall
    if tau <= 0:
        return x
    return prev + (1.0 - math.exp(-dt / tau)) * (x - prev)


def lag_filter(t_s: ArrayLike, x: ArrayLike, tau_rise: float, tau_fall: float) -> np.ndarray:
    """First-order lag of ``x`` (exact for inputs held between samples), faster time
    constant ``tau_rise`` [s] while the input is above the output.  0: no lag.

    Stamps need not increase: the filter's clock is the newest stamp seen so far, so a
    sample whose stamp is not newer is a step of zero duration (with a lag it leaves the
    output where it is; without one the output is the sample).  A non-finite sample is
    passed through and leaves the state unchanged.  :class:`LagFilter` is the same rule
    one message at a time.
    """
    x = np.asarray(x, float)
    if tau_rise <= 0 and tau_fall <= 0:
        return x.copy()
    t = np.asarray(t_s, float)
    y = np.empty_like(x)
    prev: float | None = None
    clock = 0.0
    for k in range(len(x)):
        if not math.isfinite(x[k]):
            y[k] = x[k]
            continue
        if prev is None:
            prev, clock = float(x[k]), float(t[k])
        else:
            prev = _lag_step(prev, float(x[k]), max(float(t[k]) - clock, 0.0),
                             tau_rise, tau_fall)
            clock = max(clock, float(t[k]))
        y[k] = prev
    return y


class LagFilter:
    """Streaming :class:`Calibration` for a live input: one state per channel.

    The rule of :func:`lag_filter`, one reading at a time: a reading whose stamp is not
    newer than the newest seen on its channel is a step of zero duration (exact for an
    identity calibration, which returns every reading unchanged).  ``backward[k]`` counts
    the readings of channel ``k`` stamped before the newest one.
    """

    def __init__(self, calibration: Calibration, names: Sequence[str]):
        self.cal = [calibration.channel(n) for n in names]
        self.t: list[float | None] = [None] * len(names)
        self.y = [0.0] * len(names)
        self.backward = [0] * len(names)

    def __call__(self, index: int, t_s: float, p: float) -> float:
        """Model pressure [Pa] of channel ``index`` for reading ``p`` [Pa] at ``t_s`` [s]."""
        c = self.cal[index]
        if not math.isfinite(p):
            return p
        last = self.t[index]
        if last is None:
            y, clock = p, t_s
        else:
            if t_s < last:
                self.backward[index] += 1
            y = _lag_step(self.y[index], p, max(t_s - last, 0.0), c.lag_rise_s, c.lag_fall_s)
            clock = max(last, t_s)
        self.t[index], self.y[index] = clock, y
        return max(c.gain * y + c.offset_pa, 0.0)
