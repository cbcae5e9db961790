# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""softarm_estimator: live arm-shape estimation from pressures and tip loads.

Callbacks hand messages to the input stage (:mod:`softarm_ros.inputs`, shared with the
replay), which queues them (newest wins); a worker thread solves, and
:mod:`softarm_ros.outputs` publishes.
Subscribes ``pressure/<channel>`` (sensor_msgs/FluidPressure) or ``pressures``
(Float64/Float32MultiArray) and ``tip_wrench`` (geometry_msgs/WrenchStamped); publishes
``plate_poses``, ``tip``, ``backbone`` and ``markers`` (only while subscribed) and
``/diagnostics``.  With ``estimation`` on, also ``measured_tip`` (geometry_msgs/
PointStamped, base frame), ``measured_tip_pose`` (geometry_msgs/PoseStamped, base frame) and
``imu/plate_<k>`` (sensor_msgs/Imu) in, and
``estimated_wrench`` (geometry_msgs/WrenchStamped) out, the shape outputs fused
(:mod:`softarm_ros.fusion`).  All names are relative, so namespaces and remapping apply.
"""
from __future__ import annotations

import sys
import threading
import time

from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.qos import qos_profile_sensor_data
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import FluidPressure, Imu
from std_msgs.msg import Float32MultiArray, Float64MultiArray
from std_srvs.srv import Trigger

import softarm_model as sm

from . import conversions as cv
from .covariance import model_error
from .estimator_core import EstimatorCore
from .fusion import Fusion, FusionConfig
from .inputs import InputConfig, InputStage, coerce
from .noderun import run_node
from .outputs import Outputs
from .parameters import SPECS, check, descriptor


class EstimatorNode(LifecycleNode):
    """Thin ROS edge around :class:`EstimatorCore`, a managed (lifecycle) node.

    *configure* loads the arm and the parameters and prepares the solver kernels;
    *activate* subscribes and starts the solver thread; *deactivate* and *cleanup* undo
    them.  ``autostart`` (default true) runs configure and activate at start-up.
    ``~/reset`` (std_srvs/Trigger) forgets the followed branch: the next cycle solves cold.
    """

    def __init__(self, **kwargs):
        super().__init__('softarm_estimator', **kwargs)
        for spec in SPECS:
            self.declare_parameter(spec.name, spec.default, descriptor(spec))
        bad = [why for s in SPECS if (why := check(s.name, self._p(s.name)))]
        if bad:
            raise sm.ConfigError('; '.join(bad), source='parameters')
        self.arm = self.core = self.stage = self.out = None
        self.fusion = self._wrench_pub = None
        self._over = QoSOverridingOptions.with_default_policies()
        self._subs, self._worker, self._diag_timer, self._failed = [], None, None, None
        self._active = False
        self._wake = threading.Event()
        self._stop = threading.Event()
        self.add_on_set_parameters_callback(self._on_parameters)
        self.create_service(Trigger, '~/reset', self._on_reset)
        if self._p('autostart'):
            for step in (self.trigger_configure, self.trigger_activate):
                if step() != TransitionCallbackReturn.SUCCESS:
                    # one line and exit 2 (run_node), as a plain node's start-up errors
                    raise (self._failed if isinstance(self._failed, sm.SoftarmError) else
                           sm.ConfigError(f'{step.__name__[8:]} failed: {self._failed!r}',
                                          source='softarm_estimator'))

    # ----------------------------------------------------------------- life cycle

    def on_configure(self, state) -> TransitionCallbackReturn:
        """Load the arm and the parameters, create the publishers, prepare the kernels;
        any error is logged, undone and a FAILURE (rclpy would swallow it)."""
        self._failed = None
        try:
            return self._configure()
        except Exception as err:  # noqa: B902 - reported, undone, and the transition fails
            self._failed = err
            self.get_logger().error(f'configure failed: {" ".join(str(err).split())}')
            self._release()
            return TransitionCallbackReturn.FAILURE

    def _configure(self) -> TransitionCallbackReturn:
        arm = sm.load_arm(self._p('arm_config'))
        config = InputConfig.from_values(self._values(), namespace=self.get_namespace())
        self.arm = arm
        self.core = EstimatorCore(arm, config.scene, config.settings)
        self.stage = InputStage(self.core, config)     # the replay's input path too
        self.out = Outputs(self, arm, self._over, config.frames)
        self.out.floor = model_error(arm, self._p('model_position_sigma'),
                                     self._p('model_rotation_sigma'))
        fusion = FusionConfig.from_values(self._values(), arm.n_plates)
        if fusion is not None:
            self.fusion = Fusion(arm, fusion, config.scene)
            self._wrench_pub = self.create_publisher(WrenchStamped, 'estimated_wrench', 10)
            self.get_logger().info(
                f'estimation: {list(fusion.unknown)} from measured_tip, measured_tip_pose'
                + ''.join(f', imu/plate_{k}' for k in fusion.imu_plates))
        self.get_logger().info('preparing the solver kernels before subscribing (compiled on '
                               'a first start, then loaded from the disk cache)')
        self.get_logger().info(f'solver ready in {self._prepare(arm):.1f} s')
        self._diag_timer = self.create_timer(self._p('diagnostics_period'),
                                             self._publish_diagnostics)
        self.get_logger().info(
            f'arm {arm.name!r} ({len(arm.segments)} segments, channels '
            f'{list(arm.channels)}), input {self._p("input_mode")}, frames '
            f'{config.frames.base} (outputs), {config.frames.tip} (tip)')
        self._described = self.stage.describe(_arm_file(self._p('arm_config')))
        self.get_logger().info(
            f'pressure input: {self._described["pressure_conversion"]}'
            + ('' if self._p('pressure_reference') == 'absolute' else
               " (set pressure_reference: absolute for absolute sensors)"))
        self.get_logger().info(f'calibration: {self._described["calibration"]}')
        f = self.out.floor
        self.get_logger().info(
            f'tip_pose covariance floor: {1e3 * f.position_sigma_m:g} mm, '
            f'{f.rotation_sigma_rad:g} rad per axis ({f.source})')
        return TransitionCallbackReturn.SUCCESS

    def _prepare(self, arm) -> float:
        """sm.warm_up(arm), with /diagnostics saying WARN "preparing solver" meanwhile
        (every diagnostics_period: a first start after install compiles for minutes, and
        a silent node reads as a dead one).  Returns the seconds it took."""
        done = threading.Event()
        t0 = time.monotonic()

        def say():
            while True:
                self.out.diagnostics(1, 'preparing solver: loading or compiling the kernels '
                                        f'for arm {arm.name!r} ({time.monotonic() - t0:.0f} s)',
                                     {'arm': arm.name}, self._now())
                if done.wait(self._p('diagnostics_period')):
                    return
        speaker = threading.Thread(target=say, name='softarm_preparing', daemon=True)
        speaker.start()
        try:
            return sm.warm_up(arm)
        finally:
            done.set()
            speaker.join(timeout=2.0)

    def on_activate(self, state) -> TransitionCallbackReturn:
        """Subscribe and start the solver thread (its own stop event: a thread still
        finishing a solve after a deactivate never runs beside the next one)."""
        self._failed = None
        try:
            self._subscribe(self._over)
        except Exception as err:  # noqa: B902 - e.g. a bad QoS override: reported, undone
            self._failed = err
            self.get_logger().error(f'activate failed: {" ".join(str(err).split())}')
            self._halt()
            return TransitionCallbackReturn.FAILURE
        self._stop = threading.Event()
        self._worker = threading.Thread(target=self._work, args=(self._stop,),
                                        name='softarm_solver', daemon=True)
        self._worker.start()
        self._active = True
        self.get_logger().info('active: estimating')
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        """Unsubscribe and stop the solver thread (the followed branch is kept)."""
        self._halt()
        self.get_logger().info('inactive: no estimates until activated')
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        """Destroy the publishers and forget the arm (configure loads it again)."""
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._halt()
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def _halt(self):
        self._active = False
        for sub in self._subs:
            self.destroy_subscription(sub)
        self._subs = []
        self._stop.set()
        self._wake.set()
        if self._worker is not None:
            # A cold solve takes milliseconds, a slow snapping one seconds: the thread has
            # its own stop event, so one that outlives this join ends on its own.
            self._worker.join(timeout=10.0)
            self._worker = None

    def _release(self):
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = None
        if self.out is not None:
            self.out.destroy()
        if self._wrench_pub is not None:
            self.destroy_publisher(self._wrench_pub)
        self.arm = self.core = self.stage = self.out = None
        self.fusion = self._wrench_pub = None

    def _on_reset(self, request, response):
        """~/reset: forget the followed branch; the next cycle solves cold."""
        if self.core is None:
            response.success, response.message = False, 'not configured: nothing to reset'
            return response
        self.core.reset()
        self.get_logger().info('reset: the followed branch is dropped; the next cycle '
                               'solves cold')
        response.success = True
        response.message = 'the followed branch is dropped: the next cycle solves cold'
        return response

    # ----------------------------------------------------------------- set-up helpers

    def _p(self, name):
        return coerce(name, self.get_parameter(name).value)   # max_rate_hz:=100 is 100.0

    def _values(self, **over) -> dict:
        v = {s.name: self._p(s.name) for s in SPECS}
        v.update({k: coerce(k, x) for k, x in over.items()})
        return v

    def _subscribe(self, over):
        sensor = qos_profile_sensor_data
        if self._p('input_mode') == 'array':
            kind = Float64MultiArray if self._p('array_type') == 'float64' else Float32MultiArray
            self._subs.append(self.create_subscription(
                kind, 'pressures', self._on_array, sensor, qos_overriding_options=over))
        else:
            for i, ch in enumerate(self.arm.channels):
                self._subs.append(self.create_subscription(
                    FluidPressure, f'pressure/{ch}', lambda m, i=i: self._on_channel(i, m),
                    sensor, qos_overriding_options=over))
        # Sensor-data QoS (best effort): F/T publishers of either reliability connect.
        self._subs.append(self.create_subscription(
            WrenchStamped, 'tip_wrench', self._on_wrench, sensor, qos_overriding_options=over))
        if self.fusion is not None:
            self._subs.append(self.create_subscription(
                PointStamped, 'measured_tip', self._on_measured_tip, sensor,
                qos_overriding_options=over))
            self._subs.append(self.create_subscription(
                PoseStamped, 'measured_tip_pose', self._on_measured_tip_pose, sensor,
                qos_overriding_options=over))
            for k in self.fusion.config.imu_plates:
                self._subs.append(self.create_subscription(
                    Imu, f'imu/plate_{k}', lambda m, k=k: self._on_imu(k, m), sensor,
                    qos_overriding_options=over))

    # ----------------------------------------------------------------- callbacks: convert, queue

    def _now(self) -> int:
        return self.get_clock().now().nanoseconds

    def _warn(self, why):
        if why:
            self.get_logger().warn(f'input skipped: {why}', throttle_duration_sec=2.0)
            self.out.status(2, f'input skipped: {why}')
        else:
            self._wake.set()

    def _on_array(self, msg):
        self._warn(self.stage.array(msg, self._now()))

    def _on_channel(self, index, msg):
        self._warn(self.stage.channel(index, msg, self._now()))

    def _on_wrench(self, msg):
        why = self.stage.wrench(msg, self._now())
        if why:
            self.get_logger().warn(why, throttle_duration_sec=2.0)

    def _on_measured_tip(self, msg):
        p = msg.point
        self._tip_measurement('measured_tip', msg, lambda stamp, now: self.fusion.submit_tip(
            (p.x, p.y, p.z), None, stamp, now))

    def _on_measured_tip_pose(self, msg):
        p, q = msg.pose.position, msg.pose.orientation
        self._tip_measurement('measured_tip_pose', msg,
                              lambda stamp, now: self.fusion.submit_tip_pose(
                                  (p.x, p.y, p.z), (q.x, q.y, q.z, q.w), stamp, now))

    def _tip_measurement(self, topic, msg, submit):
        """A tip measurement (``topic``) stamped in the base frame goes to ``submit(stamp_ns,
        now_ns)``; in any other frame it is a counted fault; either way, why it was not
        taken is a throttled warning."""
        frames = self.out.frames
        if msg.header.frame_id not in ('', frames.base, frames.plate(0)):
            why = (f'{topic} in frame {msg.header.frame_id!r}: expected the base frame '
                   f'{frames.base!r}')
            self.fusion.stats['faults'] += 1
        else:
            why = submit(cv.input_stamp(msg.header.stamp, self._now()), self._now())
        if why:
            self.get_logger().warn(f'measurement skipped: {why}', throttle_duration_sec=2.0)

    def _on_imu(self, plate, msg):
        a = msg.linear_acceleration
        c = list(msg.linear_acceleration_covariance)
        cov = None if (c[0] <= 0.0 or not any(c)) else [c[0:3], c[3:6], c[6:9]]
        why = self.fusion.submit_imu(plate, (a.x, a.y, a.z), cov,
                                     cv.input_stamp(msg.header.stamp, self._now()),
                                     self._now())
        if why:
            self.get_logger().warn(f'measurement skipped: {why}', throttle_duration_sec=2.0)

    def _on_parameters(self, params) -> SetParametersResult:
        changes = {p.name: coerce(p.name, p.value) for p in params}
        for name, value in changes.items():
            why = check(name, value)
            if why is None and name in ('arm_config', 'input_mode', 'array_type',
                                        'base_frame', 'tip_frame'):
                why = f'{name} is read-only at runtime (restart the node)'
            if why:
                return SetParametersResult(successful=False, reason=why)
        try:
            config = InputConfig.from_values(self._values(**changes),
                                             namespace=self.get_namespace())
        except sm.InputError as err:
            return SetParametersResult(successful=False, reason=str(err))
        if self.core is None:                 # not configured: configure reads them
            return SetParametersResult(successful=True)
        self.core.settings, self.core.scene = config.settings, config.scene
        self.stage.config = config
        if self.out is not None:
            self.out.frames = config.frames
            values = self._values(**changes)
            self.out.floor = model_error(self.arm, values['model_position_sigma'],
                                         values['model_rotation_sigma'])
        if 'diagnostics_period' in changes and self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(float(changes['diagnostics_period']),
                                                 self._publish_diagnostics)
        return SetParametersResult(successful=True)

    # ----------------------------------------------------------------- the solver thread

    def _work(self, stop: threading.Event):
        last = 0.0
        while not stop.is_set():
            if not self._wake.wait(0.1):
                continue
            self._wake.clear()
            wait = 1.0 / self._p('max_rate_hz') - (time.monotonic() - last)
            if wait > 0 and stop.wait(wait):
                break
            core = self.core
            while core is not None and core.has_pending() and not stop.is_set():
                last = time.monotonic()
                try:
                    self._solve_and_publish()
                except Exception as err:  # noqa: B902 - the node must never die on a sample
                    self.get_logger().error(f'solve failed: {err!r}',
                                            throttle_duration_sec=2.0)

    def _solve_and_publish(self):
        force_sigma = self._p('wrench_force_sigma')
        out = self.core.solve_next(sensitivities=(
            (True if force_sigma > 0 else 'pressures') if self.out.wants_covariance()
            else False))
        if out is None:
            return
        if self.core.take_stale_warning():
            self.get_logger().warn('tip wrench older than load_timeout: using configured loads')
        if out.state is None:
            self.get_logger().warn(f'no pose published: {out.problem}',
                                   throttle_duration_sec=2.0)
            self.out.status(2, f'no pose published: {out.problem}', out.sample)
            return
        st = out.state
        fused, open_loop = None, ''
        if self.fusion is not None:
            got = self.fusion.fuse(out.sample.pressures, out.sample.loads,
                                   out.sample.stamp_ns, self._now(), st)
            if got.fallback:
                open_loop = f'; open loop: {got.fallback}'
                self.get_logger().warn(f'open-loop estimate: {got.fallback}',
                                       throttle_duration_sec=2.0)
            st, fused = got.state, got.estimate
        self.out.status(0 if st.validity.in_domain and not open_loop else 1,
                        f'solved ({st.method}, residual {st.residual:.2g} N'
                        + (', reused' if out.reused else '') + ')'
                        + (', fused' if fused is not None else '') + open_loop, out.sample)
        if st.snapped and not out.reused:
            self.get_logger().warn('snap: the followed branch ended at a fold; re-solved '
                                   f'(method {st.method})', throttle_duration_sec=1.0)
        drawn = self.out.estimate(st, out.sample.stamp_ns, self._p('publish_backbone'),
                                  out.sample.variances, force_sigma,
                                  None if fused is None else fused.plate_covariance[-1])
        if fused is not None:
            zero = (0.0, 0.0, 0.0)
            self._wrench_pub.publish(cv.fill_wrench(
                WrenchStamped(), fused.values.get('tip_force', zero),
                fused.values.get('tip_moment', zero), self.out.frames.base,
                out.sample.stamp_ns))
        self.core.stats.backbones += 'backbone' in drawn
        self.core.stats.markers += 'markers' in drawn

    def _publish_diagnostics(self):
        if self.out is None:
            return
        level, message, values = self.core.summary(self._now())
        values.update(self._described)
        if self.fusion is not None:
            values.update(self.fusion.summary())
            if level == 0 and self.fusion.last is None:
                level, message = 1, 'estimation on: no measurement fused yet (open loop)'

        if not self._active:
            level, message = 1, 'inactive (lifecycle): no estimates until activated'
        self.out.diagnostics(level, message, values, self._now())

    def destroy_node(self):
        """Stop the solver thread, then destroy the node."""
        self._halt()
        return super().destroy_node()


def _arm_file(arm_config: str) -> str:
    """The arm file an ``arm_config`` names (a path, or a bundled arm's file)."""
    from pathlib import Path
    if Path(arm_config).is_file():
        return str(Path(arm_config).resolve())
    try:
        return str(sm.bundled_arm_path(arm_config))
    except sm.SoftarmError:
        return arm_config


def main(args=None):
    """Entry point of ``softarm_estimator`` (``ros2 run softarm_ros softarm_estimator``)."""
    # The solver thread must get the GIL promptly after a callback queues an input: the
    # default 5 ms switch interval showed up as ~2 ms median latency.
    sys.setswitchinterval(2e-4)
    return run_node(EstimatorNode, 'softarm_estimator', args)


if __name__ == '__main__':
    sys.exit(main())

