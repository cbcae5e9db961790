# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""``softarm-replay BAG --arm ARM``: replay a validation log and report the paper's metrics."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import softarm_model as sm
from softarm_model.cli import common as cli
from softarm_model.yamlio import load_scene, load_yaml

from ..covariance import model_error
from ..inputs import InputConfig, defaults, load_params
from . import fuse as fz
from . import report
from .logread import LogError, TopicMap, read_log
from .run import replay, summarize
from .tables import LEVELS_KPA, paper_table


def _positive_time(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f'must be a finite time > 0 s, got {text!r}')
    return v


def _pressure_list(text: str) -> tuple:
    try:
        v = tuple(float(x) for x in text.split(','))
    except ValueError:
        v = ()
    if not v or not all(math.isfinite(x) and 0 <= x <= 1e4 for x in v):
        raise argparse.ArgumentTypeError(f'must be comma-separated pressures in kPa, e.g. '
                                         f'0,40,80; got {text!r}')
    return v


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='softarm-replay', description=__doc__.split('\n')[0])
    ap.add_argument('bag', type=Path, help='rosbag2 directory (mcap or sqlite3) or .mcap file')
    ap.add_argument('--arm', help='arm YAML file or bundled arm name (default: the '
                    "parameter file's arm_config)")
    ap.add_argument('--params', type=Path,
                    help="the node's parameter file (config/softarm_estimator.yaml): input "
                         'scale, offset, frames, timeouts, solver settings and loads, so the '
                         'log replays as the node ran')
    ap.add_argument('--scene', type=Path, help='scene loads YAML (gravity, cables, friction); '
                    "replaces the parameter file's loads")
    ap.add_argument('--topics', type=Path, help='YAML mapping of topic names (bags/README.md)')
    ap.add_argument('--out', type=Path, help='report folder (default: <bag>_replay); written '
                    'whole at the end, or not at all')
    ap.add_argument('--tolerance', type=_positive_time, default=0.05,
                    help='s: a measurement pairs with pressures at most this old')
    ap.add_argument('--steps', type=cli.int_in(1, 100000), default=None,
                    help='RK4 steps per segment (default: the parameter file, else '
                         f'{sm.DEFAULT_STEPS})')
    ap.add_argument('--levels-kpa', type=_pressure_list, default=LEVELS_KPA,
                    help="held levels of the paper's Tables 1-3, e.g. 0,40,80 (default)")
    ap.add_argument('--min-bend-mm', type=cli.nonnegative, default=0.0,
                    help='bend direction only where both tips are this far off the base axis '
                         '(default 0: every sample)')
    ap.add_argument('--mocap-sigma-mm', type=cli.nonnegative, default=0.3,
                    help='motion-capture noise per axis [mm] in the 95 %% ellipsoid test '
                         '(default 0.3, the bundled logs)')
    ap.add_argument('--no-covariance', action='store_true',
                    help='skip the predicted tip covariance per sample (faster)')
    ap.add_argument('--no-plots', action='store_true')
    ap.add_argument('--no-mcap', action='store_true')
    ap.add_argument('--quiet', action='store_true', help='no progress bar')
    ap.add_argument('--no-branch-check', action='store_true',
                    help='skip the cold solve per sample that finds multiple equilibria '
                         '(about 4x faster; snaps are still counted)')
    ap.add_argument('--fuse', metavar='PLATES',
                    help="run the load filter on the named measured plates ('tip', "
                         "'plate_<k>') and IMUs ('imu_<k>': the log's /imu/plate_<k>), "
                         'comma-separated, and score the other plates, held out, against '
                         'motion capture: estimates.csv, fusion.png, the summary')
    ap.add_argument('--fuse-unknown', default='tip_force',
                    help="the filter's unknowns, comma-separated (sm.estimate's names; "
                         'default tip_force)')
    ap.add_argument('--fuse-process-noise', type=cli.nonnegative, default=0.01,
                    help="random walk of each unknown per sqrt(s), as a fraction of its "
                         "default prior sigma (default 0.01: 0.01 N/sqrt(s) for a tip "
                         "force, 100 Pa/sqrt(s) for a pressure offset)")
    cli.add_force(ap)
    ap.add_argument('--debug', action='store_true', help='show tracebacks of errors')
    return cli.run('softarm-replay', _run, ap.parse_args(argv))


