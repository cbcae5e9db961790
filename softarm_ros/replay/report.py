# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Replay reports: terminal table, JSON, CSV, PNG plots and an output MCAP for Foxglove."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .. import bagio
from .. import conversions as cv
from .logread import LogData
from .run import ReplayResult

__all__ = ['table', 'write_json', 'write_csv', 'write_plots', 'write_mcap']


def table(summary: dict) -> str:
    """The paper's Tables 1-3 (trial-averaged shapes at held levels), the all-samples
    statistics by load and pressure bin, then branches, bend direction and run notes."""
    lines = []
    paper = summary.get('paper_table')
    if paper and paper['rows']:
        lines.append("paper's Tables 1-3: model at each level vs the trial-averaged measured "
                     f"shape (samples within {paper['band_kpa']:g} kPa)")
        lines.append(f"{'load [N]':>9} {'P [kPa]':>8} {'trials':>6} {'n':>6} "
                     f"{'avg err [mm]':>13} {'tip err [mm]':>13}")
        for g in paper['rows']:
            lines.append(f"{g['load_n']:9.2f} {g['pressure_kpa']:8.0f} {g['trials']:6d} "
                         f"{g['samples']:6d} {g['mean_error_mm']:13.2f} "
                         f"{g['tip_error_mm']:13.2f}")
        for g in paper['loads']:
            lines.append(f"{g['load_n']:9.2f} {'levels':>8} {'':>6} {'':>6} "
                         f"{g['mean_error_mm']:13.2f} {g['tip_error_mm']:13.2f}   (mean over "
                         f"{', '.join(f'{x:g}' for x in g['levels_kpa'])} kPa)")
        if paper.get('missing_levels_kpa'):
            lines.append(f"  no samples at {paper['missing_levels_kpa']} kPa")
    lines.append('all samples (ramps included), by 10 kPa bin:')
    lines.append(f"{'load [N]':>9} {'P [kPa]':>8} {'n':>6} {'avg err [mm]':>13} "
                 f"{'tip err [mm]':>13} {'steady avg':>11} {'steady tip':>11}")
    for g in summary['groups']:
        if g['samples']:
            lines.append(f"{g['load_n']:9.2f} {g['pressure_kpa']:8.0f} {g['samples']:6d} "
                         f"{g['mean_error_mm']:13.2f} {g['tip_error_mm']:13.2f} "
                         f"{g['steady_mean_error_mm']:11.2f} {g['steady_tip_error_mm']:11.2f}")
    lines.append(f"all: whole-length average {summary['mean_error_mm']:.2f} mm, tip "
                 f"{summary['tip_error_mm']:.2f} mm over {summary['samples']} samples "
                 f"({summary['failures']} without equilibrium)")
    if summary.get('multiple_equilibria') or summary.get('branch_snaps'):
        lines.append(f"branches: {summary.get('multiple_equilibria', 0)} samples with more than "
                     f"one equilibrium, {summary.get('branch_snaps', 0)} snaps (a followed "
                     "branch ended at a fold)")
    if 'mean_error_mm_multiple' in summary:
        lines.append(f"  one equilibrium: average {summary['mean_error_mm_unique']:.2f} mm, tip "
                     f"{summary['tip_error_mm_unique']:.2f} mm; several: average "
                     f"{summary['mean_error_mm_multiple']:.2f} mm, tip "
                     f"{summary['tip_error_mm_multiple']:.2f} mm")
    if 'direction_rmse_deg' in summary:
        which = (f"tips >= {summary['direction_min_bend_mm']:g} mm off the axis"
                 if summary['direction_min_bend_mm'] else 'every sample')
        lines.append(f"bend direction RMSE {summary['direction_rmse_deg']:.2f} deg over "
                     f"{summary['direction_samples']} samples ({which}); bend-plane R^2 "
                     f"median/min: orthogonal {summary['bend_plane_r2_orthogonal_median']:.4f}"
                     f"/{summary['bend_plane_r2_orthogonal_min']:.4f}, regression "
                     f"{summary['bend_plane_r2_regression_median']:.4f}/"
                     f"{summary['bend_plane_r2_regression_min']:.4f}; max RMSE "
                     f"{summary['bend_plane_rmse_max_mm']:.2f} mm")
    if 'inside_95_fraction' in summary:
        lines.append(f"predicted tip sigma (pressure noise, model floor) median "
                     f"{summary['tip_sigma_mm_median']:.2f} mm; measured tip inside the 95 % "
                     f"ellipsoid in {100 * summary['inside_95_fraction']:.1f} % of samples "
                     "(95 % if noise explained the error)")
    fu = summary.get('fusion')
    if fu:
        lines.append(f"fused {', '.join(f'plate {k}' for k in fu['fused_plates'])} "
                     f"({fu['samples_fused']} samples): held-out plates "
                     f"{fu['held_out_plates']} average {fu['held_out_error_fused_mm']:.2f} mm "
                     f"fused, {fu['held_out_error_open_loop_mm']:.2f} mm open loop on the "
                     f"same samples; {fu['gate_refused']} refused by the gate (held-out "
                     f"{fu['held_out_error_refused_mm']:.2f} mm there), {fu['restarts']} "
                     'restarts')
        lines.append(f"  innovations: mean squared Mahalanobis distance "
                     f"{fu['innovation_nis_mean']:.3g} (about {3 * len(fu['fused_plates'])} "
                     f"where the filter is consistent); fusion "
                     f"{fu['fusion_samples_per_s']:.0f} samples/s")
        for lab, v in fu['estimate_at_end'].items():
            lines.append(f"  {lab} at the end: {v['value']:.4g} +- {v['sigma']:.2g}")
        if 'hidden_tip_force_rms_error_n' in fu:
            lines.append(f"  against the log's hidden tip force (synthetic): RMS error "
                         f"{fu['hidden_tip_force_rms_error_n']:.3g} N; at the end "
                         f"{fu['hidden_tip_force_at_end_n']} N")
    lines.append(f"throughput {summary['samples_per_s']:.0f} samples/s, "
                 f"{summary['realtime_factor']:.1f}x real time")
    for key in ('truncated',):
        if summary.get(key):
            lines.append(f'WARNING: {summary[key]}')
    for key in ('clock_jumps', 'backward_stamps', 'unaligned', 'incomplete_frames',
                'bad_pressures',
                'bad_frames', 'bad_wrenches'):
        if summary.get(key):
            lines.append(f'note: {summary[key]} {key.replace("_", " ")}')
    return '\n'.join(lines)


