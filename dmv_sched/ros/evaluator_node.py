"""The ``evaluator`` executable: live and final accuracy, consistency and communication.

Subscribes to every robot's ``pose`` (PoseWithCovarianceStamped), ``ground_truth``
(PoseStamped) and ``schedule`` (ScheduleDecision). The metrics are computed by
the same functions as the offline engine's (:mod:`dmv_sched.sim.metrics`,
:func:`dmv_sched.sim.engine.summarize_decisions`): position and heading
RMSE, 3-DOF NEES and its fraction inside the 95% band, and per decision the
payload numbers/bytes, belief requests, failures and scheduling CPU. A live line
goes to the log every ``report_period``; at shutdown (SIGINT, SIGTERM, or by itself after
the replay: the player's ``replay_end``, then every robot's pose up to it, or at most
``quiet_time`` without a pose, decision or ground truth)
the full report is printed as one JSON line and written to ``output``.
With ``tum_dir`` it also writes every robot's estimate and ground truth as TUM files (the
metric samples, :mod:`dmv_sched.sim.trajectories`; evo reads them), and with ``bag_output``
it records what it reads into an MCAP bag (:class:`dmv_sched.io.record.BagRecorder`):
every robot's pose and schedule and the latched ``landmarks`` as they come (the bytes
received, re-serialized), what a viewer sees (each robot's ``path``, ``markers`` and
``ground_truth_path``, the bytes as received), its ground truth at shutdown from the values
kept.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections import Counter

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from rclpy.clock import Clock, ClockType
from rclpy.serialization import serialize_message
from sensor_msgs.msg import PointCloud2

from dmv_sched.errors import DmvSchedError
from dmv_sched.io.utias import RobotData
from dmv_sched.ros import convert
from dmv_sched.ros.declare import StartupParameterNode
from dmv_sched.ros.lifecycle import STOP, run_executable
from dmv_sched.ros.params import EVALUATOR_PARAMS, resolve_team_namespaces
from dmv_sched.ros.qos import LATCHED_QOS, OUTPUT_QOS
from dmv_sched.ros.qos import STREAM_QOS as INPUT_QOS
from dmv_sched.sim.engine import Decision, summarize_decisions
from dmv_sched.sim.metrics import LiveScore, TrackRecorder, team_metrics
from dmv_sched_interfaces.msg import ScheduleDecision

#: After the replay, with every robot's pose at the end: quiet this long [s, wall] means the
#: agents are done. Longer than an agent's idle flush (idle_flush 1 s, confirmed at the next
#: 20 ms tick) and the steps it releases: the last measurement of a bag sits within the
#: reorder window of the last odometry, so only that flush processes it (with 1.0 s the
#: report was written ~0.1 s before the agents' last decisions)
DONE_QUIET_S = 2.5

SUMMARY = "Scores every robot's pose against ground truth (RMSE, NEES) and sums communication."


class EvaluatorNode(StartupParameterNode):
    """Collects poses, ground truth and decisions; reports metrics."""

    def __init__(self) -> None:
        """Declare parameters and subscribe to every robot's topics."""
        super().__init__('evaluator')
        p = self.declare_startup_parameters(EVALUATOR_PARAMS)  # read-only, typed, validated
        self.p = p
        self.team = tuple(int(v) for v in p['team'])
        self.recorders: dict[int, TrackRecorder] = {}
        self.live = LiveScore()  # the live line's figures
        self.gt: dict[int, list[tuple[int, float, float, float]]] = {r: [] for r in self.team}
        self.decisions: list[Decision] = []
        self.step_wall_ms: list[float] = []
        self.detail: list[list] = []
        self.counters: Counter[str] = Counter()
        self.last_stamp = 0
        self.first_stamp = 0
        names = resolve_team_namespaces(
            p['team_namespaces'],
            self.team,
            self.get_namespace(),
            node=self.get_fully_qualified_name(),
            base=self.get_namespace(),
        )
        self.recorder = None
        self.gt_frame = 'map'
        if p['bag_output']:
            from dmv_sched.io.record import BagRecorder

            self.recorder = BagRecorder(p['bag_output'])  # BagError: refuses to start
            self.create_subscription(
                PointCloud2, 'landmarks', lambda m: self.record('/landmarks', m), LATCHED_QOS
            )
        for r in self.team:
            ns = names[r]  # robot r's namespace (team_namespaces, or robotN here)
            self.create_subscription(
                PoseWithCovarianceStamped,
                f'{ns}/pose',
                lambda m, r=r: self.on_pose(r, m),
                INPUT_QOS,
            )
            self.create_subscription(  # raw: the busiest stream, read from its CDR bytes
                PoseStamped,
                f'{ns}/ground_truth',
                lambda raw, r=r: self.on_gt(r, raw),
                INPUT_QOS,
                raw=True,
            )
            self.create_subscription(
                ScheduleDecision,
                f'{ns}/schedule',
                lambda m, r=r: self.on_decision(r, m),
                INPUT_QOS,
            )
        if self.recorder is not None:
            self.subscribe_viz(names)
        self.gt_paths = None
        if p['publish_paths']:
            from dmv_sched.ros.viz import DEFAULT_RATE_HZ, GroundTruthPaths

            self.gt_paths = GroundTruthPaths(self, names, 'map', DEFAULT_RATE_HZ)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(p['report_period']), self.log_live, clock=steady)
        # the end of the replay: the player's latched replay_end (bag time of its last record)
        self.replay_end_ns: int | None = None
        self.last_pose_ns: dict[int, int] = {}
        self.last_input_wall = self.last_check = time.monotonic()
        # always read (the player waits for this reader before it plays, wait_end_subscribers)
        self.create_subscription(Time, 'replay_end', self.on_replay_end, LATCHED_QOS)
        if p['exit_after_replay']:
            self.create_timer(0.2, self.check_finished, clock=steady)

    def on_replay_end(self, msg: Time) -> None:
        """The player has played its last record."""
        self.replay_end_ns = convert.stamp_ns(msg)
        self.last_input_wall = time.monotonic()
        then = (
            f'finishing once every robot has published its pose up to it (at most '
            f'{self.p["quiet_time"]} s of quiet)'
            if self.p['exit_after_replay']
            else 'running on until stopped (exit_after_replay false)'
        )
        self.get_logger().info(f'replay ended at {self.replay_end_ns * 1e-9:.3f} s; {then}')

    def lagging(self) -> list[int]:
        """Robots whose latest pose is more than 1 s of bag time before the replay's end."""
        end = (self.replay_end_ns or 0) - 1_000_000_000
        return [r for r in self.team if self.last_pose_ns.get(r, 0) < end]

    def check_finished(self) -> None:
        """After the replay's end: report and exit once the agents are done.

        Done: every robot's pose has reached the end and nothing (pose, decision, ground
        truth) came for :data:`DONE_QUIET_S`, or nothing came for ``quiet_time`` (an agent
        that stopped early).
        """
        if self.replay_end_ns is None or STOP:
            return
        now = time.monotonic()
        if now - self.last_check > 0.5:  # we were busy, not the agents quiet: count anew
            self.last_input_wall = max(self.last_input_wall, self.last_check)
        self.last_check = now
        quiet = now - self.last_input_wall
        lagging = self.lagging()
        if (not lagging and quiet >= DONE_QUIET_S) or quiet >= self.p['quiet_time']:
            note = f' (robots {lagging} did not reach the end)' if lagging else ''
            self.get_logger().info(f'replay over and the agents done{note}: final report')
            STOP.request()

    def record(self, topic: str, msg) -> None:
        """With ``bag_output``: write ``msg`` to the bag at its header stamp."""
        if self.recorder is not None and not self.recorder.closed:
            t = convert.stamp_ns(msg.header.stamp)
            self.recorder.write(topic, _msgtype(msg), t, serialize_message(msg))

    def subscribe_viz(self, names: dict[int, str]) -> None:
        """With ``bag_output``: also record what a viewer of the run sees, as received.

        Each robot's ``path`` and ``markers`` (the agents', with ``publish_markers``) and
        ``ground_truth_path`` (this node's own, received over DDS like any viewer's; the
        publishers publish only while subscribed). Raw subscriptions: the CDR bytes go to
        the bag as they came, not deserialized (a path holds up to 2000 poses).
        """
        from nav_msgs.msg import Path
        from visualization_msgs.msg import MarkerArray

        kinds = (
            ('path', Path, 'nav_msgs/msg/Path'),
            ('ground_truth_path', Path, 'nav_msgs/msg/Path'),
            ('markers', MarkerArray, 'visualization_msgs/msg/MarkerArray'),
        )
        for r in self.team:
            for name, cls, msgtype in kinds:
                self.create_subscription(
                    cls,
                    f'{names[r]}/{name}',
                    lambda raw, r=r, name=name, msgtype=msgtype: self.record_raw(
                        r, name, msgtype, raw
                    ),
                    OUTPUT_QOS,
                    raw=True,
                )

    def record_raw(self, r: int, name: str, msgtype: str, raw: bytes) -> None:
        """Record robot ``r``'s ``name`` message (CDR bytes) at its stamp.

        A path's header stamp (its last pose's), a marker array's first marker's; one
        without (an empty array) at the robot's latest pose stamp.
        """
        if self.recorder is None or self.recorder.closed:
            return
        from dmv_sched.io.record import cdr_sequence_length, cdr_stamp_ns

        if name == 'markers':
            t = cdr_stamp_ns(raw, 4) if cdr_sequence_length(raw) else 0
        else:
            t = cdr_stamp_ns(raw)
        self.recorder.write(f'/robot{r}/{name}', msgtype, t or self.last_pose_ns.get(r, 0), raw)

    def on_pose(self, r: int, msg: PoseWithCovarianceStamped) -> None:
        """Record a robot's estimate."""
        self.last_input_wall = time.monotonic()
        self.record(f'/robot{r}/pose', msg)
        t = convert.stamp_ns(msg.header.stamp)
        try:
            b = convert.belief_from_pose_with_covariance(msg.pose, t)
        except (convert.Rejected, DmvSchedError):
            self.counters['rejected_pose'] += 1
            return
        rec = self.recorders.get(r)
        if rec is None:
            t0 = int(self.p['start_time_ns']) or t
            rec = self.recorders[r] = TrackRecorder(t0, int(self.p['record_period'] * 1e9))
        rec.add(t, b.x, b.P)
        self.last_pose_ns[r] = max(self.last_pose_ns.get(r, 0), t)
        self.counters['poses'] += 1
        self.last_stamp = max(self.last_stamp, t)
        self.first_stamp = self.first_stamp or t

    def on_gt(self, r: int, raw: bytes) -> None:
        """Record ground truth (CDR bytes of a PoseStamped; input: not done while it comes).

        Ground truth is the busiest stream (~75 Hz per robot, 5x in a replay): on a loaded
        machine a backlog of it can outlast the poses, and a report written while it still
        arrives judges the estimate on a part of the window. Read from the bytes
        (:func:`convert.pose_stamped_from_cdr`), not deserialized: less CPU per sample.
        """
        self.last_input_wall = time.monotonic()
        try:
            t, frame, x, y, yaw = convert.pose_stamped_from_cdr(raw)
        except convert.Rejected as err:
            self.counters[f'rejected_{err.reason}'] += 1
            return
        row = (t, x, y, yaw)
        self.gt[r].append(row)
        self.gt_frame = frame or 'map'
        if self.gt_paths is not None:
            self.gt_paths.frame_id = self.gt_frame
            self.gt_paths.add(r, *row)
        self.counters['ground_truth'] += 1

    def on_decision(self, r: int, m: ScheduleDecision) -> None:
        """Record one scheduling decision's accounting."""
        self.last_input_wall = time.monotonic()
        self.record(f'/robot{r}/schedule', m)
        self.detail.append(
            [
                convert.stamp_ns(m.header.stamp) * 1e-9,
                r,
                list(m.candidates),
                list(m.chosen),
                [float(v) for v in m.candidate_trace],
            ]
        )
        self.decisions.append(
            Decision(
                robot=r,
                stamp_ns=convert.stamp_ns(m.header.stamp),
                m=len(m.candidates),
                chosen=list(m.chosen),
                requested=len(m.requested),
                failed=len(m.failed),
                payload_floats=int(m.payload_floats),
                payload_bytes=int(m.payload_bytes),
                sched_cpu_ns=int(round(m.sched_cpu_us * 1e3)),
                prior_trace=m.prior_trace,
                achieved_trace=m.achieved_trace[-1] if m.achieved_trace else m.prior_trace,
                merits=list(m.merit) or None,
            )
        )
        self.counters['overhead_bytes'] += int(m.overhead_bytes)
        for reason in m.failed_reasons:
            self.counters[f'failed_{reason}'] += 1
        self.step_wall_ms.append(m.step_wall_ms)

    def _ground_truth(self, r: int, t_ns: np.ndarray):
        rows = sorted(self.gt.get(r, []))
        data = RobotData.empty(r)
        if rows:
            a = np.array(rows, dtype=object)
            data = RobotData(
                r,
                data.odom_t_ns,
                data.odom_v,
                data.odom_w,
                data.meas_t_ns,
                data.meas_subject,
                data.meas_range,
                data.meas_bearing,
                np.array([v[0] for v in rows], np.int64),
                a[:, 1].astype(float),
                a[:, 2].astype(float),
                a[:, 3].astype(float),
            )
        return data.ground_truth_at(t_ns)

    def tracks(self) -> dict:
        """The sampled tracks so far, per robot."""
        import copy

        return {r: copy.deepcopy(rec).finish(self.last_stamp) for r, rec in self.recorders.items()}

    def save_tracks(self, path: str) -> None:
        """Write the tracks as npz arrays robotN_grid_ns, robotN_stamp_ns, robotN_x, robotN_P."""
        arrays = {}
        for r, tr in self.tracks().items():
            arrays.update(
                {
                    f'robot{r}_grid_ns': tr.grid_ns,
                    f'robot{r}_stamp_ns': tr.stamp_ns,
                    f'robot{r}_x': tr.x,
                    f'robot{r}_P': tr.P,
                }
            )
        np.savez_compressed(path, **arrays)

    def report(self) -> dict:
        """The full report (metrics, decisions, counters)."""
        tracks = self.tracks()
        metrics = team_metrics(tracks, self._ground_truth)
        out = {k: v for k, v in metrics.items() if k != 'series'}
        out.update(summarize_decisions(self.decisions))
        wall = self.step_wall_ms
        if wall:
            out['step_wall_ms_p50'] = float(np.percentile(wall, 50))
            out['step_wall_ms_p99'] = float(np.percentile(wall, 99))
        out['counters'] = dict(sorted(self.counters.items()))
        out['decisions_detail'] = self.detail  # [stamp s, robot, candidates, chosen, their traces]
        out['message_time_s'] = (self.last_stamp - self.first_stamp) * 1e-9
        series = metrics.get('series') or {}
        if 't_s' in series:
            out['series'] = {
                't_s': np.asarray(series['t_s']).tolist(),
                'team_rmse_m': [
                    None if not math.isfinite(v) else float(v) for v in series['team_rmse_m']
                ],
            }
        return out

    def log_live(self) -> None:
        """One line of running figures (not after the replay: the final report comes).

        Scored incrementally (:class:`~dmv_sched.sim.metrics.LiveScore`: the samples new
        since the last line), not by rebuilding the report, whose cost grows with the run.
        """
        if not self.recorders or self.replay_end_ns is not None:
            return
        try:
            self.live.update(self.recorders, self.gt)
        except Exception as err:  # never let a live report kill the node
            self.get_logger().warning(f'live report failed: {err}')
            return
        rmse, band = self.live.rmse_position_m, self.live.nees_in_band
        t = (self.last_stamp - self.first_stamp) * 1e-9
        self.get_logger().info(
            f't={t:.1f} s  rmse={rmse if rmse is None else round(rmse, 4)} m  '
            f'nees_in_band={band if band is None else round(band, 4)}  '
            f'decisions={len(self.decisions)}'
        )


