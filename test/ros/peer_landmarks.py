"""Test peer: records the landmark clouds and the odometry count a replay delivers, prints JSON.

Usage: peer_landmarks.py ODOM_TOPIC. Subscribes to ``/landmarks`` as the agents do
(transient local) and to ODOM_TOPIC, prints READY, and exits 3 s after the last odometry
message (30 s at most).
"""

import json
import sys
import time

import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from dmv_sched.io.bag import decode_landmarks
from dmv_sched.ros.qos import LATCHED_QOS, STREAM_QOS


def main() -> int:
    rclpy.init()
    node = Node('landmark_peer')
    clouds, odom = [], []

    def on_cloud(msg: PointCloud2) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        lms = decode_landmarks(msg)
        clouds.append({'stamp_ns': stamp, 'ids': sorted(lms), 'frame_id': msg.header.frame_id})

    node.create_subscription(PointCloud2, '/landmarks', on_cloud, LATCHED_QOS)
    node.create_subscription(
        TwistStamped,
        sys.argv[1],
        lambda m: odom.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec),
        STREAM_QOS,
    )
    print('READY', flush=True)
    t0 = last = time.monotonic()
    n = 0
    while time.monotonic() - t0 < 30.0 and not (odom and time.monotonic() - last > 3.0):
        rclpy.spin_once(node, timeout_sec=0.1)
        if len(odom) != n:
            n, last = len(odom), time.monotonic()
    print(json.dumps({'clouds': clouds, 'odom': odom}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