def _inputs(args) -> InputConfig:
    """The node's input configuration: its parameter file, then --scene and --steps."""
    values = load_params(args.params) if args.params else defaults()
    if args.steps is not None:
        values['steps'] = args.steps
    if args.arm is None:
        if args.params is None:
            raise sm.ConfigError('give --arm ARM, or --params FILE with arm_config')
        args.arm = values['arm_config']
    scene = load_scene(args.scene) if args.scene else None
    return InputConfig.from_values(values, scene=scene, check_branch=not args.no_branch_check,
                                   source=str(args.params) if args.params else None)


def _run(args) -> int:
    inputs = _inputs(args)
    arm = sm.load_arm(args.arm)
    topics = TopicMap.from_mapping(load_yaml(args.topics, what='topics file') or {},
                                   str(args.topics)) if args.topics else TopicMap()
    bag = args.bag.resolve()
    out = args.out or bag.with_name(bag.name.replace('.mcap', '') + '_replay')
    with cli.output_folder(out, args.force, 'report folder', inputs=(args.bag,)) as tmp:
        summary = _replay(args, inputs, arm, topics, tmp)
    print(f'wrote {out}/summary.json, samples.csv' + ('' if args.no_plots else ', *.png')
          + ('' if args.no_mcap else ', replay_mcap/'))
    return 0 if summary['samples'] > summary['failures'] else 1


def _replay(args, inputs, arm, topics, out: Path) -> dict:
    """Read, replay and write the report into ``out``; the summary."""
    scene = inputs.scene
    bar = None
    if not args.quiet:
        from tqdm import tqdm
        bar = tqdm(desc='reading', unit='msg', leave=False, file=sys.stderr)
    log = read_log(args.bag, arm, topics, inputs=inputs, tolerance_s=args.tolerance,
                   keep_raw=not args.no_mcap, progress=(lambda _t: bar.update(1))
                   if bar is not None else None)
    if not log.samples:
        raise LogError(f'no aligned samples in {args.bag}: {log.unaligned} measurements '
                       f'without pressures in time, {log.bad_pressures} non-finite pressure '
                       f'messages, {log.bad_frames} unusable mocap frames, '
                       f'{log.incomplete_frames} incomplete frames, {log.channel_faults} '
                       f'channel faults, {log.rejected_pressures} rejected pressures'
                       + (f'; {log.truncated}' if log.truncated else ''))
    if bar is not None:
        bar.close()
        bar = tqdm(total=len(log.samples), desc='solving', unit='sample', leave=False,
                   file=sys.stderr)
    sm.warm_up(arm)                          # compile (or load) the kernels before timing
    res = replay(log, arm, inputs.settings, progress=bar.update if bar is not None else None,
                 covariance=not args.no_covariance, mocap_sigma_m=args.mocap_sigma_mm / 1e3)
    if bar is not None:
        bar.close()
    summary = summarize(res, log, min_bend_m=args.min_bend_mm / 1e3)
    fused = None
    if args.fuse:
        plates, imus = fz.parse_fuse(args.fuse, arm.n_plates)
        unknown = tuple(x.strip() for x in args.fuse_unknown.split(',') if x.strip())
        fused = fz.fuse(log, arm, res, plates, unknown, args.mocap_sigma_mm / 1e3,
                        args.fuse_process_noise, imus=imus)
        summary['fusion'] = fz.summarize_fused(fused, arm,
                                               hidden=log.metadata.get('hidden_tip_force'))
    summary['paper_table'] = paper_table(res, log, arm, levels_kpa=args.levels_kpa,
                                         steps=inputs.settings.steps,
                                         tol=inputs.settings.tolerance)
    summary.update(bag=str(args.bag), arm=arm.name, synthetic=bool(log.metadata.get(
        'synthetic')))
    print(report.table(summary))
    report.write_json(out / 'summary.json', summary)
    report.write_csv(out / 'samples.csv', res, arm.channels)
    if fused is not None:
        fz.write_csv(out / 'estimates.csv', fused, res.t_s)
    if not args.no_plots:
        report.write_plots(out, res, spatial=not arm.planar)
        if fused is not None:
            fz.write_plot(out, fused, res.t_s)
    if not args.no_mcap:
        report.write_mcap(out / 'replay_mcap', log, res, log.samples,
                          meta=dict(arm=arm.name, arm_file=str(args.arm),
                                    scene=str(args.scene) if args.scene else None,
                                    params=str(args.params) if args.params else None,
                                    scene_loads=repr(scene)),
                          frames=inputs.frames, arm=arm, floor=model_error(
                              arm, inputs.values['model_position_sigma'],
                              inputs.values['model_rotation_sigma']))
    return summary


if __name__ == '__main__':
    raise SystemExit(main())
