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

import numpy as np

import softarm_model as sm

__all__ = ['Settings', 'Sample', 'Outcome', 'EstimatorCore', 'MAX_VARIANCE_PA2']

#: Partial sensor cycles (readings of one stamp, some channels still missing) kept.
CYCLES_KEPT = 16
#: A pressure variance above this [Pa^2] (a 100 kPa sigma, the bundled arms' whole range)
#: is not a sensor's: the reading is rejected, not used with a meaningless covariance.
MAX_VARIANCE_PA2 = 1e10


@dataclass(frozen=True)
class Settings:
    """Solver and input-handling settings (units in the names)."""

    steps: int = sm.DEFAULT_STEPS
    tolerance: float = sm.DEFAULT_TOL
    pressure_resolution_pa: float = 200.0     # TruStability resolution (Section 4.1)
    pressure_tolerance_pa: float = 1000.0     # beyond [0, p_max] by more than this: rejected
    load_timeout_s: float = 1.0               # 0: a wrench never goes stale
    channel_timeout_s: float = 0.1            # a channel silent this long is a sensor fault
    stale_timeout_s: float = 1.0              # no input this long: diagnostics go STALE
    fault_hold_s: float = 2.0                 # a fault's level stays visible this long
    check_branch: bool = False                # also solve cold: flag multiple equilibria
    pressure_variance_pa2: float = 275.0 ** 2  # a sensor that reports variance 0 gets this


@dataclass(frozen=True)
class Sample:
    """One input set to solve: pressures [Pa] in channel order, the loads, the stamp [ns],
    each channel's pressure variance [Pa^2] (for the tip covariance), and the stamps [ns]
    of the readings it was made of, per channel (which input cycle this is: the node
    reports them on ~/status, the replay keeps them per sample)."""

    stamp_ns: int
    pressures: np.ndarray
    loads: sm.Loads
    variances: np.ndarray | None = None
    input_stamps: tuple = ()


@dataclass(frozen=True)
class Outcome:
    """What one solve produced; ``state`` is None when nothing may be published."""

    sample: Sample
    state: sm.ArmState | None
    reused: bool = False
    solve_time_s: float = 0.0
    problem: str | None = None