def _msgtype(msg) -> str:
    """``pkg/msg/Type`` of an rclpy message object."""
    mod = type(msg).__module__.split('.')  # pkg.msg._module
    return f'{mod[0]}/msg/{type(msg).__name__}'


def _final_report(node: EvaluatorNode) -> None:
    """Print the report as one JSON line; write it (tracks, TUM files, bag) if asked."""
    text = json.dumps({'evaluator': node.report()}, default=float)
    if node.p['tracks_output']:
        node.save_tracks(node.p['tracks_output'])
    if node.p['tum_dir']:
        from dmv_sched.sim.trajectories import write_team_tum

        rows = write_team_tum(node.p['tum_dir'], node.tracks(), node._ground_truth)
        node.get_logger().info(f'TUM files in {node.p["tum_dir"]}: rows per robot {rows}')
    if node.recorder is not None:
        # ground truth from the numbers kept (a replay's busiest stream: not re-serialized
        # live); poses, decisions and the landmarks were recorded as they came
        for r in node.team:
            node.recorder.write_poses(f'/robot{r}/ground_truth', node.gt[r], node.gt_frame)
        counts = node.recorder.close()
        node.get_logger().info(f'bag {node.p["bag_output"]}: {sum(counts.values())} messages')
    if node.p['output']:
        with open(node.p['output'], 'w') as f:
            f.write(text + '\n')
    print(text, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ros2 run dmv_sched evaluator``."""
    return run_executable(
        'evaluator', SUMMARY, EVALUATOR_PARAMS, EvaluatorNode, on_exit=_final_report, argv=argv
    )


if __name__ == '__main__':
    sys.exit(main())
