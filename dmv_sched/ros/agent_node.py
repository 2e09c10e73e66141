"""The ``agent`` executable: one DMV cooperative-localization agent per robot.

Wiring only: subscriptions, publishers, the GetBelief service and clients, timers and
message conversion around :class:`dmv_sched.protocol.runtime.AgentRuntime` (reorder
buffer, belief-request machine, answering rules, health) and
:class:`dmv_sched.core.agent.AgentCore` (the same code the offline engine runs). Per
robot, in its namespace (``/robotN``, or any listed in ``team_namespaces``):

subscriptions (each accepts QoS overrides: ``qos_overrides./<topic>.subscription.*``)
    ``odom`` (nav_msgs/Odometry: v = twist.linear.x [m/s], w = twist.angular.z
    [rad/s], their variances with use_odometry_covariance) and ``odom_input``
    (geometry_msgs/TwistStamped, replays), ``measurements``
    (dmv_sched_interfaces/RelativeMeasurementArray), ``ground_truth``
    (geometry_msgs/PoseStamped; only to initialize when init_from_ground_truth),
    ``initialpose`` and ``set_pose`` (geometry_msgs/PoseWithCovarianceStamped:
    (re-)initialize), ``/landmarks`` (sensor_msgs/PointCloud2), every teammate's
    ``<its namespace>/trace`` (dmv_sched_interfaces/TraceMetadata), and with publish_tf
    ``/tf`` and ``/tf_static`` (the robot's odom -> base chain).
publications
    ``trace`` (TraceMetadata), ``pose`` (geometry_msgs/PoseWithCovarianceStamped,
    map_frame), ``odometry`` (nav_msgs/Odometry, map_frame -> base_frame),
    ``schedule`` (dmv_sched_interfaces/ScheduleDecision), ``/tf`` (map -> odom or
    map -> base), ``/diagnostics`` (diagnostic_msgs/DiagnosticArray).
service
    ``get_belief`` (dmv_sched_interfaces/GetBelief); clients of every teammate's
    ``get_belief`` (``call_async``, so the executor keeps serving teammates meanwhile).

Bad data is rejected, counted by reason and reported in ``/diagnostics``; the node
never stops on it.
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, TransformStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.serialization import serialize_message
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Bool
from tf2_msgs.msg import TFMessage

from dmv_sched.core.agent import Metadata, landmark_map
from dmv_sched.core.belief import Belief
from dmv_sched.core.motion import MotionNoise
from dmv_sched.errors import DmvSchedError
from dmv_sched.protocol.answering import ResultCode
from dmv_sched.protocol.frames import FrameTree, Planar, map_transform
from dmv_sched.protocol.reorder import InputKind
from dmv_sched.protocol.runtime import AgentRuntime, StepCost
from dmv_sched.ros import convert
from dmv_sched.ros.agent_settings import agent_scheduler, agent_settings
from dmv_sched.ros.declare import StartupParameterNode
from dmv_sched.ros.lifecycle import rss_mb, run_executable
from dmv_sched.ros.params import AGENT_PARAMS
from dmv_sched.ros.qos import (
    LATCHED_QOS,
    METADATA_QOS,
    OUTPUT_QOS,
    POSE_INPUT_QOS,
    STREAM_QOS,
    TF_QOS,
    TF_STATIC_QOS,
)
from dmv_sched.ros.viz import maybe_agent_viz
from dmv_sched_interfaces.msg import RelativeMeasurementArray, ScheduleDecision, TraceMetadata
from dmv_sched_interfaces.srv import GetBelief

SUMMARY = (
    'DMV cooperative-localization agent: propagates odometry, broadcasts trace metadata, '
    'answers GetBelief, schedules teammate measurements (q of m) and publishes pose.'
)

INPUT_QOS = STREAM_QOS
steady_now = time.monotonic
#: every subscription takes QoS overrides from parameters (REP-2003: a live robot's
#: best-effort sensor topics connect with
#: -p qos_overrides./ns/odom.subscription.reliability:=best_effort)
OVERRIDES = QoSOverridingOptions.with_default_policies()


class AgentNode(StartupParameterNode):
    """One robot's agent (see the module docstring)."""

    def __init__(self) -> None:
        """Declare and validate parameters, build the runtime, wire the interfaces."""
        super().__init__('agent')
        p = self.declare_startup_parameters(AGENT_PARAMS)  # read-only, typed, validated
        self.cfg = agent_settings(p, self.get_namespace(), self.get_fully_qualified_name())
        self.settings = self.cfg.runtime
        self.robot_id, self.team = self.settings.robot_id, self.settings.team
        self.teammates = self.cfg.teammates
        self.scheduler = agent_scheduler(p, self.robot_id)
        self.runtime = AgentRuntime(self.settings, self.cfg.core, self.scheduler, self, self)
        self.diagnostics_period = float(p['diagnostics_period'])
        self._setup_interfaces()
        core = self.cfg.core
        # publish_markers: path and markers for rviz2 / Foxglove (dmv_sched/ros/viz.py)
        self.viz = maybe_agent_viz(self, p, self.robot_id, self.cfg.frame_id, core.use_landmarks)
        self.get_logger().info(
            f'robot {self.robot_id} of team {list(self.team)}: scheduler {self.scheduler.name}, '
            f'q={core.q}, metadata {self.settings.variant}, beliefs {self.settings.form}, '
            f'landmarks {"on" if core.use_landmarks else "off"}'
        )

    def _setup_interfaces(self) -> None:
        def sub(msg_type, topic, callback, qos, **kw):
            return self.create_subscription(
                msg_type, topic, callback, qos, qos_overriding_options=OVERRIDES, **kw
            )

        cfg = self.cfg
        # raw: the three fields are read from the CDR bytes (no message objects per readout)
        sub(TwistStamped, 'odom_input', self.on_odom, INPUT_QOS, raw=True)
        sub(Odometry, 'odom', self.on_odometry_msg, INPUT_QOS)
        sub(RelativeMeasurementArray, 'measurements', self.on_meas, INPUT_QOS)
        sub(PoseWithCovarianceStamped, 'initialpose', self.on_initial_pose, POSE_INPUT_QOS)
        sub(PoseWithCovarianceStamped, 'set_pose', self.on_initial_pose, POSE_INPUT_QOS)
        self.gt_sub = None
        self.ground_truth_wanted(self.settings.init_from_ground_truth)
        # every agent reads the map (one latched message), so landmark measurements are
        # told apart from unknown targets; only use_landmarks agents fuse them
        # the team's namespace: ours without its last part (a namespace a launch pushed)
        team_ns = self.get_namespace().rstrip('/').rpartition('/')[0]
        sub(PointCloud2, f'{team_ns}/landmarks', self.on_landmarks, LATCHED_QOS)
        ns = cfg.namespaces  # robot id -> namespace (team_namespaces resolved)
        # raw: read from the CDR bytes, whose length is the size counted (no re-serializing)
        self.meta_subs = {
            j: sub(
                TraceMetadata,
                f'{ns[j]}/trace',
                lambda raw, j=j: self.on_metadata(raw, j),
                METADATA_QOS,
                raw=True,
            )
            for j in self.teammates
        }
        # the last odometry (for the odometry output's twist) and the robot's frames
        self.last_twist = (0.0, 0.0, (0.0, 0.0))
        self.frames = FrameTree()
        self.tf_pub = None
        if cfg.publish_tf:
            self.tf_pub = self.create_publisher(TFMessage, '/tf', TF_QOS)
            sub(TFMessage, '/tf', self.on_tf, TF_QOS)
            sub(TFMessage, '/tf_static', self.on_tf_static, TF_STATIC_QOS)
        self.odometry_pub = self.create_publisher(Odometry, 'odometry', OUTPUT_QOS)
        self.trace_pub = self.create_publisher(TraceMetadata, 'trace', METADATA_QOS)
        self.pose_pub = self.create_publisher(PoseWithCovarianceStamped, 'pose', OUTPUT_QOS)
        self.sched_pub = self.create_publisher(ScheduleDecision, 'schedule', OUTPUT_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', OUTPUT_QOS)
        # latched: the bag player (and `dmv-sched team`) start the replay once all are ready
        self.ready_pub = self.create_publisher(Bool, 'ready', LATCHED_QOS)
        self.create_service(GetBelief, 'get_belief', self.on_get_belief)
        group = MutuallyExclusiveCallbackGroup()
        self.clients_ = {
            j: self.create_client(GetBelief, f'{ns[j]}/get_belief', callback_group=group)
            for j in self.teammates
        }
        self.team_ready = False
        self.started = steady_now()
        self.missing_said: set[int] = set()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.02, self.on_tick, clock=steady)
        self.create_timer(self.diagnostics_period, self.publish_diagnostics, clock=steady)

    # -- subscriptions -> runtime --------------------------------------------------------
    def on_odom(self, raw: bytes) -> None:
        """Odometry readout (v, w) of a replay (serialized TwistStamped): the model's noise."""
        try:
            t_ns, v, w = convert.twist_stamped_from_cdr(raw)
        except convert.Rejected as err:
            self.runtime.reject(err.reason, str(err))
            return
        if not (math.isfinite(v) and math.isfinite(w)):
            self.runtime.reject('bad_odometry', f'odometry v={v!r} w={w!r} is not finite')
            return
        self.last_twist = (v, w, None)
        self.runtime.push(t_ns, InputKind.ODOMETRY, (v, w))

    def on_odometry_msg(self, msg: Odometry) -> None:
        """nav_msgs/Odometry: its twist, with its covariance when use_odometry_covariance."""
        use_cov = self.cfg.use_odometry_covariance
        try:
            v, w, var = convert.odometry_twist(msg, use_cov)
        except convert.Rejected as err:
            self.runtime.reject(err.reason, str(err))
            return
        payload: tuple = (v, w)
        if var is not None:
            sv, sw = math.sqrt(var[0]), math.sqrt(var[1])
            payload = (v, w, MotionNoise(alpha_v=0.0, sigma_w=sw, sigma_v_min=sv))
        elif use_cov:
            counters = self.runtime.counters
            counters['odometry_covariance_fallback'] += 1  # zero or invalid
            n = counters['odometry_covariance_fallback']
            if n == 1:
                self.get_logger().warning(
                    f'odometry on {self.odom_topic}: twist covariance '
                    f'[0]={msg.twist.covariance[0]!r}, [35]={msg.twist.covariance[35]!r} is '
                    f'zero or invalid; the motion model (alpha_v, sigma_w) is used (#{n})'
                )
        self.last_twist = (v, w, var)
        self.runtime.push(convert.stamp_ns(msg.header.stamp), InputKind.ODOMETRY, payload)

    def on_initial_pose(self, msg: PoseWithCovarianceStamped) -> None:
        """Initialpose / set_pose: (re-)initialize the estimator; a bad pose is rejected."""
        try:
            x, P, t = convert.initial_pose_from_msg(
                msg, self.cfg.frame_id, self.settings.initial_covariance
            )
        except convert.Rejected as err:
            self.runtime.reject(err.reason, f'robot {self.robot_id}: {err}')
            return
        self.runtime.set_pose(x, P, t, 'initialpose/set_pose')

    def on_tf_static(self, msg: TFMessage) -> None:
        """/tf_static: transforms that hold at any time."""
        self.on_tf(msg, static=True)

    def on_tf(self, msg: TFMessage, static: bool = False) -> None:
        """/tf: keep the transforms of the robot's own frames (not map's)."""
        for tf in msg.transforms:
            parent = tf.header.frame_id.lstrip('/')
            if parent == self.cfg.frame_id:
                continue  # ours and the teammates' (map -> *)
            r, q = tf.transform.translation, tf.transform.rotation
            yaw = convert.quaternion_to_yaw(q.x, q.y, q.z, q.w)
            if not all(math.isfinite(v) for v in (r.x, r.y, yaw)):
                continue
            self.frames.add(
                parent,
                tf.child_frame_id.lstrip('/'),
                Planar(float(r.x), float(r.y), yaw),
                convert.stamp_ns(tf.header.stamp),
                static=static,
            )

    def on_meas(self, msg: RelativeMeasurementArray) -> None:
        """A group of relative measurements."""
        try:
            t, meas, bad = convert.measurements_from_msg(
                msg, self.robot_id, self._noise_for, self.cfg.use_message_covariance
            )
        except convert.Rejected as err:
            self.runtime.reject(err.reason, str(err))
            return
        for reason, n in bad.items():
            self.runtime.counters[f'rejected_{reason}'] += n
        if meas:
            self.runtime.push(t, InputKind.MEASUREMENTS, meas)

    @property
    def odom_topic(self) -> str:
        """The resolved odom topic (for messages)."""
        return self.resolve_topic_name('odom')

    def _noise_for(self, target_id: int) -> np.ndarray:
        """R of a measurement of ``target_id``: teammate or landmark noise."""
        return self.cfg.R_robot if target_id in self.team else self.cfg.R_landmark

    def on_gt(self, msg: PoseStamped) -> None:
        """Ground truth: used to initialize (init_from_ground_truth), again after a time jump."""
        if not self.runtime.wants_ground_truth:
            return
        x = convert.pose_to_array(msg.pose)
        if not np.all(np.isfinite(x)):
            self.runtime.reject('bad_ground_truth', f'ground truth {x.tolist()} is not finite')
            return
        self.runtime.push(convert.stamp_ns(msg.header.stamp), InputKind.GROUND_TRUTH, x)

    def on_landmarks(self, msg: PointCloud2) -> None:
        """The landmark map (once, latched)."""
        from dmv_sched.io.bag import decode_landmarks

        try:
            lms = decode_landmarks(msg)
        except DmvSchedError as err:
            self.runtime.reject('bad_landmarks', str(err))
            return
        self.runtime.set_landmarks(landmark_map(lms))
        if self.viz is not None:
            self.viz.on_landmarks(lms)

    def on_metadata(self, raw: bytes, j: int) -> None:
        """Metadata (serialized TraceMetadata) on teammate j's trace topic, validated (id j)."""
        try:
            md = convert.metadata_from_cdr(raw, self.team, self.robot_id, self.settings.variant)
        except convert.Rejected as err:
            self.runtime.reject(err.reason, str(err))
            return
        if md.agent_id != j:
            self.runtime.reject(
                'metadata_wrong_sender',
                f'metadata of id {md.agent_id} on {self.cfg.namespaces[j]}/trace, the topic '
                f'of robot {j}; check robot_id and team_namespaces of that agent',
            )
            return
        self.runtime.on_metadata(md, len(raw))

    def on_tick(self) -> None:
        """Steady-clock tick: discovery (TEAM_READY once), then the runtime's deadlines."""
        if not self.team_ready and self._teammates_discovered():
            self.team_ready = True
            self.get_logger().info(f'all {len(self.teammates)} teammates discovered')
            self.ready_pub.publish(Bool(data=True))  # the player starts the replay after all
            print('TEAM_READY', flush=True)
        elif not self.team_ready:
            self._say_missing_teammates()
        self.runtime.tick()

    def _say_missing_teammates(self) -> None:
        """Once per teammate not found after metadata_timeout: where it was looked for."""
        if steady_now() - self.started < self.settings.metadata_timeout_s:
            return
        for j in self.teammates:
            if j in self.missing_said:
                continue
            ns = self.cfg.namespaces[j]
            missing = [
                what
                for what, there in (
                    (f'{ns}/get_belief (service)', self.clients_[j].service_is_ready()),
                    (f'{ns}/trace (publisher)', self.meta_subs[j].get_publisher_count() > 0),
                )
                if not there
            ]
            if missing:
                self.missing_said.add(j)
                self.runtime.counters['teammates_not_found'] += 1
                self.get_logger().warning(
                    f'teammate robot {j} not found after {self.settings.metadata_timeout_s:g} s: '
                    f'nothing at {" and ".join(missing)}; check that its agent runs and '
                    'team_namespaces (or the /robotN naming) names it'
                )

    def _teammates_discovered(self) -> bool:
        """Every teammate's get_belief server and trace publisher is matched, both ways."""
        # best-effort samples sent before a match are lost, and the first step would miss them
        return self.trace_pub.get_subscription_count() >= len(self.teammates) and all(
            self.clients_[j].service_is_ready() and self.meta_subs[j].get_publisher_count() > 0
            for j in self.teammates
        )

    # -- the runtime's ports (Transport, Outputs) ------------------------------------------
    def send(self, j: int, stamp_ns: int, allow_prediction: bool):
        """GetBelief to teammate j: (future, request bytes), or None without a server."""
        client = self.clients_.get(j)
        if client is None or not client.service_is_ready():
            return None
        req = convert.belief_request(
            GetBelief.Request(), self.robot_id, stamp_ns, self.settings.form, allow_prediction
        )
        future = client.call_async(req)
        future.add_done_callback(lambda f, j=j: self._on_response(j, f))
        return future, len(serialize_message(req))

    def cancel(self, j: int, future) -> None:
        """Forget a request's future."""
        self.clients_[j].remove_pending_request(future)

    def running(self, j: int) -> bool:
        """Teammate j's agent is discovered (its get_belief server is matched)."""
        client = self.clients_.get(j)
        return client is not None and client.service_is_ready()

    def _on_response(self, j: int, future) -> None:
        requests = self.runtime.requests
        if not requests.owns(j, future):
            return  # timed out or resent already
        if future.cancelled() or future.exception() is not None:
            requests.failed(j, future)
            return
        res = future.result()
        code = convert.result_code(res)
        belief, rejected = None, ''
        if code == ResultCode.OK:
            try:
                belief = convert.belief_from_msg(
                    res.belief, j, requests.stamp_ns, self.settings.form
                )
            except convert.Rejected as err:
                self.runtime.reject(err.reason, str(err))
                rejected = err.reason
        requests.answered(j, future, code, len(serialize_message(res)), belief, rejected)

    def publish_metadata(self, md: Metadata) -> None:
        """Broadcast own metadata on trace."""
        msg = TraceMetadata()
        convert.metadata_to_msg(msg, md, self.settings.variant, self.cfg.frame_id)
        self.trace_pub.publish(msg)

    def publish_pose(self, belief: Belief) -> None:
        """The estimate on pose, odometry and /tf."""
        cfg = self.cfg
        out = PoseWithCovarianceStamped()
        out.header.frame_id = cfg.frame_id
        convert.set_stamp(out.header.stamp, belief.stamp_ns)
        convert.fill_pose_with_covariance(out.pose, belief)
        self.pose_pub.publish(out)
        if self.viz is not None:
            self.viz.on_pose(belief)
        odom = Odometry()
        odom.header = out.header
        odom.child_frame_id = cfg.base_frame
        v, w, var = self.last_twist
        if var is None:  # the motion model's noise of that readout
            sv, sw = self.cfg.core.motion_noise.sigmas(v, w)
            var = (sv * sv, sw * sw)
        convert.fill_odometry(odom, belief, v, w, var)
        self.odometry_pub.publish(odom)
        if self.tf_pub is not None:
            self._publish_tf(belief, out.header)

    def _publish_tf(self, belief: Belief, header) -> None:
        """Map -> odom when the robot's odom -> base chain is known (REP-105), else map -> base."""
        cfg = self.cfg
        est = Planar(float(belief.x[0]), float(belief.x[1]), float(belief.x[2]))
        chain = self.frames.chain(cfg.odom_frame, cfg.base_frame, belief.stamp_ns)
        via_odom, tf = map_transform(est, chain)
        t = TransformStamped()
        t.header = header
        t.child_frame_id = cfg.odom_frame if via_odom else cfg.base_frame
        t.transform.translation.x, t.transform.translation.y = tf.x, tf.y
        r = t.transform.rotation
        r.x, r.y, r.z, r.w = convert.yaw_to_quaternion(tf.yaw)
        self.tf_pub.publish(TFMessage(transforms=[t]))

    def publish_decision(self, report, cost: StepCost) -> None:
        """One step's decision on schedule."""
        msg = ScheduleDecision()
        convert.decision_to_msg(
            msg, report, cost, self.robot_id, self.scheduler.name, self.cfg.frame_id
        )
        self.sched_pub.publish(msg)
        if self.viz is not None:
            self.viz.on_decision(report)

    def log(self, warning: bool, text: str) -> None:
        """A log line from the runtime."""
        # one call site per severity: rclpy's logger refuses two severities at one site
        if warning:
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    def ground_truth_wanted(self, wanted: bool) -> None:
        """Subscribe to ground_truth while it is needed to initialize."""
        if wanted and self.gt_sub is None:
            self.gt_sub = self.create_subscription(
                PoseStamped, 'ground_truth', self.on_gt, INPUT_QOS
            )
        elif not wanted and self.gt_sub is not None:
            self.destroy_subscription(self.gt_sub)
            self.gt_sub = None

    # -- service, diagnostics ------------------------------------------------------------
    def on_get_belief(self, request, response):
        """Answer a teammate with bel^-(t) (:mod:`dmv_sched.protocol.answering`); never blocks."""
        a = self.runtime.answer(
            int(request.requester_id),
            convert.stamp_ns(request.stamp),
            bool(request.allow_prediction),
        )
        return convert.belief_response(response, self.robot_id, a, request.form)

    def publish_diagnostics(self) -> None:
        """Counters, latencies and state on /diagnostics."""
        level, message, values = self.runtime.status()
        st = DiagnosticStatus(
            level=bytes([int(level)]),
            name=f'dmv_sched agent robot{self.robot_id}',
            message=message,
            hardware_id=f'robot{self.robot_id}',
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)


def _final_report(node: AgentNode) -> None:
    """One JSON line: counters, latencies, the final belief and memory."""
    rt = getattr(node, 'runtime', None)
    report = {
        'agent': getattr(node, 'robot_id', None),
        'counters': rt.all_counters() if rt else {},
        'latency_ms': rt.latency_summary() if rt else {},
        'belief': rt.final_belief() if rt else None,
        'rss_mb': rss_mb(),
    }
    print(json.dumps(report), flush=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ros2 run dmv_sched agent``."""
    return run_executable(
        'agent', SUMMARY, AGENT_PARAMS, AgentNode, on_exit=_final_report, argv=argv
    )


if __name__ == '__main__':
    sys.exit(main())
