# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""README promises that had no test of their own (issue 10): loading protocols, plate
lists and masses, ring orientation, validity warnings, the bundled logs, message
conversions (scale, offset, float32), QoS overrides, softarm-synth-log, kinematics."""
import math
import subprocess
import sys

import numpy as np
import pytest
from test_fuzz import _base_moment_of_loads

import softarm_model as sm
from conftest import ROOT
from softarm_model import kinematics as km
from softarm_ros.frames import arm_frames

G = (0.0, 0.0, -9.81)


# ----------------------------------------------------------------------- the model

def test_both_loading_protocols_reach_the_cold_answer_where_it_is_unique(arms):
    arm, loads = arms['planar_30mm'], sm.Loads(tip_force=(-0.3, 0, 0))
    cold = sm.solve(arm, {'right': 60e3}, loads)
    for protocol in ('pressure_under_load', 'load_at_pressure'):
        st = sm.ramp(arm, {'right': 60e3}, loads, protocol=protocol, n=10)
        assert st.converged and st.start == 'warm'
        assert np.linalg.norm(st.tip_position - cold.tip_position) < 1e-7     # tol-limited


def test_the_two_protocols_end_on_two_equilibria_of_a_bistable_arm(arms):
    """20 mm arm, 0.67 N pulling left, 60 kPa: raising the pressure under the load keeps
    the arm on the loaded side; loading the pressurized arm keeps it curled right."""
    arm, loads = arms['planar_20mm'], sm.Loads(tip_force=(-0.67, 0, 0))
    a = sm.ramp(arm, {'right': 60e3}, loads, protocol='pressure_under_load', n=20)
    b = sm.ramp(arm, {'right': 60e3}, loads, protocol='load_at_pressure', n=20)
    assert a.converged and b.converged
    assert np.linalg.norm(a.tip_position - b.tip_position) > 0.05
    for st in (a, b):           # both balance the load: base moment = r_tip x F
        expect = np.cross(st.tip_position, loads.tip_force)
        assert np.linalg.norm(st.internal_moment[0] - expect) < 1e-8


def test_plates_as_a_list_lie_on_the_unloaded_arc():
    arm = sm.load_arm({'name': 'plates', 'segments': [{
        'length': 0.2, 'plates': [0.0, 0.03, 0.11, 0.2], 'pair': {'width': 0.03}}]})
    st = sm.solve(arm, {'right': 70e3})
    assert np.allclose(arm.plate_s, [0.0, 0.03, 0.11, 0.2])
    lam, kap = st.stretch[0], st.s_curvature[0]
    s = np.array([0.0, 0.03, 0.11, 0.2])
    # Closed-form arc of constant curvature (Eq. 2 integrated): x = lam (1 - cos ks) / k.
    x = lam * (1 - np.cos(kap * s)) / kap
    z = lam * np.sin(kap * s) / kap
    assert np.allclose(st.plate_positions[:, 0], x, atol=1e-12)
    assert np.allclose(st.plate_positions[:, 2], z, atol=1e-12)


def test_plate_masses_weigh_on_the_arm():
    mapping = {'name': 'masses', 'segments': [{
        'length': 0.2, 'plates': 5, 'plate_mass': [0.0, 0.01, 0.02, 0.01, 0.05],
        'pair': {'width': 0.03, 'y': [0.0035, -0.0035]}}]}
    arm = sm.load_arm(mapping)
    loads = sm.Loads(gravity=(-9.81, 0, 0))
    st = sm.solve(arm, {'right': 40e3}, loads)
    assert st.converged and arm.mass == pytest.approx(0.09)
    expect = _base_moment_of_loads(arm, st, loads)       # plate weights at the plates
    assert abs(expect[1]) > 1e-3
    assert np.linalg.norm(st.internal_moment[0] - expect) < 1e-8
    light = sm.solve(sm.load_arm({**mapping, 'segments': [{**mapping['segments'][0],
                                                            'plate_mass': 0.0}]}),
                     {'right': 40e3}, loads)
    assert np.linalg.norm(light.tip_position - st.tip_position) > 1e-3


@pytest.mark.parametrize('start_deg', [0.0, 30.0, -75.0])
def test_ring_start_deg_turns_actuator_one_and_its_bend(start_deg):
    arm = sm.load_arm({'name': 'ring', 'planar': False, 'segments': [{
        'length': 0.2, 'ring': {'radius': 0.02, 'count': 6, 'start_deg': start_deg}}]})
    a1 = arm.segments[0].actuators[0]
    assert math.degrees(math.atan2(a1.y, a1.x)) == pytest.approx(start_deg)
    st = sm.solve(arm, {'a1': 60e3})        # contracting actuator: bends toward it
    tip = st.tip_position
    assert math.degrees(math.atan2(tip[1], tip[0])) == pytest.approx(start_deg, abs=1e-9)


def test_validity_warnings_say_what_the_state_cannot_promise(arms):
    arm = arms['planar_30mm']
    hot = sm.solve(arm, {'right': 130e3})
    assert not hot.validity.in_domain and any('p_max' in w for w in hot.warnings)
    # 80 N of tension stretches the four passive actuators past the tested 5 % (A.2).
    tense = sm.solve(arm, {}, sm.Loads(tip_force=(0.0, 0.0, 80.0)))
    assert tense.converged and tense.validity.max_strain > arm.law.strain_domain[1]
    assert not tense.validity.in_domain and tense.validity.out_of_domain > 0
    assert any('outside the characterized domain' in w for w in tense.warnings)
    calm = sm.solve(arm, {}, sm.Loads(tip_force=(0.0, 0.0, 40.0)))
    assert calm.validity.in_domain and not calm.warnings
    import dataclasses
    only = dataclasses.replace(arm, planar_only=True)
    side = sm.solve(only, {'right': 50e3}, sm.Loads(tip_force=(0, 0.1, 0)))
    assert side.validity.out_of_plane_load == pytest.approx(0.1)
    assert any('out-of-plane' in w for w in side.warnings)


def test_kinematics_relations_of_appendix_b():
    # B.1/B.2 and their inverse, Eq. 7, Eq. 1, and a quaternion of a known rotation.
    h, k_na = -0.015, 8.0
    lam = km.stretch_from_neutral_axis(h, k_na)
    kc = km.base_curvature_from_neutral_axis(h, k_na)
    assert lam == pytest.approx(1 + h * k_na)                       # B.1
    assert 1 / kc == pytest.approx(1 / k_na + h)                     # B.2
    assert np.allclose(km.neutral_axis_from_base_curve(lam, lam * kc), (h, k_na))
    e = km.actuator_strains(lam, lam * kc, np.array([h, 0.015]))
    assert e[0] == pytest.approx(0.0, abs=1e-15)                     # Eq. 7 on the axis
    c, s = math.cos(0.3), math.sin(0.3)
    q = km.rotation_to_quaternion(np.array([[[c, -s, 0], [s, c, 0], [0, 0, 1.0]]]))[0]
    assert np.allclose(q, [0, 0, math.sin(0.15), math.cos(0.15)])


# ------------------------------------------------------------------------ the logs

@pytest.mark.parametrize('name, arm, scene, tip_mm', [
    ('planar_30mm_cable', 'planar_30mm', 'planar_30mm_cable.scene.yaml', (8.0, 15.0)),
    ('spatial_40mm_gravity_tip', 'spatial_40mm', 'spatial_40mm_gravity_tip.scene.yaml',
     (12.0, 22.0)),
])
def test_the_bundled_logs_replay(tmp_path, name, arm, scene, tip_mm):
    """The bundled synthetic logs carry injected lag, noise and gain errors (bags/README);
    their tip errors sit in the band those imply (README: 11.6 and 16.7 mm)."""
    out = tmp_path / 'report'
    res = subprocess.run([sys.executable, '-m', 'softarm_ros.replay.cli',
                          str(ROOT / 'bags' / name), '--arm', arm, '--scene',
                          str(ROOT / 'bags' / scene), '--out', str(out), '--quiet',
                          '--no-plots', '--no-mcap', '--no-branch-check', '--min-bend-mm', '5'],
                         cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    import json
    s = json.loads((out / 'summary.json').read_text())
    assert s['samples'] == 1800 and s['failures'] == 0 and s['synthetic'] is True
    assert tip_mm[0] < s['tip_error_mm'] < tip_mm[1]
    if arm == 'spatial_40mm':
        assert 0.5 < s['direction_rmse_deg'] < 10.0 and s['direction_min_bend_mm'] == 5
        assert 0.9 < s['bend_plane_r2_orthogonal_min'] <= 1.0
        # The plane is 19-54 deg off x: the regression R^2 is close to the orthogonal one,
        # lowest (0.81) for the least bent samples, where 0.3 mm mocap noise is largest.
        assert 0.99 < s['bend_plane_r2_regression_median'] <= 1.0
        assert 0.5 < s['bend_plane_r2_regression_min'] <= 1.0
    rows = {g['pressure_kpa']: g for g in s['paper_table']['rows'] if g['load_n'] > 0.1}
    assert sorted(rows) == [0.0, 40.0, 80.0] and all(g['trials'] == 3 for g in
                                                       (rows[40.0], rows[80.0]))


def test_synth_log_cli_writes_a_log_the_replay_reads(tmp_path):
    scene = tmp_path / 'scene.yaml'
    scene.write_text('gravity: [0, 0, -9.81]\n')
    out = tmp_path / 'mylog'
    res = subprocess.run([sys.executable, '-m', 'softarm_ros.synthetic', str(out), '--arm',
                          'planar_30mm', '--scene', str(scene), '--channels', 'right',
                          '--peaks-kpa', '60', '--trials', '1', '--seed', '4'], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    from softarm_ros.replay import read_log
    log = read_log(out, sm.load_arm('planar_30mm'))
    assert len(log.samples) > 100 and log.metadata['synthetic'] is True
    assert max(s.pressures[1] for s in log.samples) > 50e3


# ------------------------------------------------------------ message conversions

def test_conversions_scale_offset_and_float32():
    from sensor_msgs.msg import FluidPressure
    from std_msgs.msg import Float32MultiArray, Float64MultiArray

    from softarm_ros import conversions as cv
    m = FluidPressure(fluid_pressure=181.325)             # kPa, absolute
    assert cv.pressure_of(m, offset_pa=101325.0, scale=1000.0) == pytest.approx(80e3)
    a32 = Float32MultiArray(data=[0.0, 80.0])
    a64 = Float64MultiArray(data=[0.0, 80.0])
    assert np.array_equal(cv.pressures_of_array(a32, 1000.0), [0.0, 80e3])
    assert np.array_equal(cv.pressures_of_array(a64, 1000.0), [0.0, 80e3])
    assert cv.stamp_to_ns(cv.fill_stamp(m.header.stamp, 7_000_000_123)) == 7_000_000_123


def test_conversions_defaults_and_distinct_components():
    """Each conversion with its defaults (gauge, scale 1) and with every component distinct,
    so that a swapped axis, a sign or a default changed shows (mutation survivors)."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import FluidPressure
    from std_msgs.msg import Float64MultiArray

    from softarm_ros import conversions as cv
    assert cv.pressure_of(FluidPressure(fluid_pressure=12345.5)) == 12345.5
    assert cv.pressure_of(FluidPressure(fluid_pressure=2.0), 0.5, 3.0) == 5.5
    a = Float64MultiArray(data=[1.5, -2.0, 7.25])
    got = cv.pressures_of_array(a)
    assert got.dtype == np.float64 and list(got) == [1.5, -2.0, 7.25]
    assert list(cv.pressures_of_array(a, 2.0, 1.0)) == [2.0, -5.0, 13.5]
    w = WrenchStamped()
    w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = 1.0, 2.0, 3.0
    w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = 4.0, 5.0, 6.0
    f, t = cv.wrench_of(w)
    assert list(f) == [1.0, 2.0, 3.0] and list(t) == [4.0, 5.0, 6.0]
    assert cv.input_stamp(Time(sec=0, nanosec=1), 42) == 1           # only 0 is "unset"
    assert cv.stamp_to_ns(Time(sec=2, nanosec=999_999_999)) == 2_999_999_999
    rows = np.arange(14.0).reshape(2, 7)
    frames = cv.plate_frames(rows, arm_frames(namespace='/a/b/'))
    assert [f for f, _ in frames] == ['a/b/plate_0', 'a/b/plate_1', 'a/b/tip']
    assert np.array_equal(np.array([r for _, r in frames]), rows[[0, 1, 1]])
    assert [f for f, _ in cv.plate_frames(rows, arm_frames('x_'), 1)] == ['x_plate_1', 'x_tip']


