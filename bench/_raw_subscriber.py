"""Bench helper: subscribes (raw, no deserialization) to the given topics and counts.

Usage: _raw_subscriber.py TYPE=TOPIC ... ; prints READY once subscribed, then after
3 s without messages (60 s before the first) one JSON line
{"received": {topic: n}, "first": t, "last": t}.
"""

import importlib
import json
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy


def main() -> int:
    rclpy.init()
    node = Node('bench_subscriber')
    counts = {}
    times = []
    for arg in sys.argv[1:]:
        msgtype, topic = arg.split('=', 1)
        pkg, kind, name = msgtype.split('/')
        cls = getattr(importlib.import_module(f'{pkg}.{kind}'), name)
        durability = (
            DurabilityPolicy.TRANSIENT_LOCAL if topic == '/landmarks' else DurabilityPolicy.VOLATILE
        )
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=durability)
        counts[topic] = 0

        def cb(_msg, topic=topic):
            counts[topic] += 1
            times.append(time.monotonic())

        node.create_subscription(cls, topic, cb, qos, raw=True)
    print('READY', flush=True)
    last = time.monotonic() + 60.0  # the first message may take a while
    seen = 0
    while time.monotonic() - last < 3.0:
        rclpy.spin_once(node, timeout_sec=0.1)
        if len(times) != seen:
            seen, last = len(times), time.monotonic()
    print(
        json.dumps(
            {
                'received': counts,
                'first': times[0] if times else None,
                'last': times[-1] if times else None,
            }
        ),
        flush=True,
    )
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
