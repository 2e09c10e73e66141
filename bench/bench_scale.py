"""The offline engine vs team size N: cost per simulated second and metadata traffic per robot.

For each N a synthetic world (:func:`dmv_sched.sim.world.generate_world`, seed 0, the
defaults: 100 Hz odometry, 1 Hz sightings, unlimited sensing range, 15 landmarks) in an
arena whose area grows with N (6 m x 8 m at N = 5, each side scaled by sqrt(N / 5): the same
density), run by the engine (:func:`dmv_sched.sim.engine.run_team`, q = 2) for each
scheduler. Printed per (N, scheduler): CPU time of the process per simulated second, the
real-time factor (simulated s per CPU s: what one free core gives; the wall time on a shared
machine is longer), decisions, candidates per decision, scheduling CPU per decision,
and the metadata traffic: broadcasts each robot sends and deliveries each robot receives per
simulated second, in messages and bytes, at the node's ``metadata_rate`` (10 Hz) and, as the
engine runs, after every event (the paper's protocol: every broadcast reaches every
teammate, N - 1 deliveries each, O(N^2) for the team). With ``--plot`` it writes the figure.

    nice -n 19 .venv/bin/python bench/bench_scale.py [--robots 5,10,20,50] [--duration 60]
        [--schedulers dnn,sg,metadata] [--plot docs/scale.png] [--json out.json]
    .venv/bin/python bench/bench_scale.py --from-json out.json --plot docs/scale.png
"""

import argparse
import json
import math
import sys
import time

from dmv_sched.sim import engine
from dmv_sched.sim.comm import metadata_bytes
from dmv_sched.sim.settings import EngineConfig
from dmv_sched.sim.world import generate_world

NODE_METADATA_HZ = 10.0


class CountingBoard(engine.MetadataBoard):
    """The engine's metadata board, counting what is broadcast."""

    added = 0

    def add(self, md) -> None:
        """Count one broadcast; keep it."""
        CountingBoard.added += 1
        super().add(md)


def run(n: int, scheduler: str, duration: float) -> dict:
    scale = math.sqrt(n / 5.0)
    world = generate_world(robots=n, duration_s=duration, seed=0, arena_m=(6 * scale, 8 * scale))
    config = EngineConfig(scheduler=scheduler, q=2, oracle=False, landmarks_for=(1, 2))
    engine.MetadataBoard = CountingBoard
    CountingBoard.added = 0
    t0, c0 = time.perf_counter(), time.process_time()
    res = engine.run_team(world, config)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    s = res.summary()
    per_msg = metadata_bytes(str(config.metadata_variant))
    sent_event = CountingBoard.added / n / duration  # broadcasts per robot per sim s
    return {
        'robots': n,
        'scheduler': scheduler,
        'sim_s': duration,
        'wall_s': wall,
        'cpu_s': cpu,
        'cpu_ms_per_sim_s': 1e3 * cpu / duration,
        'real_time_factor': duration / cpu,
        'decisions': s.get('decisions', 0),
        'candidates_per_decision': s.get('candidates_per_decision'),
        'sched_cpu_us_per_decision': s.get('sched_cpu_us_per_decision'),
        'rmse_position_m': s.get('rmse_position_m'),
        'metadata_bytes': per_msg,
        'sent_per_robot_hz_event': sent_event,
        'received_per_robot_hz_event': sent_event * (n - 1),
        'received_per_robot_hz_node': NODE_METADATA_HZ * (n - 1),
        'received_bytes_per_robot_s_node': NODE_METADATA_HZ * (n - 1) * per_msg,
        'team_deliveries_hz_node': NODE_METADATA_HZ * n * (n - 1),
    }


def plot(rows: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for sched in dict.fromkeys(r['scheduler'] for r in rows):
        rs = [r for r in rows if r['scheduler'] == sched]
        a.plot([r['robots'] for r in rs], [r['cpu_ms_per_sim_s'] for r in rs], 'o-', label=sched)
    a.set_xlabel('robots N')
    a.set_ylabel('engine CPU time per simulated second [ms]')
    a.axhline(100.0, color='grey', ls='--', lw=0.8, label='10x real time')
    a.set_xscale('log')
    a.set_yscale('log')
    a.legend()
    a.set_title('offline engine cost vs N (q = 2)')
    first = [r for r in rows if r['scheduler'] == rows[0]['scheduler']]
    ns = [r['robots'] for r in first]
    b.plot(ns, [r['received_per_robot_hz_node'] for r in first], 'o-', label='per robot (10 Hz)')
    b.plot(ns, [r['team_deliveries_hz_node'] for r in first], 's-', label='team total (10 Hz)')
    b.set_xlabel('robots N')
    b.set_ylabel('metadata deliveries per second')
    b.set_xscale('log')
    b.set_yscale('log')
    b.legend()
    b.set_title('metadata traffic: N - 1 per robot, N (N - 1) in all')
    from matplotlib.ticker import NullFormatter

    for ax in (a, b):
        ax.set_xticks(ns)
        ax.set_xticklabels([str(v) for v in ns])
        ax.xaxis.set_minor_formatter(NullFormatter())
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--robots', default='5,10,20,50')
    ap.add_argument('--duration', type=float, default=60.0, help='simulated seconds')
    ap.add_argument('--schedulers', default='dnn,sg,metadata')
    ap.add_argument('--plot')
    ap.add_argument('--json')
    ap.add_argument('--from-json', help='only plot the rows of an earlier --json')
    args = ap.parse_args()
    if args.from_json:
        with open(args.from_json) as f:
            plot(json.load(f), args.plot)
        return 0
    rows = []
    print(
        f'{"N":>3s} {"sched":8s} {"CPU ms/s":>9s} {"x real":>7s} {"decis.":>7s} {"cand.":>6s} '
        f'{"CPU us/dec":>10s} {"md recv/robot/s":>15s} {"md B/robot/s":>12s} {"team md/s":>9s}'
    )
    for n in (int(v) for v in args.robots.split(',')):
        for sched in args.schedulers.split(','):
            r = run(n, sched, args.duration)
            rows.append(r)
            print(
                f'{n:3d} {sched:8s} {r["cpu_ms_per_sim_s"]:9.1f} {r["real_time_factor"]:7.1f} '
                f'{r["decisions"]:7d} {r["candidates_per_decision"] or 0:6.2f} '
                f'{r["sched_cpu_us_per_decision"] or 0:10.1f} '
                f'{r["received_per_robot_hz_node"]:15.0f} '
                f'{r["received_bytes_per_robot_s_node"]:12.0f} {r["team_deliveries_hz_node"]:9.0f}',
                flush=True,
            )
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(rows, f, indent=1)
    if args.plot:
        plot(rows, args.plot)
    return 0


if __name__ == '__main__':
    sys.exit(main())