def test_one_naming_rule_for_the_arm_frames():
    """<prefix>base, <prefix>plate_<k>, <prefix>tip: prefix tf_prefix verbatim, else the
    namespace and a slash, else softarm_ (the defaults softarm_base and softarm_tip);
    base_frame and tip_frame set by hand win."""
    from softarm_ros.inputs import InputConfig
    f = arm_frames()
    assert (f.base, f.plate(0), f.plate(12), f.tip) == (
        'softarm_base', 'softarm_plate_0', 'softarm_plate_12', 'softarm_tip')
    f = arm_frames(namespace='/lab/arm1')
    assert (f.base, f.plate(3), f.tip) == ('lab/arm1/base', 'lab/arm1/plate_3', 'lab/arm1/tip')
    f = arm_frames('left_', '/arm1')
    assert (f.base, f.tip) == ('left_base', 'left_tip')
    assert arm_frames('', '/arm1', 'world_mount', 'ee').base == 'world_mount'
    assert arm_frames('', '/arm1', 'world_mount', 'ee').tip == 'ee'
    cfg = InputConfig.from_values({}, namespace='/arm2')
    assert (cfg.base_frame, cfg.tip_frame) == ('arm2/base', 'arm2/tip')
    assert InputConfig.from_values({'tf_prefix': 'r_'}).tip_frame == 'r_tip'


