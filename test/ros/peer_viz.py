"""Test peer: records robot 1's pose, path and markers, prints JSON.

Usage: peer_viz.py. Subscribes, prints READY, and exits 4 s after the last message
(60 s at most).
"""

import json
import sys
import time

import rclpy
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from dmv_sched.ros.qos import OUTPUT_QOS


def ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def main() -> int:
    rclpy.init()
    node = Node('viz_peer')
    got = {'poses': [], 'paths': [], 'markers': []}
    state = {'last': time.monotonic()}

    def on_pose(m):
        c = m.pose.covariance
        got['poses'].append(
            [ns(m.header.stamp), m.pose.pose.position.x, m.pose.pose.position.y, c[0], c[1], c[7]]
        )
        state['last'] = time.monotonic()

    def on_path(m):
        poses = [[ns(p.header.stamp), p.pose.position.x, p.pose.position.y] for p in m.poses]
        got['paths'].append({'frame_id': m.header.frame_id, 'poses': poses})
        state['last'] = time.monotonic()

    def on_markers(m):
        got['markers'].append(
            [
                {
                    'ns': k.ns,
                    'id': k.id,
                    'type': k.type,
                    'action': k.action,
                    'frame_id': k.header.frame_id,
                    'stamp': ns(k.header.stamp),
                    'points': [[p.x, p.y] for p in k.points],
                }
                for k in m.markers
            ]
        )
        state['last'] = time.monotonic()

    node.create_subscription(PoseWithCovarianceStamped, '/robot1/pose', on_pose, OUTPUT_QOS)
    node.create_subscription(Path, '/robot1/path', on_path, OUTPUT_QOS)
    node.create_subscription(MarkerArray, '/robot1/markers', on_markers, OUTPUT_QOS)
    print('READY', flush=True)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60.0 and time.monotonic() - state['last'] < 4.0:
        rclpy.spin_once(node, timeout_sec=0.1)
        if not any(got.values()):
            state['last'] = time.monotonic()  # wait for the first message
    print(json.dumps(got), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