def write_json(path: Path, summary: dict):
    from softarm_model.cli.common import json_safe
    Path(path).write_text(json.dumps(json_safe(summary), indent=1))


def write_csv(path: Path, r: ReplayResult, channels):
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['t_s', *[f'p_{c}_pa' for c in channels], 'load_n', 'mean_error_m',
                    'tip_error_m', 'tip_model_x', 'tip_model_y', 'tip_model_z',
                    'tip_meas_x', 'tip_meas_y', 'tip_meas_z', 'direction_model_rad',
                    'direction_measured_rad', 'fit_r2', 'fit_rmse_m', 'steady', 'snapped',
                    'multiple_equilibria', 'fit_r2_regression', 'tip_sigma_x_m',
                    'tip_sigma_y_m', 'tip_sigma_z_m', 'mahalanobis2'])
        for i in range(len(r.t_s)):
            w.writerow([f'{r.t_s[i]:.4f}', *r.pressures[i], r.load_n[i], r.mean_error[i],
                        r.tip_error[i], *r.model[i, -1], *r.measured[i, -1],
                        r.direction_model[i], r.direction_measured[i], r.fit_r2[i],
                        r.fit_rmse[i], int(r.steady[i]),
                        int(r.snapped[i]) if len(r.snapped) else 0,
                        int(r.multiple[i]) if len(r.multiple) else 0,
                        r.fit_r2_regression[i] if len(r.fit_r2_regression) else '',
                        *(r.tip_sigma[i] if len(r.tip_sigma) else ('', '', '')),
                        r.mahalanobis2[i] if len(r.mahalanobis2) else ''])