def test_plate_and_tip_frames_for_tf(arms):
    from geometry_msgs.msg import TransformStamped

    from softarm_ros import conversions as cv
    st = sm.solve(arms['planar_two_segment'], {'base_right': 50e3, 'tip_left': 30e3},
                  sm.Loads(tip_force=(-0.2, 0, 0)))
    arm1 = arm_frames(namespace='/arm1')
    frames = cv.plate_frames(st, arm1)
    assert [f for f, _ in frames] == [f'arm1/plate_{k}' for k in range(13)] + ['arm1/tip']
    msgs = cv.fill_transforms(st, arm1, 5_000_000_007, TransformStamped)
    # plate 0 is fixed (on /tf_static): /tf carries plates 1.. and the tip
    assert [m.child_frame_id for m in msgs] == [f'arm1/plate_{k}' for k in range(1, 13)] + [
        'arm1/tip']
    for m, row in zip(msgs, list(st.plate_poses[1:]) + [st.plate_poses[-1]]):
        assert m.header.frame_id == 'arm1/base' and m.header.stamp.nanosec == 7
        t, q = m.transform.translation, m.transform.rotation
        # A frame's rotation maps plate axes into the base frame: its z axis is the plate's
        # cross-section normal, the backbone tangent there.
        got = np.array([t.x, t.y, t.z, q.x, q.y, q.z, q.w])
        assert np.allclose(got, row, atol=1e-15)
    qx, qy, qz, qw = st.plate_poses[-1, 3:]
    ez = np.array([2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)])
    assert np.allclose(ez, st.tip_rotation[:, 2], atol=1e-12)
    assert [f for f, _ in cv.plate_frames(st, arm_frames())][-1] == 'softarm_tip'


def test_absolute_sensors_zero_stamps_and_marker_lifetime(arms):
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray

    from softarm_ros import conversions as cv
    assert cv.gauge_offset('absolute', 101325.0, 500.0) == 101825.0
    assert cv.gauge_offset('gauge', 101325.0, 500.0) == 500.0
    assert cv.input_stamp(Time(sec=0, nanosec=0), 42) == 42        # a zero stamp: now
    assert cv.input_stamp(Time(sec=3, nanosec=5), 42) == 3_000_000_005
    st = sm.solve(arms['planar_30mm'], {'right': 40e3})
    msg = cv.fill_markers(MarkerArray(), st, arms['planar_30mm'], 'softarm_base', 1, Marker,
                          Point, ColorRGBA)
    life = {(m.lifetime.sec, m.lifetime.nanosec) for m in msg.markers}
    assert life == {(1, 0)}             # gone from RViz a second after estimates stop
