# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Synthetic validation logs: the model as truth plus the effects real logs contain.

Protocol (Section 4.1): inflate to ~90 kPa and deflate, three trials, under a constant load.
Perturbations, each sized by a parameter: pressure-sensor noise and resolution (+-0.55 kPa,
0.2 kPa, TruStability), motion-capture noise, an inflation/deflation lag (first-order lag
with different time constants, which makes a hysteresis loop), and actuator-to-actuator
variance (per-channel pressure gain and actuator position jitter in the "true" arm).
Writes a rosbag2 log (MCAP or sqlite3) in the schema of ``bags/README.md`` with metadata
saying it is synthetic.  Command line: ``softarm-synth-log --help``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import softarm_model as sm
from softarm_model.cli import common as cli

from . import bagio

__all__ = ['Protocol', 'Perturbations', 'Imu', 'generate', 'main']


@dataclass(frozen=True)
class Protocol:
    """Pressure ramps: each trial inflates ``channels`` to ``peaks_pa`` and deflates."""

    channels: tuple
    peaks_pa: tuple
    trials: int = 3
    ramp_s: float = 5.0
    hold_s: float = 1.0
    rest_s: float = 1.0
    pressure_rate_hz: float = 100.0
    mocap_rate_hz: float = 50.0
    wrench_rate_hz: float = 10.0


@dataclass(frozen=True)
class Perturbations:
    """Sizes of the injected effects (0 disables one)."""

    pressure_noise_pa: float = 275.0       # 1 sigma; +-0.55 kPa taken as 2 sigma
    pressure_resolution_pa: float = 200.0
    mocap_noise_m: float = 0.0003          # 1 sigma per axis
    lag_inflate_s: float = 0.25            # first-order lag of the arm behind the pressure
    lag_deflate_s: float = 0.6
    channel_gain_sigma: float = 0.03       # actuator-to-actuator variance (pressure gain)
    actuator_jitter_m: float = 0.0003      # actuator position variance in the true arm
    seed: int = 1
    channel_offsets_pa: tuple = ()         # sensor offset per channel, added to the record
    channel_gains: tuple = ()              # true/recorded gain per channel (replaces sigma)


def pressure_schedule(protocol: Protocol) -> tuple[np.ndarray, np.ndarray]:
    """(times [s], commanded pressures (n, n_channels) [Pa]) of the whole protocol."""
    dt = 1.0 / protocol.pressure_rate_hz
    one = np.concatenate([np.linspace(0, 1, int(protocol.ramp_s / dt), endpoint=False),
                          np.ones(int(protocol.hold_s / dt)),
                          np.linspace(1, 0, int(protocol.ramp_s / dt), endpoint=False),
                          np.zeros(int(protocol.rest_s / dt))])
    shape = np.tile(one, protocol.trials)
    t = np.arange(len(shape)) * dt
    return t, shape[:, None] * np.asarray(protocol.peaks_pa, float)[None, :]


def lagged(t, p, tau_up, tau_down):
    """First-order lag with a faster time constant while rising: a hysteresis loop."""
    out = np.empty_like(p)
    out[0] = p[0]
    for k in range(1, len(t)):
        dt = t[k] - t[k - 1]
        tau = np.where(p[k] > out[k - 1], tau_up, tau_down)
        a = 1.0 - np.exp(-dt / np.maximum(tau, 1e-9))
        out[k] = out[k - 1] + a * (p[k] - out[k - 1])
    return out


def _true_arm(arm: sm.Arm, pert: Perturbations, rng) -> sm.Arm:
    """The arm with jittered actuator positions (one offset per side for planar arms)."""
    segs = []
    for seg in arm.segments:
        side: dict = {}
        acts = []
        for a in seg.actuators:
            if arm.planar:      # shift a whole side together: the arm stays mirror-symmetric
                dx = side.setdefault((a.x, a.channel), rng.normal(0, pert.actuator_jitter_m))
                acts.append(sm.Actuator(a.x + dx, a.y, a.channel))
            else:
                acts.append(sm.Actuator(a.x + rng.normal(0, pert.actuator_jitter_m),
                                        a.y + rng.normal(0, pert.actuator_jitter_m), a.channel))
        segs.append(dataclasses.replace(seg, actuators=tuple(acts)))
    return dataclasses.replace(arm, name=arm.name + '_truth', segments=tuple(segs))


