"""Test peer: records what arrives on TwistStamped topics and /clock, prints JSON.

Usage: peer_recorder.py EXPECTED_COUNT TOPIC [TOPIC ...]. Subscribes before
printing READY, exits after EXPECTED_COUNT data messages or 20 s of silence.
"""

import json
import sys
import time

import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock


def main() -> int:
    expected = int(sys.argv[1])
    topics = sys.argv[2:]
    rclpy.init()
    node = Node('recorder')
    records = []
    clocks = []

    def on_msg(topic):
        def cb(msg):
            t = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            records.append((topic, t, msg.twist.linear.x, time.monotonic()))

        return cb

    for topic in topics:
        node.create_subscription(TwistStamped, topic, on_msg(topic), 1000)
    node.create_subscription(
        Clock,
        '/clock',
        lambda m: clocks.append((m.clock.sec * 1_000_000_000 + m.clock.nanosec, time.monotonic())),
        QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
    )
    print('READY', flush=True)
    last = time.monotonic()
    n = 0
    while len(records) < expected and time.monotonic() - last < 20.0:
        rclpy.spin_once(node, timeout_sec=0.1)
        if len(records) != n:
            n, last = len(records), time.monotonic()
    # /clock ticks are published just before the records they precede, on another topic:
    # let the last ones that are still on their way arrive
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({'records': records, 'clocks': clocks}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
