"""Test peer: three "live robots" around three agents, and a recorder of what the agents publish.

Usage: live_robot_driver.py OUT_JSON DURATION_S

Plays a synthetic team world (:func:`dmv_sched.sim.world.generate_world`, 3 robots,
seeded) in real time with wall-clock stamps, the way robots would, under
``/fleet/tb3_0..2``: odometry as best-effort ``nav_msgs/Odometry`` on ``odom`` (twist
covariance set), range-bearing sightings on ``measurements``, and the robots' own TF:
``tb3_0/odom -> tb3_0/base_link`` on /tf; ``tb3_1/odom -> tb3_1/base_footprint`` on /tf
with ``tb3_1/base_footprint -> tb3_1/base_link`` on /tf_static; none for tb3_2 (so its
agent must publish map -> base). No ground truth and no /clock: each agent is
initialized through ``initialpose`` (after three malformed ones sent to tb3_0: NaN,
non-PD covariance, wrong frame). It waits until each agent has announced ``ready``
(it sees its teammates). While playing it records /tf, each agent's ``odometry``,
``pose``, ``schedule`` and /diagnostics; after the end it waits 2.5 s more (odometry
stopped: the agents must say so) and writes OUT_JSON.
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped, TransformStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from dmv_sched.core.angles import wrap_angle
from dmv_sched.core.motion import MotionNoise
from dmv_sched.ros import convert
from dmv_sched.sim.world import generate_world
from dmv_sched_interfaces.msg import (
    RelativeMeasurement,
    RelativeMeasurementArray,
    ScheduleDecision,
)

NS = ['/fleet/tb3_0', '/fleet/tb3_1', '/fleet/tb3_2']
SENSOR = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
RELIABLE = QoSProfile(depth=100)
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
ODOM_RATE = 20.0
#: the robots' odometry noise, and the variances their Odometry messages carry
ODOM_NOISE = MotionNoise(alpha_v=0.3, sigma_w=0.05, sigma_v_min=0.02)
TWIST_VAR = (0.02**2, 0.05**2)  # [m^2/s^2, rad^2/s^2]


def tf_msg(parent, child, x, y, yaw, t_ns) -> TransformStamped:
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = parent, child
    convert.set_stamp(t.header.stamp, t_ns)
    t.transform.translation.x, t.transform.translation.y = float(x), float(y)
    r = t.transform.rotation
    r.x, r.y, r.z, r.w = convert.yaw_to_quaternion(yaw)
    return t


def pose_msg(frame, x, cov, t_ns) -> PoseWithCovarianceStamped:
    m = PoseWithCovarianceStamped()
    m.header.frame_id = frame
    convert.set_stamp(m.header.stamp, t_ns)
    m.pose.pose.position.x, m.pose.pose.position.y = float(x[0]), float(x[1])
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = convert.yaw_to_quaternion(float(x[2]))
    m.pose.covariance = [float(v) for v in cov]
    return m


def main() -> int:
    out_path, duration = sys.argv[1], float(sys.argv[2])
    world = generate_world(
        robots=3,
        duration_s=duration + 1.0,
        odom_rate_hz=ODOM_RATE,
        gt_rate_hz=ODOM_RATE,
        meas_rate_hz=2.0,
        landmarks=0,
        arena_m=(4.0, 4.0),
        motion_noise=ODOM_NOISE,
        seed=14,
    )
    robots = [world.robots[r] for r in sorted(world.robots)]  # ids 1, 2, 3
    rclpy.init()
    node = Node('live_driver')
    rec: dict = {
        'tf': {},
        'odometry': {ns: [] for ns in NS},
        'pose_cov': {ns: None for ns in NS},
        'decisions': {ns: [] for ns in NS},
        'diagnostics': {},
        'diag_while_running': {},
        'truth': {ns: [] for ns in NS},
        'odom_tf': {ns: [] for ns in NS},
        'markers': {ns: {'n': 0, 'drawn': {}, 'frames': []} for ns in NS},
        'path': {ns: {'n': 0, 'frame': None, 'poses': 0} for ns in NS},
    }
    playing = [False]

    def on_tf(msg):
        for t in msg.transforms:
            key = f'{t.header.frame_id}->{t.child_frame_id}'
            r, q = t.transform.translation, t.transform.rotation
            yaw = convert.quaternion_to_yaw(q.x, q.y, q.z, q.w)
            e = rec['tf'].setdefault(key, {'n': 0, 'samples': []})
            e['n'] += 1
            if len(e['samples']) < 400:
                e['samples'].append([convert.stamp_ns(t.header.stamp), r.x, r.y, r.z, yaw])

    def on_odometry(ns):
        def cb(m: Odometry):
            p = m.pose.pose
            rec['odometry'][ns].append(
                {
                    't': convert.stamp_ns(m.header.stamp),
                    'frame': m.header.frame_id,
                    'child': m.child_frame_id,
                    'x': [p.position.x, p.position.y, convert.pose_to_array(p)[2]],
                    'cov': list(m.pose.covariance),
                    'twist': [m.twist.twist.linear.x, m.twist.twist.angular.z],
                    'twist_cov': list(m.twist.covariance),
                }
            )

        return cb

    def on_pose(ns):
        def cb(m):
            rec['pose_cov'][ns] = list(m.pose.covariance)

        return cb

    def on_sched(ns):
        def cb(m: ScheduleDecision):
            rec['decisions'][ns].append(
                {'candidates': list(m.candidates), 'chosen': list(m.chosen)}
            )

        return cb

    def on_markers(ns):
        def cb(m: MarkerArray):
            e = rec['markers'][ns]
            e['n'] += 1
            for k in m.markers:  # per marker namespace: the most points drawn
                e['drawn'][k.ns] = max(e['drawn'].get(k.ns, 0), len(k.points))
                if k.header.frame_id not in e['frames']:
                    e['frames'].append(k.header.frame_id)

        return cb

    def on_path(ns):
        def cb(m: Path):
            e = rec['path'][ns]
            e['n'] += 1
            e['frame'], e['poses'] = m.header.frame_id, len(m.poses)

        return cb

    def on_diag(m: DiagnosticArray):
        for st in m.status:
            entry = {'level': int.from_bytes(st.level, 'little'), 'message': st.message}
            entry['values'] = {kv.key: kv.value for kv in st.values}
            rec['diagnostics'][st.name] = entry
            if playing[0]:
                rec['diag_while_running'].setdefault(st.name, []).append(entry['level'])

    node.create_subscription(TFMessage, '/tf', on_tf, RELIABLE)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, RELIABLE)
    ready = {}
    pubs = {}
    for ns in NS:
        node.create_subscription(Odometry, f'{ns}/odometry', on_odometry(ns), RELIABLE)
        node.create_subscription(PoseWithCovarianceStamped, f'{ns}/pose', on_pose(ns), RELIABLE)
        node.create_subscription(ScheduleDecision, f'{ns}/schedule', on_sched(ns), RELIABLE)
        node.create_subscription(MarkerArray, f'{ns}/markers', on_markers(ns), RELIABLE)
        node.create_subscription(Path, f'{ns}/path', on_path(ns), RELIABLE)
        node.create_subscription(
            Bool, f'{ns}/ready', lambda m, ns=ns: ready.__setitem__(ns, m.data), LATCHED
        )
        pubs[ns] = (
            node.create_publisher(Odometry, f'{ns}/odom', SENSOR),
            node.create_publisher(RelativeMeasurementArray, f'{ns}/measurements', RELIABLE),
            node.create_publisher(PoseWithCovarianceStamped, f'{ns}/initialpose', 10),
        )
    tf_pub = node.create_publisher(TFMessage, '/tf', RELIABLE)
    tf_static_pub = node.create_publisher(TFMessage, '/tf_static', LATCHED)

    # wait for the agents: ready (teammates seen) and our streams matched
    deadline = time.monotonic() + 40.0
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        matched = all(p.get_subscription_count() >= 1 for ps in pubs.values() for p in ps)
        if matched and all(ready.get(ns) for ns in NS):
            break
    else:
        print(f'ERROR: agents not ready: {ready}', file=sys.stderr, flush=True)
        return 1
    print('AGENTS_READY', flush=True)

    t0_data = int(robots[0].odom_t_ns[0])
    wall0 = time.time_ns() + 300_000_000
    stamp = lambda t: wall0 + (int(t) - t0_data)  # noqa: E731 - data time -> wall stamp

    tf_static_pub.publish(
        TFMessage(transforms=[tf_msg('tb3_1/base_footprint', 'tb3_1/base_link', 0, 0, 0, wall0)])
    )
    # the initial poses (an operator's 2D Pose Estimate): three malformed, then good ones
    cov = np.zeros(36)
    cov[0] = cov[7] = cov[35] = 0.0004
    first = robots[0]
    x0 = [first.gt_x[0], first.gt_y[0], first.gt_yaw[0]]
    nan_pose = pose_msg('map', [math.nan, 0.0, 0.0], cov, wall0)
    bad_cov = cov.copy()
    bad_cov[1] = bad_cov[6] = 1.0  # |Pxy| > sqrt(Pxx Pyy)
    pubs[NS[0]][2].publish(nan_pose)
    pubs[NS[0]][2].publish(pose_msg('map', x0, bad_cov, wall0))
    pubs[NS[0]][2].publish(pose_msg('tb3_0/odom', x0, cov, wall0))
    for ns, r in zip(NS, robots, strict=True):
        pubs[ns][2].publish(pose_msg('map', [r.gt_x[0], r.gt_y[0], r.gt_yaw[0]], cov, wall0))
    for _ in range(6):
        rclpy.spin_once(node, timeout_sec=0.05)

    # play: odometry (+ odom TF), sightings, in real time
    events = []
    for k, r in enumerate(robots):
        for i, t in enumerate(r.odom_t_ns):
            events.append((int(t), 0, k, i))
        for t in sorted(set(int(v) for v in r.meas_t_ns)):
            events.append((t, 1, k, t))
    events.sort()
    dr = [[0.0, 0.0, 0.0] for _ in NS]  # dead-reckoned odom -> base of each robot
    last_t = [None] * len(NS)
    held = [(0.0, 0.0)] * len(NS)
    end = t0_data + int(duration * 1e9)
    playing[0] = True
    for t, kind, k, i in events:
        if t > end:
            break
        while time.time_ns() < stamp(t):
            rclpy.spin_once(node, timeout_sec=max(0.0, (stamp(t) - time.time_ns()) * 1e-9))
        ns, r = NS[k], robots[k]
        if kind == 0:
            v, w = float(r.odom_v[i]), float(r.odom_w[i])
            if last_t[k] is not None:
                dt = (t - last_t[k]) * 1e-9
                hv, hw = held[k]
                p = dr[k]
                p[0] += dt * hv * math.cos(p[2])
                p[1] += dt * hv * math.sin(p[2])
                p[2] = wrap_angle(p[2] + dt * hw)
            last_t[k], held[k] = t, (v, w)
            m = Odometry()
            m.header.frame_id, m.child_frame_id = f'tb3_{k}/odom', f'tb3_{k}/base_link'
            convert.set_stamp(m.header.stamp, stamp(t))
            p = dr[k]
            m.pose.pose.position.x, m.pose.pose.position.y = p[0], p[1]
            o = m.pose.pose.orientation
            o.x, o.y, o.z, o.w = convert.yaw_to_quaternion(p[2])
            m.twist.twist.linear.x, m.twist.twist.angular.z = v, w
            tc = [0.0] * 36
            tc[0], tc[35] = TWIST_VAR
            m.twist.covariance = tc
            pubs[ns][0].publish(m)
            if k in (0, 1):
                child = 'tb3_0/base_link' if k == 0 else 'tb3_1/base_footprint'
                tf_pub.publish(TFMessage(transforms=[tf_msg(f'tb3_{k}/odom', child, *p, stamp(t))]))
                rec['odom_tf'][ns].append([stamp(t), *p])
            j = int(np.searchsorted(r.gt_t_ns, t))
            if j < len(r.gt_t_ns):
                rec['truth'][ns].append(
                    [stamp(int(r.gt_t_ns[j])), r.gt_x[j], r.gt_y[j], r.gt_yaw[j]]
                )
        else:
            sel = np.flatnonzero(r.meas_t_ns == t)
            arr = RelativeMeasurementArray()
            convert.set_stamp(arr.header.stamp, stamp(t))
            arr.header.frame_id = f'tb3_{k}/base_link'
            arr.observer_id = r.robot_id
            for s in sel:
                mm = RelativeMeasurement()
                mm.observer_id, mm.target_id = r.robot_id, int(r.meas_subject[s])
                mm.range, mm.bearing = float(r.meas_range[s]), float(r.meas_bearing[s])
                arr.measurements.append(mm)
            pubs[ns][1].publish(arr)
    print('PLAYED', flush=True)
    playing[0] = False
    stop = time.monotonic() + 2.5  # odometry stopped: the agents must say so
    while time.monotonic() < stop:
        rclpy.spin_once(node, timeout_sec=0.05)
    with open(out_path, 'w') as f:
        json.dump(rec, f)
    print('DONE', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
