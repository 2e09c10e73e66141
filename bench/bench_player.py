"""bag_player throughput: the full Dataset 6 message rate at 10x, a subscriber keeping up.

Builds (once, cached) the full MRCLAM Dataset 6 bag, then for each rate plays a window
of it through ``bag_player`` into a separate subscriber process (raw subscriptions to
every topic) and checks that every message arrived. Prints messages/s published and
received, the achieved replay speed and the player's worst lag behind schedule.

    .venv/bin/python bench/bench_player.py [--window 300] [--rates 10,20,40]
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from ament_index_python.packages import get_package_prefix

HERE = Path(__file__).resolve().parent


def full_bag() -> Path:
    from dmv_sched.io.bag import write_bag
    from dmv_sched.io.embedded import cache_root
    from dmv_sched.io.utias import load_default_dataset

    path = cache_root() / 'bags' / 'mrclam6_full_real'
    if not (path / 'metadata.yaml').is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        write_bag(load_default_dataset(), path, overwrite=True)
    return path


def run(bag: Path, rate: float, window: float, start: float) -> dict:
    from dmv_sched.io.bag import bag_info

    info = bag_info(bag)
    topics = [f'{t.msgtype}={t.topic}' for t in info.topics.values()]
    env = os.environ.copy()
    env.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    sub = subprocess.Popen(
        [sys.executable, str(HERE / '_raw_subscriber.py'), *topics],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        assert sub.stdout.readline().strip() == 'READY'
        player = Path(get_package_prefix('dmv_sched')) / 'lib' / 'dmv_sched' / 'bag_player'
        t0 = time.monotonic()
        res = subprocess.run(
            [
                str(player),
                '--ros-args',
                '-p',
                f'bag:={bag}',
                '-p',
                f'rate:={rate}',
                '-p',
                f'start_offset:={start}',
                '-p',
                f'duration:={window}',
                '-p',
                'wait_subscribers:=1',
                '-p',
                'wait_ready:=false',
                '-p',
                'wait_end_subscribers:=0',
                '-p',
                'drain_time:=0.5',
            ],
            capture_output=True,
            text=True,
            env=env,
            timeout=3600,
        )
        wall = time.monotonic() - t0
        if res.returncode != 0:
            raise RuntimeError(res.stderr[-2000:])
        summary = json.loads(res.stdout.strip().splitlines()[-1])['bag_player']
        out, _ = sub.communicate(timeout=120)
        got = json.loads(out.strip().splitlines()[-1])
    finally:
        if sub.poll() is None:
            sub.kill()
    received = sum(got['received'].values())
    span = (got['last'] - got['first']) if got['first'] else float('nan')
    return {
        'rate': rate,
        'window_s': window,
        'published': summary['messages'],
        'received': received,
        'lost': summary['messages'] - received,
        'published_per_s': summary['messages_per_s'],
        'received_per_s': received / span if span else float('nan'),
        'achieved_speed': window / summary['wall_s'],
        'max_lag_s': summary['max_lag_s'],
        'wall_s': round(wall, 1),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--window', type=float, default=300.0, help='bag seconds to play (default 300)')
    ap.add_argument('--start', type=float, default=100.0, help='window start [s] (default 100)')
    ap.add_argument('--rates', default='10,20,40', help='replay rates (default 10,20,40)')
    args = ap.parse_args()
    bag = full_bag()
    print(
        f'bag: {bag} (full Dataset 6, real measurements); window {args.window:.0f} s '
        f'from {args.start:.0f} s'
    )
    print(
        f'{"rate":>6s} {"published":>10s} {"received":>9s} {"lost":>5s} {"pub msg/s":>10s} '
        f'{"recv msg/s":>10s} {"speed":>7s} {"max lag s":>9s}'
    )
    for rate in (float(r) for r in args.rates.split(',')):
        r = run(bag, rate, args.window, args.start)
        print(
            f'{r["rate"]:6.0f} {r["published"]:10d} {r["received"]:9d} {r["lost"]:5d} '
            f'{r["published_per_s"]:10.0f} {r["received_per_s"]:10.0f} '
            f'{r["achieved_speed"]:6.1f}x {r["max_lag_s"]:9.3f}',
            flush=True,
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
