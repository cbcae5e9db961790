# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Fit an arm's pressure channels (and its law) to a recorded log, with held-out errors.

``softarm-calibrate BAG --arm ARM --fit offsets,gains[,lag][,law] --out DIR``.

The log is read by the replay's reader (the node's input stage, ``--params`` / ``--scene``
as for ``softarm-replay``), with any calibration already in the arm file removed, so the
fit sees the measured pressures.  The fit (:func:`softarm_model.calibration.fit`) uses the
first trials (or the first 60 % of a single-trial log) and reports the errors on the rest.
Writes ``DIR/calibration.json``, ``DIR/calibrated_arm.yaml`` (the arm file plus a
``calibration:`` block that ``load_arm``, the node and the replay apply) and
``DIR/calibration.png``.  ``law`` fits the actuator law's ``force_scale`` (finite
differences: one more solve sweep per Jacobian).

A damaged log (cut, unreadable chunks) or one whose stamps run backwards is refused (exit
1, one line: a fit would identify the damage, not the arm) unless ``--allow-damaged``;
skipped messages are counted in ``calibration.json`` and warned of.  ``DIR`` is written
whole at the end or not at all; an existing one is replaced only with ``--force``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import yaml

import softarm_model as sm
from softarm_model.calibration import FIT_CHOICES, Calibration, fit
from softarm_model.cli import common as cli
from softarm_model.yamlio import load_yaml

from .replay.cli import _inputs, _positive_time
from .replay.logread import LogError, TopicMap, read_log
from .replay.metrics import to_base_frame


class DamagedLog(sm.SoftarmError):
    """The log is damaged or its time runs backwards: no calibration is fitted (exit 1)."""

    exit_code = 1


def _fit_list(text: str) -> tuple:
    items = tuple(x.strip() for x in text.split(',') if x.strip())
    bad = [x for x in items if x not in FIT_CHOICES]
    if bad or not items:
        raise argparse.ArgumentTypeError(f'must be a comma-separated list of '
                                         f'{", ".join(FIT_CHOICES)}; got {text!r}')
    return items


def _arm_mapping(spec: str) -> tuple[dict, str]:
    """The arm file's YAML mapping (a bundled name or a path) and its path."""
    path = Path(spec)
    if not path.is_file():
        path = sm.bundled_arm_path(spec)
    return load_yaml(path, what='arm file'), str(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='softarm-calibrate', description=__doc__.split('\n')[0])
    ap.add_argument('bag', type=Path, help='rosbag2 directory (mcap or sqlite3) or .mcap file')
    ap.add_argument('--arm', help='arm YAML file or bundled arm name (default: the '
                    "parameter file's arm_config)")
    ap.add_argument('--params', type=Path, help="the node's parameter file")
    ap.add_argument('--scene', type=Path, help="scene loads YAML (replaces the parameter "
                    "file's loads)")
    ap.add_argument('--topics', type=Path, help='YAML mapping of topic names (bags/README.md)')
    ap.add_argument('--fit', type=_fit_list, default=('offsets', 'gains'),
                    help=f'what to fit, comma-separated: {", ".join(FIT_CHOICES)}')
    ap.add_argument('--out', type=Path, required=True, help='output folder')
    ap.add_argument('--tolerance', type=_positive_time, default=0.05,
                    help='s: a measurement pairs with pressures at most this old')
    ap.add_argument('--max-samples', type=cli.int_in(20, 100000), default=240,
                    help='fit samples solved per evaluation (evenly spaced), 20-100000')
    ap.add_argument('--mocap-sigma-mm', type=cli.nonnegative, default=0.3,
                    help='motion-capture noise per axis [mm] (the model-error floor is what '
                         'this and the pressure noise leave unexplained; as softarm-replay)')
    ap.add_argument('--no-plots', action='store_true')
    ap.add_argument('--allow-damaged', action='store_true',
                    help='fit a damaged log or one whose time runs backwards (warned of)')
    cli.add_force(ap)
    ap.add_argument('--debug', action='store_true', help='show tracebacks of errors')
    args = ap.parse_args(argv)
    args.steps, args.no_branch_check = None, True
    return cli.run('softarm-calibrate', _run, args)


