# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Measurements fused into the node's estimate (``sm.LoadFilter``), without ROS.

The node converts ``measured_tip`` (geometry_msgs/PointStamped, base frame),
``measured_tip_pose`` (geometry_msgs/PoseStamped, base frame: the tip plate's position and
orientation) and ``imu/plate_<k>`` (sensor_msgs/Imu: its linear acceleration at rest is the
support force, opposite to gravity, in the plate's axes) and hands them here; after each
open-loop solve :meth:`Fusion.fuse` runs the filter on the newest measurements not yet
fused, each at its own stamp with the inputs latest at that stamp (a delayed marker meets
the pressures it was taken at), then predicts to the inputs' stamp (``LoadFilter.peek``:
the filter's own time stays at its last measurement), and returns the fused state and the
estimated unknowns; a measurement older than the last one fused is late (counted, not
used).  A measurement silent for ``timeout_s`` (after one arrived), or none yet, means the
open-loop state is published instead, with the reason (the node WARNs).  Non-finite
measurements are faults, counted and not used; outliers are the filter's gate's (counted).
"""
from __future__ import annotations

import collections
import math
import threading
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

import softarm_model as sm

__all__ = ['FusionConfig', 'Fused', 'Fusion', 'imu_gravity']

#: Recent input samples kept to fuse a measurement with the inputs at its own stamp (at
#: 200 Hz, 2.5 s).
HISTORY = 500


@dataclass(frozen=True)
class FusionConfig:
    """``unknown``: the filter's unknowns; ``tip_sigma_m``: per axis where a measured tip
    carries no covariance; ``tip_rotation_sigma``: of a measured tip pose's rotation per
    axis [rad]; ``imu_plates``: plates with an IMU; ``imu_sigma``: of the
    gravity direction per axis (about rad); ``timeout_s``: a measurement older than this
    is silent; ``process_noise``: the random walk of each unknown per sqrt(s), as a
    fraction of its default prior sigma (``sm.estimation.relative_process_noise``)."""

    unknown: tuple
    tip_sigma_m: float = 1e-3
    imu_plates: tuple = ()
    imu_sigma: float = 0.02
    timeout_s: float = 1.0
    process_noise: float = 0.01
    tip_rotation_sigma: float = 0.02      # rad per axis of a measured tip pose

    @classmethod
    def from_values(cls, values: Mapping, n_plates: int) -> FusionConfig | None:
        """From the node's parameter values; None where ``estimation`` is 'off'."""
        text = str(values.get('estimation', 'off')).strip()
        if text in ('', 'off'):
            return None
        names = tuple(x.strip() for x in text.split(',') if x.strip())
        plates = []
        for x in str(values.get('imu_plates', '')).split(','):
            if x.strip():
                try:
                    k = int(x)
                except ValueError:
                    raise sm.ConfigError(f'imu_plates must be plate indices separated by '
                                         f'commas, got {x!r}', source='parameters',
                                         key='imu_plates') from None
                if not 0 <= k < n_plates:
                    raise sm.ConfigError(f'imu_plates: plate {k} out of range [0, '
                                         f'{n_plates - 1}]', source='parameters',
                                         key='imu_plates')
                plates.append(k)
        return cls(names, float(values.get('measured_tip_sigma', 1e-3)), tuple(plates),
                   float(values.get('imu_sigma', 0.02)),
                   float(values.get('measurement_timeout', 1.0)),
                   float(values.get('estimation_process_noise', 0.01)),
                   float(values.get('measured_tip_rotation_sigma', 0.02)))


def imu_gravity(plate: int, accel, covariance, sigma: float) -> sm.PlateGravity:
    """The gravity direction an IMU at rest on ``plate`` reads: its linear acceleration
    [m/s^2] (the support force) in the plate's axes, negated and normalized; the
    covariance [(m/s^2)^2] scaled to the unit vector, or ``sigma`` per axis where there is
    none.  InputError where it has no direction (the node and the replay both use it)."""
    a = np.asarray(accel, float)
    n = float(np.linalg.norm(a)) if a.shape == (3,) else math.nan
    if not (np.isfinite(a).all() and n > 0.0):
        raise sm.InputError(f'acceleration {a.tolist()} has no direction')
    cov = (np.eye(3) * sigma ** 2 if covariance is None
           else np.asarray(covariance, float) / (n * n))
    return sm.PlateGravity(plate, -a / n, cov)


@dataclass(frozen=True)
class Fused:
    """One fusion step: ``state`` to publish (fused, or the open-loop one where
    ``estimate`` is None), ``fallback``: why it is open loop (None: fused)."""

    state: sm.ArmState
    estimate: sm.Estimate | None = None
    fallback: str | None = None


class Fusion:
    """The filter and the newest measurements; thread-safe submissions."""

    def __init__(self, arm: sm.Arm, config: FusionConfig, loads: sm.Loads):
        self.arm, self.config = arm, config
        try:
            self.filter = sm.LoadFilter(
                arm, unknown=config.unknown, loads=loads,
                process_noise=sm.estimation.relative_process_noise(config.unknown,
                                                                    config.process_noise))
        except sm.InputError as err:
            raise sm.ConfigError(str(err), source='parameters', key='estimation') from None
        self._lock = threading.Lock()
        self._tip: tuple | None = None     # (position, covariance, stamp_ns, fused)
        self._imu: dict = {}                # plate -> (direction, covariance, stamp_ns, fused)
        self._last_seen: int | None = None
        self.stats = {'fused': 0, 'predictions': 0, 'rejected': 0, 'faults': 0,
                      'fallbacks': 0, 'restarts': 0, 'late': 0}
        # (stamp_ns, pressures, loads)
        self._history: collections.deque = collections.deque(maxlen=HISTORY)
        self.last: sm.Estimate | None = None
        self.last_fused: sm.Estimate | None = None     # the last with measurements
        self._nis: list = []

    def submit_tip(self, position, covariance, stamp_ns: int, now_ns: int) -> str | None:
        """A measured tip [m] in the base frame (covariance [m^2] or None: the
        configured sigma); returns why it was not taken."""
        p = np.asarray(position, float)
        if p.shape != (3,) or not np.isfinite(p).all():
            self.stats['faults'] += 1
            return f'measured_tip not finite: {p.tolist()}'
        cov = (np.eye(3) * self.config.tip_sigma_m ** 2 if covariance is None
               else np.asarray(covariance, float))
        try:
            m = sm.TipPosition(p, cov)
        except sm.InputError as err:
            self.stats['faults'] += 1
            return f'measured_tip: {err}'
        self._take_tip(m, stamp_ns, now_ns)
        return None

    def _take_tip(self, m: sm.TipPosition | sm.PlatePose, stamp_ns: int,
                  now_ns: int) -> None:
        """The newest tip measurement (a position or a pose: one at a time), not fused yet."""
        with self._lock:
            self._tip = (m, int(stamp_ns), False)
            self._last_seen = int(now_ns)

    def submit_tip_pose(self, position, quaternion, stamp_ns: int,
                        now_ns: int) -> str | None:
        """A measured tip pose in the base frame: position [m] and orientation (unit
        quaternion x, y, z, w), with the configured sigmas; it takes the place of a measured
        tip position (one tip measurement at a time).  Returns why it was not taken."""
        pose = np.concatenate([np.asarray(position, float).ravel(),
                               np.asarray(quaternion, float).ravel()])
        if pose.shape != (7,) or not np.isfinite(pose).all():
            self.stats['faults'] += 1
            return f'measured_tip_pose not finite: {pose.tolist()}'
        cov = np.diag([self.config.tip_sigma_m ** 2] * 3
                      + [self.config.tip_rotation_sigma ** 2] * 3)
        try:
            m = sm.PlatePose(-1, pose, cov)
        except sm.InputError as err:
            self.stats['faults'] += 1
            return f'measured_tip_pose: {err}'
        self._take_tip(m, stamp_ns, now_ns)
        return None

    def submit_imu(self, plate: int, accel, covariance, stamp_ns: int,
                   now_ns: int) -> str | None:
        """An IMU's linear acceleration [m/s^2] at rest in plate ``plate``'s axes (the
        support force: gravity is its opposite)."""
        try:
            m = imu_gravity(plate, accel, covariance, self.config.imu_sigma)
        except sm.InputError as err:
            self.stats['faults'] += 1
            return f'imu/plate_{plate}: {err}'
        with self._lock:
            self._imu[plate] = (m, int(stamp_ns), False)
            self._last_seen = int(now_ns)
        return None

    def fuse(self, pressures, loads: sm.Loads, stamp_ns: int, now_ns: int,
             open_loop: sm.ArmState) -> Fused:
        """The filter at ``stamp_ns`` with the measurements not yet fused (module
        docstring); ``open_loop``: the state solved without them (the fallback)."""
        with self._lock:
            seen = self._last_seen
            fresh = []                      # (stamp_ns, measurement)
            if self._tip is not None and not self._tip[2]:
                fresh.append((self._tip[1], self._tip[0]))
                self._tip = self._tip[:2] + (True,)
            for k, item in list(self._imu.items()):
                if not item[2]:
                    fresh.append((item[1], item[0]))
                    self._imu[k] = item[:2] + (True,)
        self._history.append((int(stamp_ns), np.array(pressures, float), loads))
        if seen is None:
            return self._fallback(open_loop, 'no measurement yet')
        silent = (now_ns - seen) / 1e9
        if silent > self.config.timeout_s:
            return self._fallback(open_loop, f'measurements silent for {silent:.1f} s '
                                  f'(measurement_timeout {self.config.timeout_s:g} s)')
        t = stamp_ns / 1e9
        if self.filter.t is not None and t < self.filter.t:
            return self._fallback(open_loop, 'input stamp before the last fused one')
        restarts = self.filter.restarts
        try:
            got, fused_any = self._update(t, pressures, loads, stamp_ns, fresh)
        except sm.InputError as err:
            self.filter.reset()
            return self._fallback(open_loop, f'estimation failed: {err}')
        if not (got.state.converged and np.isfinite(got.state.backbone).all()):
            return self._fallback(open_loop, f'estimation: {got.message}')
        self.stats['fused' if fused_any else 'predictions'] += 1
        self.stats['restarts'] += self.filter.restarts - restarts
        self.last = got
        return Fused(got.state, got)

    def _update(self, t, pressures, loads, stamp_ns, fresh):
        """Each fresh measurement at its own stamp, with the inputs latest at it (the
        history of recent samples), then the prediction to the sample's stamp where a
        measurement was older; a measurement older than the filter's last instant comes
        too late (counted, not used).  Returns (the estimate at ``stamp_ns``, whether a
        measurement was fused)."""
        fused_any = False
        got = None
        for m_ns, m in sorted(fresh, key=lambda x: x[0]):
            m_ns = min(m_ns, int(stamp_ns))          # stamped ahead of the inputs: now
            tm = m_ns / 1e9
            if self.filter.t is not None and tm < self.filter.t:
                self.stats['late'] += 1
                continue
            h_p, h_loads = pressures, loads
            for h_ns, hp, hl in reversed(self._history):
                if h_ns <= m_ns:
                    h_p, h_loads = hp, hl
                    break
            got = self.filter.update(tm, h_p, [m], loads=h_loads)
            fused_any = True
            self.stats['rejected'] += len(got.rejected)
            if got.innovations:
                self._nis = (self._nis + list(got.innovations))[-100:]
            if not got.rejected:
                self.last_fused = got
        if got is None or self.filter.t is None or self.filter.t < t:
            # the prediction at the inputs' stamp, the filter's time left where the last
            # measurement was (a delayed one stamped before the inputs may still come)
            got = (self.filter.update(t, pressures, [], loads=loads)
                   if self.filter.t is None else self.filter.peek(t, pressures, loads))
        return got, fused_any

    def _fallback(self, open_loop, why: str) -> Fused:
        self.stats['fallbacks'] += 1
        return Fused(open_loop, None, why)

    def summary(self) -> dict:
        """Key-values for /diagnostics: counts, the innovations' mean squared
        Mahalanobis distance (about the measurement size where the filter is consistent)
        over the last 100, the observability rank of the last fused instant and the
        estimate."""
        out: dict[str, object] = {f'estimation_{k}': v for k, v in self.stats.items()}
        out['estimation_unknown'] = ','.join(self.config.unknown)
        out['estimation_innovation_nis_mean'] = (f'{np.mean(self._nis):.3g}' if self._nis
                                                 else 'n/a')
        if self.last_fused is not None:
            obs = self.last_fused.observability
            out['estimation_observability_rank'] = f'{obs.rank} of {obs.n_unknowns}'
        last = self.last
        if last is not None:
            for name, v in last.values.items():
                sd = last.sigma[name]
                out[f'estimate_{name}'] = ' '.join(f'{x:.4g}' for x in v)
                out[f'estimate_{name}_sigma'] = ' '.join(f'{x:.3g}' for x in sd)
        return out
