# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""``softarm-replay --fuse tip[,plate_k,imu_k...]``: the load filter on a log, some
measured plates (and IMUs) fused, the other plates held out and scored against motion
capture.

Each replayed sample's measured plates named in ``plates`` (base frame, as the replay
reads them: each plate relative to the measured base plate, so each carries twice the
motion-capture variance) are :class:`softarm_model.PlatePosition` measurements of
:class:`softarm_model.LoadFilter` at the sample's stamp, with the sample's pressures
and known loads; each IMU named (``imu_<k>``: the log's ``/imu/plate_<k>``, sensor_msgs/Imu
at rest) is a :class:`softarm_model.PlateGravity` of its plate, converted as the node
converts it (:func:`softarm_ros.fusion.imu_gravity`).  Every plate but the base and the
fused ones is held out: its distance to the measured one is the fused error, beside the
open-loop model's on the same plates.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import softarm_model as sm

from .logread import LogData
from .run import ReplayResult

__all__ = ['FusedReplay', 'parse_plates', 'parse_fuse', 'fuse', 'summarize_fused',
           'write_csv']


@dataclass
class FusedReplay:
    """Per sample: the fused plate positions (n, n_plates, 3) [m], the unknowns' values
    and sigmas (n, k) over ``labels``, the held-out errors [m] (mean over the held-out
    plates) fused and open loop, and whether the gate refused the sample's markers."""

    plates: tuple
    held_out: tuple
    labels: tuple
    model: np.ndarray
    values: np.ndarray
    sigma: np.ndarray
    error_fused: np.ndarray
    error_open: np.ndarray
    rejected: np.ndarray
    restarts: int
    nis: np.ndarray
    t_s: np.ndarray | None = None   # sample times from the log's start [s]
    wall_s: float = 0.0
    imus: tuple = ()                # plates whose IMU was fused


def parse_fuse(text: str, n_plates: int) -> tuple:
    """``--fuse``'s names -> (plate indices, IMU plate indices): 'tip', 'plate_<k>' and
    'imu_<k>' (ConfigError naming the allowed names)."""
    items = [x.strip() for x in str(text).split(',') if x.strip()]
    imus = []
    for item in items:
        if item.startswith('imu_'):
            if not item[4:].isdigit() or not 0 <= int(item[4:]) < n_plates:
                raise sm.ConfigError(f"--fuse: {item!r}: an IMU is 'imu_<k>' with k in [0, "
                                     f'{n_plates - 1}]', source='command line', key='--fuse')
            if int(item[4:]) not in imus:
                imus.append(int(item[4:]))
    plates = [x for x in items if not x.startswith('imu_')]
    if not plates and imus:
        return (), tuple(imus)
    return parse_plates(','.join(plates), n_plates), tuple(imus)


def parse_plates(text: str, n_plates: int) -> tuple:
    """'tip' or 'plate_<k>' names, comma-separated -> plate indices (SystemExit-free:
    ConfigError naming the allowed names)."""
    out = []
    for item in (x.strip() for x in str(text).split(',')):
        if not item:
            continue
        if item == 'tip':
            k = n_plates - 1
        elif item.startswith('plate_') and item[6:].isdigit():
            k = int(item[6:])
        else:
            raise sm.ConfigError(f"--fuse takes 'tip', 'plate_<k>' and 'imu_<k>' names, got "
                                 f'{item!r}', source='command line', key='--fuse')
        if not 1 <= k < n_plates:
            raise sm.ConfigError(f'--fuse: plate {k} out of range [1, {n_plates - 1}] (the '
                                 'base plate is the frame the others are measured in)',
                                 source='command line', key='--fuse')
        if k not in out:
            out.append(k)
    if not out:
        raise sm.ConfigError("--fuse needs at least one plate ('tip' or 'plate_<k>')",
                             source='command line', key='--fuse')
    return tuple(out)


def fuse(log: LogData, arm: sm.Arm, res: ReplayResult, plates: tuple,
         unknown=('tip_force',), mocap_sigma_m: float = 0.3e-3,
         process_noise: float = 0.01, progress=None, imus: tuple = (),
         imu_sigma: float = 0.02) -> FusedReplay:
    """Run the filter over the replayed samples (module docstring); ``imus``: plates
    whose IMU is fused, ``imu_sigma`` per axis of its gravity direction where the log's
    covariance is zero."""
    import time

    from ..fusion import imu_gravity
    t_wall = time.perf_counter()
    n, n_pl = len(log.samples), arm.n_plates
    held = tuple(k for k in range(1, n_pl) if k not in plates)
    flt = sm.LoadFilter(arm, unknown=unknown, process_noise=sm.estimation.
                        relative_process_noise(unknown, process_noise))
    k_unk = len(flt.labels)
    model = np.full((n, n_pl, 3), np.nan)
    values, sigma = np.full((n, k_unk), np.nan), np.full((n, k_unk), np.nan)
    err_f, err_o = np.full(n, np.nan), np.full(n, np.nan)
    rejected = np.zeros(n, bool)
    nis: list = []
    var = 2.0 * max(mocap_sigma_m, 1e-6) ** 2
    for i, s in enumerate(log.samples):
        if progress is not None:
            progress(1)
        st = res.states[i] if i < len(res.states) else None
        meas = res.measured[i]
        ms: list = [sm.PlatePosition(k, meas[k], var) for k in plates
                    if np.isfinite(meas[k]).all()]
        for k in imus:
            if k in s.imu:
                try:
                    ms.append(imu_gravity(k, s.imu[k][0], s.imu[k][1], imu_sigma))
                except sm.InputError:
                    pass                 # no direction (a zero reading): not a measurement
        if st is None or not ms:
            continue
        try:
            got = flt.update(s.sample.stamp_ns / 1e9, s.sample.pressures, ms,
                             loads=s.sample.loads)
        except sm.InputError:
            flt.reset()                  # e.g. a stamp going back: start again there
            continue
        if not got.state.converged:
            continue
        model[i] = got.state.plate_positions
        values[i], sigma[i] = got.vector, np.sqrt(np.diag(got.covariance))
        rejected[i] = bool(got.rejected)
        nis.extend(got.innovations)
        if held:
            h = list(held)
            ok = np.isfinite(meas[h]).all(axis=1)
            if ok.any():
                err_f[i] = float(np.linalg.norm(model[i, h][ok] - meas[h][ok], axis=1).mean())
                err_o[i] = float(np.linalg.norm(res.model[i, h][ok] - meas[h][ok],
                                                axis=1).mean())
    t_s = np.array([(s.stamp_ns - log.start_ns) / 1e9 for s in log.samples])
    return FusedReplay(plates, held, tuple(flt.labels), model, values, sigma,
                       err_f, err_o, rejected, flt.restarts, np.asarray(nis, float), t_s,
                       time.perf_counter() - t_wall, tuple(imus))