def write_plots(folder: Path, r: ReplayResult, spatial: bool, levels_kpa=(0, 40, 80)):
    """centerlines.png (Fig. 6 style), tip_error.png, and direction.png for spatial arms."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    folder = Path(folder)
    written = []
    fig, ax = plt.subplots(figsize=(5, 5))
    pmax = r.pressures.max(axis=1) / 1e3
    colors = ('k', 'b', 'r', 'g', 'm')
    for lvl, col in zip(levels_kpa, colors):
        ok = np.isfinite(r.tip_error)
        if not ok.any():
            break
        i = int(np.argmin(np.where(ok, np.abs(pmax - lvl), np.inf)))
        h = 0 if not spatial else None
        mx = r.model[i, :, 0] if h == 0 else np.hypot(r.model[i, :, 0], r.model[i, :, 1])
        sx = r.measured[i, :, 0] if h == 0 else np.hypot(r.measured[i, :, 0],
                                                           r.measured[i, :, 1])
        ax.plot(1e3 * mx, 1e3 * r.model[i, :, 2], '-o', color=col, ms=3,
                label=f'model {pmax[i]:.0f} kPa')
        ax.plot(1e3 * sx, 1e3 * r.measured[i, :, 2], ':s', color=col, ms=3,
                label=f'measured {pmax[i]:.0f} kPa')
    ax.set(xlabel='x [mm]' if not spatial else 'radial [mm]', ylabel='z [mm]',
           title='centerlines: model (solid) vs measured (dotted)', aspect='equal')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(folder / 'centerlines.png', dpi=110)
    plt.close(fig)
    written.append(folder / 'centerlines.png')
    fig, ax = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
    ax[0].plot(r.t_s, 1e3 * r.tip_error, lw=0.8, label='tip')
    ax[0].plot(r.t_s, 1e3 * r.mean_error, lw=0.8, label='whole-length average')
    if len(r.tip_sigma) and np.isfinite(r.tip_sigma).any():
        ax[0].plot(r.t_s, 2e3 * np.linalg.norm(r.tip_sigma, axis=1), lw=0.8, ls='--',
                   label='predicted 2 sigma (pressure noise)')
    ax[0].set(ylabel='error [mm]')
    ax[0].legend(fontsize=7)
    ax[1].plot(r.t_s, r.pressures / 1e3, lw=0.8)
    ax[1].set(xlabel='t [s]', ylabel='pressure [kPa]')
    fig.tight_layout()
    fig.savefig(folder / 'tip_error.png', dpi=110)
    plt.close(fig)
    written.append(folder / 'tip_error.png')
    if spatial:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        idx = np.arange(len(r.t_s))
        ax.plot(idx, np.degrees(r.direction_model), '-', lw=1, label='model')
        ax.plot(idx, np.degrees(r.direction_measured), '.', ms=2, label='measured')
        ax.set(xlabel='sample index', ylabel='bend direction [deg]')
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(folder / 'direction.png', dpi=110)
        plt.close(fig)
        written.append(folder / 'direction.png')
    return written


def _diagnostic(out, stamp_ns: int, r: ReplayResult, i: int):
    """/diagnostics for sample ``i``: solved (OK), snapped or on one of several equilibria
    (WARN), or no equilibrium (ERROR), with its tip error."""
    g = bagio.TYPESTORE.types
    if not np.isfinite(r.tip_error[i]):
        level, msg = 2, 'no equilibrium: nothing estimated'
    elif r.snapped[i] or r.multiple[i]:
        level, msg = 1, 'snapped' if r.snapped[i] else 'more than one equilibrium'
    else:
        level, msg = 0, 'solved'
    status = g['diagnostic_msgs/msg/DiagnosticStatus'](
        level=level, name='softarm-replay: estimate', message=msg, hardware_id='replay',
        values=[g['diagnostic_msgs/msg/KeyValue'](key='tip_error_m',
                                                  value=f'{r.tip_error[i]:.6g}')])
    out.write('/diagnostics', stamp_ns, g['diagnostic_msgs/msg/DiagnosticArray'](
        header=bagio.blank('std_msgs/msg/Header', stamp=bagio.blank(
            'builtin_interfaces/msg/Time', sec=int(stamp_ns // 10 ** 9),
            nanosec=int(stamp_ns % 10 ** 9))), status=[status]))


def write_mcap(path: Path, log: LogData, r: ReplayResult, log_samples, meta: dict | None = None,
               frames=None, arm=None, floor=None):
    """The log's input and measurement topics plus the prediction (mocap frame, to overlay):
    ``/softarm/plate_poses`` (PoseArray), ``/softarm/tip`` (PointStamped) and ``/tf``
    (tf2_msgs/TFMessage): ``mocap -> <prefix>base`` at the measured base plate, and the
    node's frames (:mod:`softarm_ros.frames`, default ``softarm_``) ``<prefix>base ->
    <prefix>plate_<k>``, ``<prefix>tip`` as predicted.  The
    output keeps the log's ``custom_data`` (``synthetic`` and all) and adds ``replay``:
    ``meta`` (the arm and the scene).  As the node publishes them: ``/tf_static``
    (``<prefix>base -> <prefix>plate_0``), ``/softarm/markers`` (with ``arm``),
    ``/softarm/tip_pose`` (PoseWithCovarianceStamped, where the covariance is known, with
    the node's model-error ``floor``, default :func:`~softarm_ros.covariance.model_error`) and
    ``/diagnostics`` per sample; and ``/softarm/tip_error`` (std_msgs/Float64 [m]).  The
    Foxglove layout ``config/foxglove/softarm_replay.json`` shows them."""
    import shutil

    from ..frames import arm_frames
    frames = arm_frames() if frames is None else frames
    if floor is None and arm is not None:
        from ..covariance import model_error
        floor = model_error(arm)
    if Path(path).is_dir() and (Path(path) / 'metadata.yaml').is_file():
        shutil.rmtree(path)                  # our own earlier output
    with bagio.BagWriter(Path(path), 'mcap') as out:
        out.metadata({**log.metadata, 'replay': dict(meta or {})})
        for topic, kind, t, raw in log.raw:
            out.write_raw(topic, kind, t, raw)
        static = False
        for i, s in enumerate(log_samples):
            _diagnostic(out, s.stamp_ns, r, i)
            if not np.isfinite(r.tip_error[i]):
                continue
            if not static:                          # the fixed base plate, once
                out.tf('/tf_static', s.stamp_ns, [(frames.base, frames.plate(0),
                                                   (0, 0, 0, 0, 0, 0, 1))])
                static = True
            st = r.states[i] if i < len(r.states) else None
            if st is not None and arm is not None:
                out.write('/softarm/markers', s.stamp_ns, cv.fill_markers(
                    bagio.blank('visualization_msgs/msg/MarkerArray'), st, arm, frames.base,
                    s.stamp_ns, lambda: bagio.blank('visualization_msgs/msg/Marker'),
                    lambda **k: bagio.blank('geometry_msgs/msg/Point', **k),
                    lambda **k: bagio.blank('std_msgs/msg/ColorRGBA', **k)))
            if (st is not None and floor is not None and i < len(r.tip_cov)
                    and np.all(np.isfinite(r.tip_cov[i]))):
                out.write('/softarm/tip_pose', s.stamp_ns, cv.fill_pose_covariance(
                    bagio.blank('geometry_msgs/msg/PoseWithCovarianceStamped'), st,
                    r.tip_cov[i] + floor.covariance, frames.base, s.stamp_ns))
            out.write('/softarm/tip_error', s.stamp_ns,
                      bagio.blank('std_msgs/msg/Float64', data=float(r.tip_error[i])))
            base = s.plates_world[0]
            rot = Rotation.from_quat(base[3:])
            poses = r.model_poses[i].copy()
            poses[:, :3] = rot.apply(poses[:, :3]) + base[:3]
            poses[:, 3:] = (rot * Rotation.from_quat(poses[:, 3:])).as_quat()
            out.pose_array('/softarm/plate_poses', s.stamp_ns, 'mocap', poses)
            out.point('/softarm/tip', s.stamp_ns, 'mocap', poses[-1, :3])
            out.tf('/tf', s.stamp_ns, [('mocap', frames.base, base)] + [
                (frames.base, child, row) for child, row in cv.plate_frames(r.model_poses[i],
                                                                            frames, 1)])
