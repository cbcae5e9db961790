# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The estimator's logic without ROS: input checks, newest-wins queue, load timeout, reuse
within sensor resolution, warm-started solves and the statistics the diagnostics report.

The node feeds it converted messages (SI units, int nanosecond stamps) and publishes what
:meth:`EstimatorCore.solve_next` returns; the replay tool uses the same class.
"""
from __future__ import annotations

import collections
import dataclasses
import threading
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

import softarm_model as sm

__all__ = ['Settings', 'Sample', 'Outcome', 'EstimatorCore']


@dataclass(frozen=True)
class Settings:
    """Solver and input-handling settings (units in the names)."""

    steps: int = sm.DEFAULT_STEPS
    tolerance: float = sm.DEFAULT_TOL
    pressure_resolution_pa: float = 200.0     # TruStability resolution (Section 4.1)
    pressure_tolerance_pa: float = 1000.0     # beyond [0, p_max] by more than this: rejected
    load_timeout_s: float = 1.0               # 0: a wrench never goes stale
    channel_timeout_s: float = 0.1            # a silent channel no longer holds samples back
    check_branch: bool = False                # also solve cold: flag multiple equilibria


@dataclass(frozen=True)
class Sample:
    """One input set to solve: pressures [Pa] in channel order, the loads, the stamp [ns]."""

    stamp_ns: int
    pressures: np.ndarray
    loads: sm.Loads


@dataclass(frozen=True)
class Outcome:
    """What one solve produced; ``state`` is None when nothing may be published."""

    sample: Sample
    state: Optional[sm.ArmState]
    reused: bool = False
    solve_time_s: float = 0.0
    problem: Optional[str] = None


@dataclass
class _Stats:
    solves: int = 0
    reused: int = 0
    dropped: int = 0
    failures: int = 0
    bad_inputs: int = 0
    out_of_domain: int = 0
    stale_loads: int = 0
    snaps: int = 0                  # a followed branch ended at a fold and was re-solved
    multiple_equilibria: int = 0    # warm and cold answers differ (check_branch)
    backbones: int = 0
    markers: int = 0
    last_problem: str = ''
    times: collections.deque = field(default_factory=lambda: collections.deque(maxlen=2000))
    last_state: Optional[sm.ArmState] = None


class EstimatorCore:
    """Thread-safe input slot plus solver; one instance per arm."""

    def __init__(self, arm: sm.Arm, scene: sm.Loads, settings: Settings = Settings()):
        self.arm, self._scene, self.settings = arm, scene, settings
        self.n = len(arm.channels)
        self._lock = threading.Lock()
        self._channel = np.full(self.n, np.nan)       # per-channel mode: latest values
        self._fresh = np.zeros(self.n, bool)          # updated since the last sample
        self._seen = np.full(self.n, -(2 ** 62))      # receive time per channel [ns]
        self._stamps = np.zeros(self.n, np.int64)     # input stamp per channel [ns]
        self._pending: Optional[Sample] = None
        self._wrench: Optional[tuple] = None          # (force, torque, follower, recv time)
        self._loads = scene
        self._stale_warned = False
        self._prev: Optional[sm.ArmState] = None
        self._last_solved: Optional[Sample] = None
        self.stats = _Stats()

    # ----------------------------------------------------------------- inputs

    def _check(self, p: np.ndarray) -> tuple[Optional[np.ndarray], Optional[str]]:
        tol = self.settings.pressure_tolerance_pa
        if p.shape != (self.n,):
            return None, f'expected {self.n} pressures {list(self.arm.channels)}, got {p.size}'
        if not np.all(np.isfinite(p)):
            return None, f'non-finite pressure {p.tolist()} Pa'
        if np.any(p < -tol):
            return None, f'negative pressure {p.min():.0f} Pa (tolerance {tol:.0f} Pa)'
        if np.any(p > self.arm.law.p_max + tol):
            return None, (f'pressure {p.max():.0f} Pa above p_max={self.arm.law.p_max:.0f} Pa'
                          f' + {tol:.0f} Pa')
        return np.maximum(p, 0.0), None

    def report_bad(self, why: str) -> str:
        """Count a rejected input (also used by the node for checks it makes itself)."""
        with self._lock:
            self.stats.bad_inputs += 1
            self.stats.last_problem = why
        return why

    def submit_pressures(self, pressures, stamp_ns: int, now_ns: int) -> Optional[str]:
        """Queue a full pressure vector [Pa]; returns a reason if it was rejected."""
        p, why = self._check(np.asarray(pressures, float).reshape(-1))
        if why:
            return self.report_bad(why)
        self._queue(p, stamp_ns, now_ns)
        return None

    def submit_channel(self, index: int, pressure: float, stamp_ns: int,
                       now_ns: int) -> Optional[str]:
        """Update one channel [Pa].  A sample is queued once every channel has a fresh
        reading since the last sample (one per sensor cycle, however many channels), or
        when a channel has been silent for ``channel_timeout_s`` (its last value is used).
        The sample carries the oldest of its channels' stamps: channel messages of one cycle
        can arrive out of order, and the estimate is no newer than its oldest input.
        """
        if not np.isfinite(pressure):
            return self.report_bad(f'non-finite pressure on channel {self.arm.channels[index]!r}')
        with self._lock:
            self._channel[index] = pressure
            self._fresh[index] = True
            self._seen[index] = now_ns
            self._stamps[index] = stamp_ns
            vec = self._channel.copy()
            oldest = int(self._stamps[np.isfinite(self._channel)].min())
            stale = now_ns - self._seen.min() > self.settings.channel_timeout_s * 1e9
            ready = bool(self._fresh.all()) or (stale and not np.any(np.isnan(vec)))
            if ready:
                self._fresh[:] = False
        if not ready:
            return None                     # waiting for the other channels of this cycle
        return self.submit_pressures(vec, oldest, now_ns)

    def submit_wrench(self, force, torque, follower: bool, now_ns: int) -> Optional[str]:
        """Set the measured tip wrench (base frame, or tip frame when ``follower``)."""
        f, t = np.asarray(force, float), np.asarray(torque, float)
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(t))):
            return self.report_bad(f'non-finite wrench {f.tolist()} N, {t.tolist()} N m')
        with self._lock:
            self._wrench = (tuple(f), tuple(t), follower, now_ns)
            self._loads = self._compose(self._wrench)
            self._stale_warned = False
        return None

    @property
    def scene(self) -> sm.Loads:
        """The configured loads (gravity, cables, friction) the wrench is added to."""
        return self._scene

    @scene.setter
    def scene(self, value: sm.Loads):
        with self._lock:
            self._scene = value
            self._loads = self._compose(self._wrench)

    def _compose(self, wrench) -> sm.Loads:
        if wrench is None:
            return self._scene
        f, t, follower, _ = wrench
        s = self._scene
        if follower:
            return dataclasses.replace(s, tip_force_local=tuple(np.add(s.tip_force_local, f)),
                                       tip_moment_local=tuple(np.add(s.tip_moment_local, t)))
        return dataclasses.replace(s, tip_force=tuple(np.add(s.tip_force, f)),
                                   tip_moment=tuple(np.add(s.tip_moment, t)))

    def _queue(self, p, stamp_ns, now_ns):
        with self._lock:
            timeout = self.settings.load_timeout_s
            if (self._wrench is not None and timeout > 0
                    and now_ns - self._wrench[3] > timeout * 1e9):
                self._wrench = None
                self._loads = self._scene
                self.stats.stale_loads += 1
            if self._pending is not None:
                self.stats.dropped += 1                  # newest wins, never queued
            self._pending = Sample(int(stamp_ns), p, self._loads)

    def has_pending(self) -> bool:
        """True while an input waits to be solved."""
        return self._pending is not None

    def take_stale_warning(self) -> bool:
        """True once after a wrench went stale (for a warn-once log)."""
        with self._lock:
            if self.stats.stale_loads and not self._stale_warned:
                self._stale_warned = True
                return True
        return False

    # ----------------------------------------------------------------- solving

    def solve_next(self) -> Optional[Outcome]:
        """Solve the newest pending sample (warm-started); None when nothing is pending."""
        with self._lock:
            sample, self._pending = self._pending, None
        if sample is None:
            return None
        last = self._last_solved
        if (last is not None and self._prev is not None and sample.loads == last.loads
                and np.all(np.abs(sample.pressures - last.pressures)
                           <= self.settings.pressure_resolution_pa)):
            self.stats.reused += 1
            return Outcome(sample, self._prev, reused=True)
        t0 = time.perf_counter()
        try:
            state = sm.solve(self.arm, sample.pressures, sample.loads, start=self._prev,
                             steps=self.settings.steps, tol=self.settings.tolerance,
                             check_branch=self.settings.check_branch)
        except sm.InputError as err:                     # e.g. a point force off the arm
            return Outcome(sample, None, problem=self.report_bad(str(err)))
        dt = time.perf_counter() - t0
        self.stats.solves += 1
        self.stats.times.append(dt)
        if not state.converged or not np.all(np.isfinite(state.backbone)):
            self.stats.failures += 1
            self.stats.last_problem = f'no equilibrium: {state.failure}'
            return Outcome(sample, None, solve_time_s=dt, problem=self.stats.last_problem)
        if not state.validity.in_domain:
            self.stats.out_of_domain += 1
        self.stats.snaps += state.snapped
        self.stats.multiple_equilibria += state.branch == 'multiple'
        self._prev, self._last_solved = state, sample
        self.stats.last_state = state
        return Outcome(sample, state, solve_time_s=dt)

    # ----------------------------------------------------------------- reporting

    def summary(self) -> tuple[int, str, dict]:
        """(level 0/1/2, message, key -> value) for a diagnostic status."""
        st = self.stats
        times = np.asarray(st.times) * 1e3
        last = st.last_state
        values = {
            'solves': st.solves, 'reused_results': st.reused, 'dropped_inputs': st.dropped,
            'bad_inputs': st.bad_inputs, 'convergence_failures': st.failures,
            'out_of_domain_inputs': st.out_of_domain, 'stale_loads': st.stale_loads,
            'branch_snaps': st.snaps, 'multiple_equilibria': st.multiple_equilibria,
            'backbones_computed': st.backbones, 'markers_computed': st.markers,
            'solve_time_median_ms': f'{np.median(times):.3f}' if times.size else 'n/a',
            'solve_time_max_ms': f'{times.max():.3f}' if times.size else 'n/a',
            'iterations': last.iterations if last else 'n/a',
            'residual_N': f'{last.residual:.3g}' if last else 'n/a',
            'path': last.method if last else 'n/a',
            'last_problem': st.last_problem or 'none',
        }
        # Levels reflect what happened since the previous summary; counts are cumulative.
        now = (st.failures, st.bad_inputs, st.out_of_domain, st.stale_loads)
        prev = self.__dict__.get('_snap', (0, 0, 0, 0))
        self._snap = now
        d_fail, d_bad, d_dom, d_stale = (a - b for a, b in zip(now, prev))
        if d_fail:
            level, msg = 2, f'{d_fail} solves failed: {st.last_problem}'
        elif d_bad:
            level, msg = 1, f'{d_bad} bad inputs: {st.last_problem}'
        elif d_dom:
            level, msg = 1, f'{d_dom} inputs outside the characterized domain'
        elif d_stale:
            level, msg = 1, 'tip wrench stale: configured loads used'
        elif not st.solves:
            level, msg = 0, 'waiting for pressures'
        else:
            level, msg = 0, 'ok'
        return level, msg, values