def summarize_fused(f: FusedReplay, arm: sm.Arm, hidden=None) -> dict:
    """The held-out errors fused (over the instants whose markers were fused; those the
    gate refused are counted apart) and open loop [mm], the estimate at the end and its
    sigma, the gate's refusals and restarts, the innovations' mean squared Mahalanobis
    distance (about the measurement size, 3 per plate, where the filter is consistent),
    the fusion's speed, and, for a synthetic log with a hidden tip-force schedule
    (``hidden``: the metadata's ``[[t_s, [fx, fy, fz]], ...]``), the estimate's RMS
    error against it [N]."""
    def mm(v):
        v = v[np.isfinite(v)]
        return 1e3 * float(v.mean()) if v.size else float('nan')
    fused = ~f.rejected
    last = np.flatnonzero(np.isfinite(f.values).all(axis=1))
    end = {} if not last.size else {
        lab: {'value': float(f.values[last[-1], j]), 'sigma': float(f.sigma[last[-1], j])}
        for j, lab in enumerate(f.labels)}
    out = dict(fused_plates=list(f.plates), fused_imus=list(f.imus),
               held_out_plates=list(f.held_out),
               samples_fused=int((np.isfinite(f.values).all(axis=1) & fused).sum()),
               held_out_error_fused_mm=mm(f.error_fused[fused]),
               held_out_error_open_loop_mm=mm(f.error_open[fused]),
               held_out_error_refused_mm=mm(f.error_fused[f.rejected]),
               estimate_at_end=end, gate_refused=int(f.rejected.sum()),
               restarts=int(f.restarts),
               innovation_nis_mean=float(f.nis.mean()) if f.nis.size else float('nan'),
               fusion_wall_s=float(f.wall_s),
               fusion_samples_per_s=(len(f.values) / f.wall_s if f.wall_s else float('nan')))
    cols = [f.labels.index(f'tip_force.{c}') for c in 'xyz' if f'tip_force.{c}' in f.labels]
    if hidden and len(cols) == 3 and f.t_s is not None:
        truth = np.zeros((len(f.t_s), 3))
        for start, force in hidden:
            truth[f.t_s >= float(start)] = force
        ok = np.isfinite(f.values[:, cols]).all(axis=1) & fused
        if ok.any():
            d = f.values[ok][:, cols] - truth[ok]
            out['hidden_tip_force_rms_error_n'] = float(np.sqrt(np.mean(np.sum(d * d, 1))))
            out['hidden_tip_force_at_end_n'] = truth[-1].tolist()
    return out


def write_csv(path: Path, f: FusedReplay, t_s: np.ndarray):
    """estimates.csv: time, each unknown and its sigma, the held-out errors."""
    with open(path, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(['t_s', *f.labels, *[f'{lab}_sigma' for lab in f.labels],
                    'held_out_error_fused_m', 'held_out_error_open_loop_m', 'gate_refused'])
        for i in range(len(t_s)):
            w.writerow([f'{t_s[i]:.4f}', *f.values[i], *f.sigma[i], f.error_fused[i],
                        f.error_open[i], int(f.rejected[i])])


def write_plot(folder: Path, f: FusedReplay, t_s: np.ndarray) -> Path | None:
    """fusion.png: the estimated unknowns over time (with 2 sigma) and the held-out errors
    fused against open loop."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for j, lab in enumerate(f.labels):
        a.plot(t_s, f.values[:, j], label=lab)
        a.fill_between(t_s, f.values[:, j] - 2 * f.sigma[:, j],
                       f.values[:, j] + 2 * f.sigma[:, j], alpha=0.2)
    a.set_ylabel('estimate (SI)')
    a.legend(fontsize=7)
    b.plot(t_s, 1e3 * f.error_open, label='open loop')
    b.plot(t_s, 1e3 * f.error_fused, label='fused')
    b.set_ylabel('held-out error [mm]')
    b.set_xlabel('t [s]')
    b.legend()
    fig.tight_layout()
    out = Path(folder) / 'fusion.png'
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