#: Counts of skipped input a fit is warned of (LogData fields).
SKIPPED = ('bad_pressures', 'rejected_pressures', 'bad_frames', 'incomplete_frames',
           'bad_wrenches', 'channel_faults', 'unaligned')


def _damage(log) -> list:
    """Why the log cannot be trusted for a fit (damage, stamps running backwards)."""
    why = [log.truncated] if log.truncated else []
    if log.clock_jumps:
        why.append(f'{log.clock_jumps} messages stamped before their topic\'s previous one '
                   '(the clock ran backwards)')
    return why


def _run(args) -> int:
    inputs = _inputs(args)
    with cli.output_folder(args.out, args.force, 'output folder', inputs=(args.bag,)) as tmp:
        code = _calibrate(args, inputs, tmp)
    print(f'wrote {args.out}/calibration.json, calibrated_arm.yaml'
          + ('' if args.no_plots else ', calibration.png'))
    return code


def _model_floor(args, raw, res, inputs, topics) -> float | None:
    """The model-error floor of the calibrated arm [m per axis]: replayed through the
    calibration (as the node applies it), its held-out tips against their predicted
    pressure-noise covariance plus the motion capture's
    (:func:`softarm_ros.covariance.fit_position_floor`)."""
    from .covariance import ModelError, fit_position_floor
    from .replay.run import replay
    arm = dataclasses.replace(raw, calibration=res.calibration)
    if res.force_scale is not None:                 # --fit law: the fitted law too
        arm = dataclasses.replace(arm, law=dataclasses.replace(
            arm.law, force_scale=float(res.force_scale)))
    log = read_log(args.bag, arm, topics, inputs=inputs, tolerance_s=args.tolerance)
    held = np.asarray(res.held_out, bool)
    if len(held) != len(log.samples):
        return None
    r = replay(log, arm, dataclasses.replace(inputs.settings, check_branch=False),
               covariance=True, mocap_sigma_m=args.mocap_sigma_mm / 1e3,
               floor=ModelError(0.0, 0.0, 'none'))
    e = r.measured[:, -1] - r.model[:, -1]
    meas = 2.0 * (args.mocap_sigma_mm / 1e3) ** 2 * np.eye(3)      # tip and base plate
    return fit_position_floor(e[held], r.tip_cov[held, :3, :3], meas)