@dataclass
class _Stats:
    solves: int = 0
    reused: int = 0
    dropped: int = 0
    failures: int = 0
    bad_inputs: int = 0
    out_of_domain: int = 0
    stale_loads: int = 0
    channel_faults: int = 0         # dead or non-finite channel readings
    snaps: int = 0                  # a followed branch ended at a fold and was re-solved
    multiple_equilibria: int = 0    # warm and cold answers differ (check_branch)
    backward_stamps: int = 0        # readings stamped before their channel's newest
    resets: int = 0                 # reset() calls (the followed branch dropped)
    backbones: int = 0
    markers: int = 0
    last_problem: str = ''
    times: collections.deque = field(default_factory=lambda: collections.deque(maxlen=2000))
    last_state: sm.ArmState | None = None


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
        self._newest = [-(2 ** 62)] * self.n          # newest stamp seen per channel [ns]
        self._var = np.zeros(self.n)                  # reported variance per channel [Pa^2]
        # stamp -> {channel: (p, var)}
        self._cycles: collections.OrderedDict = collections.OrderedDict()
        self._shared_stamps = False                   # the channels' readings share stamps
        self._faults: dict = {}                             # channel index -> current fault
        self._count = np.zeros(self.n, np.int64)      # messages per channel
        self._rate_mark: tuple | None = None          # (time, counts) of the last summary
        self._last_input_ns: int | None = None
        self._held: tuple | None = None               # (level, message, time) of a fault
        self._pending: Sample | None = None
        self._latest: tuple | None = None          # (sample, receive time) last queued
        self._wrench: tuple | None = None          # (force, torque, follower, recv time)
        self._loads = scene
        self._stale_warned = False
        self._prev: sm.ArmState | None = None
        self._last_solved: Sample | None = None
        self._reset = False                           # drop the branch at the next solve
        self.stats = _Stats()

    def reset(self):
        """Forget the followed branch: the next solve starts cold (from the unloaded
        shape, as a first solve does) and no earlier result is reused.  Thread-safe: the
        solver thread applies it before its next solve."""
        with self._lock:
            self._reset = True
            self.stats.resets += 1

    # ----------------------------------------------------------------- inputs

    def _check(self, p: np.ndarray) -> tuple[np.ndarray | None, str | None]:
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

    def submit_pressures(self, pressures, stamp_ns: int, now_ns: int,
                         variances=None, input_stamps: tuple = ()) -> str | None:
        """Queue a full pressure vector [Pa]; returns a reason if it was rejected.

        ``variances`` [Pa^2] per channel; 0 or None takes ``pressure_variance_pa2``."""
        self._last_input_ns = now_ns
        p, why = self._check(np.asarray(pressures, float).reshape(-1))
        if why:
            return self.report_bad(why)
        var = np.zeros(self.n) if variances is None else np.asarray(variances, float)
        if (var > MAX_VARIANCE_PA2).any():
            return self.report_bad(f'pressure variance {float(var.max()):.3g} Pa^2 beyond '
                                   f'{MAX_VARIANCE_PA2:g} Pa^2 (a 100 kPa sigma): not a sensor')
        var = np.where(np.isfinite(var) & (var > 0), var, self.settings.pressure_variance_pa2)
        self._queue(p, stamp_ns, now_ns, var, tuple(input_stamps) or (int(stamp_ns),) * self.n)
        return None

    def submit_channel(self, index: int, pressure: float, stamp_ns: int,
                       now_ns: int, variance: float = 0.0) -> str | None:
        """Update one channel [Pa].  A sample is queued once every channel has a fresh
        reading since the last sample (one per sensor cycle, however many channels).

        Where the channels' readings share stamps (one acquisition per cycle), a sample is
        one whole cycle: the readings of one stamp, in whatever order DDS delivered the
        channel topics (per topic it keeps order, across topics it does not: a late
        reading would otherwise pair one channel's cycle k + 1 with another's cycle k, and
        stay out of step).  Partial cycles older than a whole one are dropped; when
        :data:`CYCLES_KEPT` stamps in a row complete no cycle, samples are made by arrival
        again.

        Sensor faults stop the estimate instead of being masked: a non-finite reading
        invalidates its channel until a finite one arrives, and a channel silent for longer
        than ``channel_timeout_s`` holds every sample back.  Both are named in the returned
        reason and in :meth:`summary`.  The sample carries the oldest of its channels'
        stamps: channel messages of one cycle can arrive out of order, and the estimate is
        no newer than its oldest input.
        """
        name = self.arm.channels[index]
        with self._lock:
            if (self._count.sum() == 0 or now_ns - self._seen[index]
                    > self.settings.channel_timeout_s * 1e9):
                # First input, or inputs resume after a pause of every channel: each channel
                # is timed from now (one never heard of is silent from now on).
                self._seen[:] = now_ns
            self._count[index] += 1
            if stamp_ns < self._newest[index]:
                self.stats.backward_stamps += 1
            self._newest[index] = max(self._newest[index], int(stamp_ns))
            self._seen[index] = now_ns
            self._last_input_ns = now_ns
            if not np.isfinite(pressure):
                self._channel[index] = np.nan
                self._faults[index] = 'non-finite reading'
                self.stats.channel_faults += 1
                why = f'channel {name!r}: non-finite pressure; no estimate until it recovers'
                self.stats.last_problem = why
                return why
            self._faults.pop(index, None)
            cycle = self._cycles.setdefault(int(stamp_ns), {})
            cycle[index] = (pressure, variance)
            if len(cycle) == self.n:
                # One sensor cycle whole (its readings share a stamp): it is the sample,
                # whatever order its topics arrived in, and older partial cycles never
                # complete.  Once seen, only whole cycles make samples.
                self._shared_stamps = True
                while next(iter(self._cycles)) != int(stamp_ns):
                    self._cycles.popitem(last=False)
                self._cycles.popitem(last=False)
                for i, (p_i, v_i) in cycle.items():
                    self._channel[i], self._var[i] = p_i, v_i
                self._fresh[:] = True
                self._stamps[:] = stamp_ns
            elif not self._shared_stamps:          # sensors with a stamp of their own each
                self._channel[index] = pressure
                self._var[index] = variance
                self._fresh[index] = True
                self._stamps[index] = stamp_ns
            if len(self._cycles) > CYCLES_KEPT:
                if self._shared_stamps:
                    # No whole cycle among the last CYCLES_KEPT stamps: the channels' stamps
                    # are no longer shared (another sensor, a clock of its own): by arrival.
                    self._shared_stamps = False
                    self.stats.last_problem = ('channel stamps no longer shared: samples '
                                               'are made by arrival')
                self._cycles.popitem(last=False)
            silent = [i for i in range(self.n) if now_ns - self._seen[i]
                      > self.settings.channel_timeout_s * 1e9]
            for i in silent:
                if i not in self._faults:
                    self.stats.channel_faults += 1
                self._faults[i] = (f'silent for {(now_ns - self._seen[i]) / 1e9:.2f} s '
                                   f'(channel_timeout {self.settings.channel_timeout_s:g} s)')
            if silent:
                names = [self.arm.channels[i] for i in silent]
                why = f'channel(s) {names} silent: no estimate until they report'
                self.stats.last_problem = why
                return why
            ready = bool(self._fresh.all()) and bool(np.isfinite(self._channel).all())
            if not ready:
                return None                 # waiting for the other channels of this cycle
            self._fresh[:] = False
            vec = self._channel.copy()
            var = self._var.copy()
            oldest = int(self._stamps.min())
            stamps = tuple(int(x) for x in self._stamps)
        return self.submit_pressures(vec, oldest, now_ns, var, stamps)

    def submit_wrench(self, force, torque, follower: bool, now_ns: int) -> str | None:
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

    def _queue(self, p, stamp_ns, now_ns, var=None, input_stamps=()):
        with self._lock:
            timeout = self.settings.load_timeout_s
            if (self._wrench is not None and timeout > 0
                    and now_ns - self._wrench[3] > timeout * 1e9):
                self._wrench = None
                self._loads = self._scene
                self.stats.stale_loads += 1
            if self._pending is not None:
                self.stats.dropped += 1                  # newest wins, never queued
            self._pending = Sample(int(stamp_ns), p, self._loads, var, input_stamps)
            self._latest = (self._pending, int(now_ns))

    def latest_input(self) -> tuple | None:
        """(sample, receive time [ns]) of the newest queued sample, solved or not; the
        replay pairs each measurement with it."""
        with self._lock:
            return self._latest

    def has_faults(self) -> bool:
        """True while a channel is silent or non-finite (nothing would be published)."""
        with self._lock:
            return bool(self._faults)

    def submit_sample(self, sample: Sample):
        """Queue a sample prepared by another core's input stage (the replay's reader)."""
        with self._lock:
            if self._pending is not None:
                self.stats.dropped += 1
            self._pending = sample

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

    def solve_next(self, sensitivities: bool | str = False) -> Outcome | None:
        """Solve the newest pending sample (warm-started); None when nothing is pending.

        ``sensitivities``: the state also carries its Jacobians (for the tip covariance;
        ``'pressures'``: the pressure columns only, see :func:`softarm_model.solve`)."""
        with self._lock:
            sample, self._pending = self._pending, None
            if self._reset:
                self._prev = self._last_solved = None
                self._reset = False
        if sample is None:
            return None
        last = self._last_solved
        if (last is not None and self._prev is not None and sample.loads == last.loads
                and (not sensitivities or self._prev.sensitivities is not None)
                and np.all(np.abs(sample.pressures - last.pressures)
                           <= self.settings.pressure_resolution_pa)):
            self.stats.reused += 1
            return Outcome(sample, self._prev, reused=True)
        t0 = time.perf_counter()
        try:
            state = sm.solve(self.arm, sample.pressures, sample.loads, start=self._prev,
                             steps=self.settings.steps, tol=self.settings.tolerance,
                             check_branch=self.settings.check_branch,
                             sensitivities=sensitivities)
        except sm.InputError as err:                     # e.g. a point force off the arm
            return Outcome(sample, None, problem=self.report_bad(str(err)))
        dt = time.perf_counter() - t0
        self.stats.solves += 1
        self.stats.times.append(dt)
        if not state.converged or not np.all(np.isfinite(state.backbone)):
            self.stats.failures += 1
            self.stats.last_problem = f'no equilibrium: {state.message}'
            return Outcome(sample, None, solve_time_s=dt, problem=self.stats.last_problem)
        if not state.validity.in_domain:
            self.stats.out_of_domain += 1
        self.stats.snaps += state.snapped
        self.stats.multiple_equilibria += state.branch == 'multiple'
        self._prev, self._last_solved = state, sample
        self.stats.last_state = state
        return Outcome(sample, state, solve_time_s=dt)

    # ----------------------------------------------------------------- reporting

    def summary(self, now_ns: int | None = None) -> tuple[int, str, dict]:
        """(level 0 OK / 1 WARN / 2 ERROR / 3 STALE, message, key -> value) for a diagnostic
        status at time ``now_ns`` (the input clock).  A fault's level is held for
        ``fault_hold_s`` after it was last seen, so it stays visible."""
        st = self.stats
        times = np.asarray(st.times) * 1e3
        last = st.last_state
        values = {
            'solves': st.solves, 'reused_results': st.reused, 'dropped_inputs': st.dropped,
            'bad_inputs': st.bad_inputs, 'convergence_failures': st.failures,
            'out_of_domain_inputs': st.out_of_domain, 'stale_loads': st.stale_loads,
            'channel_faults': st.channel_faults,
            'branch_snaps': st.snaps, 'multiple_equilibria': st.multiple_equilibria,
            'backward_stamps': st.backward_stamps, 'resets': st.resets,
            'check_branch': self.settings.check_branch,
            'backbones_computed': st.backbones, 'markers_computed': st.markers,
            'solve_time_median_ms': f'{np.median(times):.3f}' if times.size else 'n/a',
            'solve_time_max_ms': f'{times.max():.3f}' if times.size else 'n/a',
            'iterations': last.iterations if last else 'n/a',
            'residual_N': f'{last.residual:.3g}' if last else 'n/a',
            'path': last.method if last else 'n/a',
            'start': last.start if last else 'n/a',
            'branch': last.branch if last else 'n/a',
            'last_problem': st.last_problem or 'none',
        }
        if now_ns is not None:
            values.update(self._rates(now_ns))
        # Levels reflect what happened since the previous summary; counts are cumulative.
        now = (st.failures, st.bad_inputs, st.out_of_domain, st.stale_loads)
        prev = self.__dict__.get('_snap', (0, 0, 0, 0))
        self._snap = now
        d_fail, d_bad, d_dom, d_stale = (a - b for a, b in zip(now, prev))
        with self._lock:
            faults = {self.arm.channels[i]: why for i, why in sorted(self._faults.items())}
            last_in = self._last_input_ns
        stale_after = self.settings.stale_timeout_s * 1e9
        if now_ns is not None and last_in is not None and now_ns - last_in > stale_after:
            level, msg = 3, f'no input for {(now_ns - last_in) / 1e9:.1f} s'
        elif faults:
            level, msg = 2, 'sensor fault: ' + '; '.join(f'{k}: {v}' for k, v in faults.items())
        elif d_fail:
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
        return self._hold(level, msg, now_ns) + (values,)

    def _rates(self, now_ns: int) -> dict:
        """Input rate per channel [Hz] since the previous summary."""
        mark, self._rate_mark = self._rate_mark, (now_ns, self._count.copy())
        if mark is None or now_ns <= mark[0]:
            return {f'input_rate_hz_{c}': 'n/a' for c in self.arm.channels}
        rate = (self._count - mark[1]) / ((now_ns - mark[0]) / 1e9)
        return {f'input_rate_hz_{c}': f'{r:.1f}' for c, r in zip(self.arm.channels, rate)}

    def _hold(self, level: int, msg: str, now_ns: int | None) -> tuple:
        if level in (1, 2):
            self._held = (level, msg, now_ns)
            return level, msg
        held = self._held
        if (level == 0 and held is not None and now_ns is not None and held[2] is not None
                and now_ns - held[2] < self.settings.fault_hold_s * 1e9):
            return held[0], f'{held[1]} ({(now_ns - held[2]) / 1e9:.1f} s ago)'
        return level, msg
