"""The team over DDS: agent latencies, and the highest replay rate matching the offline engine.

For each scheduler and replay rate it runs ``dmv-sched team --compare`` (player, 5 agent
processes and the evaluator on the embedded Dataset 6, paper scenario, a 60 s window)
and prints the agents' wall latencies (propagation; measurement step with scheduling,
belief requests and updates: p50 / p99 over all agents), failed requests, and the
position RMSE difference to the offline engine on the same bag, and the share of the
engine's decisions the agents made identically (same candidates, same choices). The last line names,
per scheduler, the highest rate at which the ROS result is within 5% of the offline one.

    .venv/bin/python bench/bench_team.py [--rates 5,10,20,40] [--schedulers dnn,sg]
        [--executor events|single_threaded]
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path


def run(scheduler: str, rate: float, duration: float, executor: str = 'events') -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'team.json'
        res = subprocess.run(
            [
                sys.executable,
                '-m',
                'dmv_sched.cli',
                'team',
                '--scheduler',
                scheduler,
                '--rate',
                str(rate),
                '--duration',
                str(duration),
                '--compare',
                '--executor',
                executor,
                '--json',
                str(out),
                '--log-dir',
                str(Path(tmp) / 'l'),
            ],
            capture_output=True,
            text=True,
            timeout=1800,
        )
        if res.returncode != 0:
            return {'error': (res.stdout + res.stderr)[-500:]}
        rep = json.loads(out.read_text())
    lat = rep.get('latency_ms', {})

    def worst(key, q):
        vals = [v[key][q] for v in lat.values() if key in v]
        return max(vals) if vals else float('nan')

    return {
        'diff': rep['rmse_relative_difference'],
        'agree': rep.get('decision_agreement') or 0.0,
        'ros_rmse': rep['ros']['rmse_position_m'],
        'off_rmse': rep['offline']['rmse_position_m'],
        'failed': rep['ros']['failed_requests'],
        'cpu_ros': rep['ros'].get('sched_cpu_us_per_decision') or float('nan'),
        'cpu_off': rep['offline'].get('sched_cpu_us_per_decision') or float('nan'),
        'prop_p50': worst('propagation', 'p50'),
        'prop_p99': worst('propagation', 'p99'),
        'step_p50': worst('measurement_step', 'p50'),
        'step_p99': worst('measurement_step', 'p99'),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--rates', default='5,10,20,40')
    ap.add_argument('--schedulers', default='dnn,sg')
    ap.add_argument('--duration', type=float, default=60.0)
    ap.add_argument('--executor', default='events', help='events (the default) or single_threaded')
    args = ap.parse_args()
    print(
        f'{"sched":6s} {"rate":>5s} {"RMSE ROS":>9s} {"offline":>8s} {"diff %":>7s} '
        f'{"same %":>7s} {"failed":>6s} {"prop p50/p99 ms":>16s} {"step p50/p99 ms":>16s} '
        f'{"sched CPU us ROS/offline":>24s}'
    )
    best = {}
    for sched in args.schedulers.split(','):
        for rate in (float(r) for r in args.rates.split(',')):
            r = run(sched, rate, args.duration, args.executor)
            if 'error' in r:
                print(f'{sched:6s} {rate:5.0f}  failed: {r["error"]}')
                continue
            print(
                f'{sched:6s} {rate:5.0f} {r["ros_rmse"]:9.4f} {r["off_rmse"]:8.4f} '
                f'{100 * r["diff"]:7.2f} {100 * r["agree"]:7.1f} {r["failed"]:6d} '
                f'{r["prop_p50"]:7.3f}/{r["prop_p99"]:<8.3f} '
                f'{r["step_p50"]:7.2f}/{r["step_p99"]:<8.2f} '
                f'{r["cpu_ros"]:10.1f}/{r["cpu_off"]:<10.1f}',
                flush=True,
            )
            if r['diff'] < 0.05:
                best[sched] = max(best.get(sched, 0.0), rate)
    for sched, rate in best.items():
        print(f'highest rate with ROS within 5% of offline, {sched}: {rate:.0f}x')
    return 0


if __name__ == '__main__':
    sys.exit(main())