def _calibrate(args, inputs, out: Path) -> int:
    """Read, fit and write into ``out``; the exit code."""
    mapping, arm_path = _arm_mapping(args.arm)
    arm = sm.load_arm(args.arm)
    prior = arm.calibration or Calibration()
    raw = dataclasses.replace(arm, calibration=None)       # fit to the measured pressures
    topics = TopicMap.from_mapping(load_yaml(args.topics, what='topics file') or {},
                                   str(args.topics)) if args.topics else TopicMap()
    log = read_log(args.bag, raw, topics, inputs=inputs, tolerance_s=args.tolerance)
    damage = _damage(log)
    if damage and not args.allow_damaged:
        raise DamagedLog(f'{args.bag}: refused: ' + '; '.join(damage)
                         + ' (--allow-damaged fits it anyway)')
    skipped = {k: int(getattr(log, k)) for k in SKIPPED if getattr(log, k)}
    if len(log.samples) < 20:
        raise LogError(f'{args.bag}: {len(log.samples)} aligned samples; a calibration needs '
                       'at least 20')
    sm.warm_up(arm)
    t = (np.asarray(log.series_t_ns, np.int64) - log.start_ns) / 1e9
    series = np.asarray(log.series_pa, float)
    idx = np.asarray(log.sample_series, int)
    loads = [s.loads for s in log.samples]
    meas = np.array([to_base_frame(s.plates_world) for s in log.samples])
    res = fit(arm, t, series, idx, loads, meas, what=args.fit, prior=prior,
              steps=inputs.settings.steps, tol=inputs.settings.tolerance,
              max_samples=args.max_samples)
    channels = {}
    for name in arm.channels:
        c = res.calibration.channel(name)
        d = dict(offset_pa=c.offset_pa, gain=c.gain, identified=res.identified[name],
                 std=res.std[name])
        if 'lag' in args.fit:
            d.update(lag_rise_s=c.lag_rise_s, lag_fall_s=c.lag_fall_s)
        if not res.identified[name]:
            d['note'] = ('not identified by this log (never pressurized, or the fit cannot '
                         'fix it): left at the prior')
        channels[name] = d
    law = None
    if 'law' in args.fit:
        law = (dict(type=type(arm.law).__name__, force_scale=res.force_scale,
                    std=res.force_scale_std) if res.force_scale is not None else
               dict(note='force_scale not identified by this log: left at the prior',
                    force_scale=float(getattr(arm.law, 'force_scale', 1.0))))
    report: dict[str, object]
    report = dict(arm=arm.name, arm_file=arm_path, log=str(args.bag), fit=list(args.fit),
                  channels=channels, law=law, before=res.before, after=res.after,
                  fit_range=dict(split=res.split, fit_samples=int(res.fit_mask.sum()),
                                 held_out_samples=int(res.held_out.sum()),
                                 fit_until_s=float((log.samples[int(np.flatnonzero(
                                     res.fit_mask)[-1])].stamp_ns - log.start_ns) / 1e9)),
                  evaluations=res.nfev, message=res.message, warnings=list(res.warnings),
                  std_note=('standard errors assume independent residuals and the model '
                            'right; model mismatch biases the estimates beyond them'),
                  synthetic=bool(log.metadata.get('synthetic')),
                  log_damage=damage, skipped_messages=skipped)
    mapping = dict(mapping)
    cal = dataclasses.replace(res.calibration, model_position_sigma_m=_model_floor(
        args, raw, res, inputs, topics))
    report['model_position_sigma_m'] = cal.model_position_sigma_m
    (out / 'calibration.json').write_text(json.dumps(cli.json_safe(report), indent=1))
    mapping['calibration'] = cal.to_mapping()
    if res.force_scale is not None:
        law_spec = dict(mapping.get('actuator_law') or {'type': 'mckibben'})
        law_spec['force_scale'] = float(res.force_scale)
        mapping['actuator_law'] = law_spec
    (out / 'calibrated_arm.yaml').write_text(
        f'# {arm.name} calibrated by softarm-calibrate on {args.bag}\n'
        + yaml.safe_dump(mapping, sort_keys=False))
    sm.load_arm(out / 'calibrated_arm.yaml')            # the file must load as it is used
    if not args.no_plots:
        _plot(out / 'calibration.png', res, log)
    b, a = res.before, res.after
    common = (f"{b['samples']} of {res.held_out.sum()} held-out samples (both solved; "
              f"unsolved: {b['unsolved']} before, {a['unsolved']} after)"
              if b['samples'] < res.held_out.sum() else f"{b['samples']} held-out samples")
    print(f"{common}: whole-length {1e3 * b['mean_error_m']:.2f}"
          f" -> {1e3 * a['mean_error_m']:.2f} mm, tip {1e3 * b['tip_error_m']:.2f} -> "
          f"{1e3 * a['tip_error_m']:.2f} mm")
    if law is not None:
        print(f"  law: force_scale {law['force_scale']:.4f}"
              + ('' if res.force_scale is not None else '  (not identified)'))
    for name, d in channels.items():
        extra = (f", lag {d['lag_rise_s']:.3f} / {d['lag_fall_s']:.3f} s"
                 if 'lag_rise_s' in d else '')
        print(f"  {name}: offset {d['offset_pa']:.0f} Pa, gain {d['gain']:.4f}{extra}"
              + ('' if d['identified'] else '  (not identified)'))
    for w in list(res.warnings) + [f'fitted a damaged log: {d}' for d in damage]:
        print(f'WARNING: {w}')
    for k, v in skipped.items():
        print(f'WARNING: {v} {k.replace("_", " ")} skipped by the reader')
    return 1 if res.warnings or damage else 0    # written, but not a calibration to trust


def _plot(path, res, log):
    """Held-out tip error over time, before and after (the fit's own evaluation)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    ts = np.array([(log.samples[i].stamp_ns - log.start_ns) / 1e9
                   for i in np.flatnonzero(res.held_out)])
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for err, label in zip(res.held_out_tip_error_m, ('before', 'after')):
        ax.plot(ts, 1e3 * err, lw=0.8, label=label)
    ax.set(xlabel='t [s]', ylabel='held-out tip error [mm]', title='calibration')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == '__main__':
    sys.exit(main())