@dataclass(frozen=True)
class Imu:
    """An IMU on plate ``plate``: at rest its accelerometer reads the support force,
    ``-R^T g`` in the plate's axes [m/s^2], plus white noise ``noise`` (sigma per axis)
    and a constant ``bias``; recorded on ``/imu/plate_<k>`` at the motion-capture rate."""

    plate: int
    noise: float = 0.02
    bias: tuple = (0.0, 0.0, 0.0)


def generate(arm: sm.Arm, scene: sm.Loads, protocol: Protocol, out: Path, *,
             perturbations: Perturbations = Perturbations(), storage: str = 'mcap',
             layout: str = 'pose_stamped', tip_wrench=None,
             mocap_frame: tuple = ((0.4, 0.1, 0.05), 30.0), arm_file: str = '',
             hidden=(), imu: Imu | None = None) -> dict:
    """Write a synthetic log to ``out``; returns a summary (also stored in the metadata).

    ``tip_wrench`` (force [N], torque [N m]) in the base frame acts on the true arm and is
    recorded on ``/tip_wrench``; ``scene`` loads act but are not recorded (the replay gets
    them from the scene file).  ``hidden``: a schedule of tip forces that act on the true
    arm and are recorded nowhere (the metadata keeps it, for scoring): ``(t_s, (fx, fy,
    fz))`` pairs [s, N], each from its time on.  ``imu``: an :class:`Imu` on a plate
    (the scene's gravity; none: it reads zero).
    """
    pert = perturbations
    hidden = tuple((float(t), tuple(float(x) for x in f)) for t, f in hidden)
    if any(not (math.isfinite(t) and all(math.isfinite(x) for x in f)) for t, f in hidden):
        raise sm.InputError(f'hidden: (time [s], (fx, fy, fz) [N]) pairs of finite numbers, '
                            f'got {hidden}')
    if imu is not None and not 0 <= imu.plate < arm.n_plates:
        raise sm.InputError(f'imu plate {imu.plate} out of range [0, {arm.n_plates - 1}]')
    if tip_wrench is not None:
        scene = dataclasses.replace(scene, tip_force=tuple(np.add(scene.tip_force,
                                                                  tip_wrench[0])),
                                    tip_moment=tuple(np.add(scene.tip_moment, tip_wrench[1])))
    rng = np.random.default_rng(pert.seed)
    idx = [arm.channels.index(c) for c in protocol.channels]
    t, cmd = pressure_schedule(protocol)
    full = np.zeros((len(t), len(arm.channels)))
    full[:, idx] = cmd
    gain = 1.0 + rng.normal(0.0, pert.channel_gain_sigma, len(arm.channels))
    n_ch = len(arm.channels)
    if pert.channel_gains:
        if len(pert.channel_gains) != n_ch:
            raise sm.InputError(f'channel_gains needs {n_ch} values, got '
                                f'{pert.channel_gains}')
        gain = np.asarray(pert.channel_gains, float)
    offsets = np.zeros(n_ch)
    if pert.channel_offsets_pa:
        if len(pert.channel_offsets_pa) != n_ch:
            raise sm.InputError(f'channel_offsets_pa needs {n_ch} values, got '
                                f'{pert.channel_offsets_pa}')
        offsets = np.asarray(pert.channel_offsets_pa, float)
    effective = lagged(t, full, pert.lag_inflate_s, pert.lag_deflate_s) * gain
    truth_arm = _true_arm(arm, pert, rng)
    mocap_every = max(1, int(round(protocol.pressure_rate_hz / protocol.mocap_rate_hz)))
    wrench_every = max(1, int(round(protocol.pressure_rate_hz / protocol.wrench_rate_hz)))
    if hidden:
        states, prev = [], None
        for k, pk in enumerate(effective[::mocap_every]):
            f = _hidden_at(hidden, t[k * mocap_every])
            ld = dataclasses.replace(scene, tip_force=tuple(np.add(scene.tip_force, f)))
            st = sm.solve(truth_arm, pk, ld, start=prev)
            states.append(st)
            prev = st if st.converged else None
    else:
        states = sm.solve_sequence(truth_arm, list(effective[::mocap_every]), scene)
    measured = full + offsets + rng.normal(0.0, pert.pressure_noise_pa, full.shape)
    if pert.pressure_resolution_pa > 0:
        measured = np.round(measured / pert.pressure_resolution_pa) * pert.pressure_resolution_pa
    measured = np.maximum(measured, 0.0)
    (tx, ty, tz), yaw = mocap_frame
    c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    world_base = np.array([[c, -s, 0, tx], [s, c, 0, ty], [0, 0, 1, tz], [0, 0, 0, 1.0]])
    t0 = 1_700_000_000 * 10 ** 9
    meta = {'synthetic': True, 'arm': arm.name, 'arm_file': arm_file,
            'protocol': dataclasses.asdict(protocol), 'perturbations': dataclasses.asdict(pert),
            'channel_gain': gain.tolist(), 'scene': repr(scene),
            'hidden_tip_force': [[t_, list(f)] for t_, f in hidden],
            'imu': None if imu is None else dataclasses.asdict(imu),
            'caveats': 'Synthetic: generated by softarm_model itself plus injected effects. It '
                       'tests the replay pipeline and the metrics (recovering the injected '
                       'error sizes); it cannot validate the model against a real arm.'}
    failed = sum(not s.converged for s in states)
    with bagio.BagWriter(out, storage) as bag:
        bag.metadata(meta)
        for k, tk in enumerate(t):
            stamp = t0 + int(round(tk * 1e9))
            for j, ch in enumerate(arm.channels):
                bag.fluid_pressure(f'/pressure/{ch}', stamp, measured[k, j])
            if tip_wrench is not None and k % wrench_every == 0:
                bag.wrench('/tip_wrench', stamp, 'softarm_base', *tip_wrench)
            if k % mocap_every == 0:
                st = states[k // mocap_every]
                if not st.converged:
                    continue
                poses = _to_world(world_base, st.plate_poses)
                poses[:, :3] += rng.normal(0.0, pert.mocap_noise_m, poses[:, :3].shape)
                if imu is not None:
                    rot = st.rotations[st.plate_index[imu.plate]]
                    g = np.zeros(3) if scene.gravity is None else np.asarray(scene.gravity)
                    a = -(rot.T @ g) + np.asarray(imu.bias, float) + rng.normal(
                        0.0, imu.noise, 3)
                    bag.imu(f'/imu/plate_{imu.plate}', stamp, f'softarm_plate_{imu.plate}',
                            a, imu.noise ** 2)
                if layout == 'pose_array':
                    bag.pose_array('/mocap/plates', stamp, 'mocap', poses)
                else:
                    for i, row in enumerate(poses):
                        bag.pose_stamped(f'/mocap/plate_{i}/pose', stamp, 'mocap', row)
    meta.update(samples=int(len(t)), truth_failures=int(failed), path=str(out))
    return meta


def _hidden_at(hidden, t_s: float) -> tuple:
    """The hidden tip force [N] at ``t_s``: the last entry at or before it (zero before
    the first)."""
    f = (0.0, 0.0, 0.0)
    for start, force in hidden:
        if t_s >= start:
            f = force
    return f


def _to_world(world_base: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Plate poses (x y z qx qy qz qw) from the base frame into the mocap frame."""
    from scipy.spatial.transform import Rotation
    r = Rotation.from_matrix(world_base[:3, :3])
    out = np.empty_like(poses)
    out[:, :3] = poses[:, :3] @ world_base[:3, :3].T + world_base[:3, 3]
    out[:, 3:] = (r * Rotation.from_quat(poses[:, 3:])).as_quat()
    return out


def main(argv=None) -> int:
    """``softarm-synth-log``: write a synthetic validation log for an arm."""
    ap = argparse.ArgumentParser(description='Write a synthetic softarm validation log.')
    ap.add_argument('out', type=Path, help='output rosbag2 directory')
    ap.add_argument('--arm', required=True, help='arm YAML file or bundled arm name')
    ap.add_argument('--scene', type=Path, help='scene loads YAML (gravity, cables, ...)')
    ap.add_argument('--channels', nargs='+', required=True, help='channels to pressurize')
    ap.add_argument('--peaks-kpa', nargs='+', type=float, default=[90.0])
    ap.add_argument('--trials', type=int, default=3)
    ap.add_argument('--storage', choices=['mcap', 'sqlite3'], default='mcap')
    ap.add_argument('--layout', choices=['pose_stamped', 'pose_array'], default='pose_stamped')
    ap.add_argument('--tip-force', nargs=3, type=float, metavar=('X', 'Y', 'Z'),
                    help='N, base frame: a tip load acting and recorded on /tip_wrench')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--offsets-kpa', nargs='+', type=float, default=None,
                    help='sensor offset per arm channel [kPa], added to the recorded pressure')
    ap.add_argument('--gains', nargs='+', type=float, default=None,
                    help='true pressure / recorded pressure per arm channel (replaces the '
                         'random 3 %% gain errors)')
    ap.add_argument('--lag-s', nargs=2, type=float, default=None, metavar=('RISE', 'FALL'),
                    help='first-order lag of the arm behind the pressure [s] (default 0.25 '
                         '0.6)')
    ap.add_argument('--jitter-mm', type=float, default=None,
                    help='actuator position jitter of the true arm [mm] (default 0.3; 0 for '
                         'a calibration known answer without model mismatch)')
    ap.add_argument('--force-scale', type=float, default=None,
                    help="the true arm's actuator force / the arm file's (a lab's batch)")
    ap.add_argument('--hidden-tip-force', nargs='+', type=float, metavar='T_FX_FY_FZ',
                    help='tip forces acting on the true arm and recorded nowhere: groups of '
                         'four numbers, a start time [s] and a force [N] (base frame), e.g. '
                         '0 0.1 0 0  5 0 0 -0.2 (the metadata keeps them for scoring)')
    ap.add_argument('--imu-plate', type=int, default=None,
                    help='record an IMU on this plate (/imu/plate_<k>, sensor_msgs/Imu)')
    ap.add_argument('--imu-noise', type=float, default=0.02,
                    help='IMU accelerometer noise per axis [m/s^2] (default 0.02)')
    ap.add_argument('--imu-bias', nargs=3, type=float, default=(0.0, 0.0, 0.0),
                    metavar=('X', 'Y', 'Z'), help='IMU accelerometer bias [m/s^2]')
    ap.add_argument('--no-perturbations', action='store_true')
    ap.add_argument('--debug', action='store_true', help='show tracebacks of errors')
    return cli.run('softarm-synth-log', _main, ap.parse_args(argv))


def _main(args) -> int:
    if args.out.exists():
        raise sm.InputError(f'{args.out} exists already: choose a new folder or remove it')
    cli.writable(args.out.parent if str(args.out.parent) else Path('.'), 'output folder')
    if not 0 <= args.seed < 2 ** 63:
        raise sm.InputError(f'--seed must be an integer >= 0, got {args.seed}')
    arm = sm.load_arm(args.arm)
    scene = sm.load_scene(args.scene) if args.scene else sm.Loads()
    bad = [c for c in args.channels if c not in arm.channels]
    if bad:
        raise sm.InputError(f'--channels {bad} not in arm {arm.name!r}: {list(arm.channels)}')
    if len(args.peaks_kpa) not in (1, len(args.channels)) or not all(
            0.0 <= p <= 1e3 for p in args.peaks_kpa):
        raise sm.InputError(f'--peaks-kpa needs one or {len(args.channels)} values in '
                            f'[0, 1000] kPa, got {args.peaks_kpa}')
    if args.trials < 1:
        raise sm.InputError(f'--trials must be >= 1, got {args.trials}')
    peaks = args.peaks_kpa * (len(args.channels) if len(args.peaks_kpa) == 1 else 1)
    proto = Protocol(tuple(args.channels), tuple(1e3 * p for p in peaks), trials=args.trials)
    pert = Perturbations(seed=args.seed) if not args.no_perturbations else Perturbations(
        0, 0, 0, 0, 0, 0, 0, args.seed)
    n_ch = len(arm.channels)
    for flag, vals in (('--offsets-kpa', args.offsets_kpa), ('--gains', args.gains)):
        if vals is not None and (len(vals) != n_ch or not all(math.isfinite(v) for v in vals)):
            raise sm.InputError(f'{flag} needs {n_ch} finite values (channels '
                                f'{list(arm.channels)}), got {vals}')
    if args.offsets_kpa is not None and not all(-100.0 <= v <= 100.0 for v in args.offsets_kpa):
        raise sm.InputError(f'--offsets-kpa must lie in [-100, 100] kPa, got {args.offsets_kpa}')
    if args.gains is not None and not all(0.5 <= g <= 2.0 for g in args.gains):
        raise sm.InputError(f'--gains must lie in [0.5, 2], got {args.gains}')
    if args.lag_s is not None and not all(0.0 <= v <= 10.0 for v in args.lag_s):
        raise sm.InputError(f'--lag-s needs two time constants in [0, 10] s, got {args.lag_s}')
    if args.force_scale is not None:
        if not 0.5 <= args.force_scale <= 2.0:
            raise sm.InputError(f'--force-scale must lie in [0.5, 2], got {args.force_scale}')
        truth = dataclasses.replace(arm, law=dataclasses.replace(  # type: ignore[type-var]
            arm.law, force_scale=args.force_scale))
    else:
        truth = arm
    if args.jitter_mm is not None:
        if not 0.0 <= args.jitter_mm <= 5.0:
            raise sm.InputError(f'--jitter-mm must lie in [0, 5] mm, got {args.jitter_mm}')
        pert = dataclasses.replace(pert, actuator_jitter_m=args.jitter_mm / 1e3)
    pert = dataclasses.replace(
        pert, channel_offsets_pa=tuple(1e3 * v for v in args.offsets_kpa or ()),
        channel_gains=tuple(args.gains or ()),
        **({} if args.lag_s is None else dict(lag_inflate_s=args.lag_s[0],
                                              lag_deflate_s=args.lag_s[1])))
    hidden: tuple = ()
    if args.hidden_tip_force:
        v = args.hidden_tip_force
        if len(v) % 4 or not all(math.isfinite(x) for x in v) or any(
                v[i] < 0 for i in range(0, len(v), 4)):
            raise sm.InputError(f'--hidden-tip-force takes groups of four finite numbers (a '
                                f'start time >= 0 s, then fx fy fz in N), got {v}')
        hidden = tuple((v[i], tuple(v[i + 1:i + 4])) for i in range(0, len(v), 4))
    imu = None
    if args.imu_plate is not None:
        if not (math.isfinite(args.imu_noise) and 0.0 <= args.imu_noise <= 10.0):
            raise sm.InputError(f'--imu-noise must lie in [0, 10] m/s^2, got {args.imu_noise}')
        if not all(math.isfinite(b) and abs(b) <= 10.0 for b in args.imu_bias):
            raise sm.InputError(f'--imu-bias must be finite, |b| <= 10 m/s^2, got '
                                f'{args.imu_bias}')
        imu = Imu(args.imu_plate, args.imu_noise, tuple(args.imu_bias))
    meta = generate(truth, scene, proto, args.out, perturbations=pert, storage=args.storage,
                    layout=args.layout, arm_file=args.arm,
                    tip_wrench=None if args.tip_force is None else (args.tip_force, (0, 0, 0)),
                    hidden=hidden, imu=imu)
    print(json.dumps({k: meta[k] for k in ('path', 'samples', 'truth_failures')}))
    return 0


if __name__ == '__main__':
    import sys
    sys.exit(main())
