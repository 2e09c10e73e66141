"""On-robot cost: CPU time of each process of the team over a steady stretch of replay.

Runs ``dmv-sched team`` (player, one agent process per robot, evaluator; the embedded
Dataset 6 in the paper's scenario unless ``--bag``) at ``--rate`` and, once the player says
PLAYING and ``--warmup`` s have passed, reads every process's user + system CPU time from
``/proc/PID/stat`` at the start and at the end of ``--window`` s of wall time. Prints each
process's share of one core over that window (the bootstrapper's re-exec keeps the pid).

    .venv/bin/python bench/bench_cpu.py [--rate 1] [--window 30] [--executor events]
        [--scheduler dnn] [--bag PATH] [--profile DIR] [--threads]
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TICK = os.sysconf('SC_CLK_TCK')


def children() -> dict[int, list[int]]:
    """ppid -> pids of every process on the machine."""
    out: dict[int, list[int]] = {}
    for d in os.listdir('/proc'):
        if not d.isdigit():
            continue
        try:
            stat = Path(f'/proc/{d}/stat').read_text()
        except OSError:
            continue
        ppid = int(stat.rpartition(')')[2].split()[1])
        out.setdefault(ppid, []).append(int(d))
    return out


def descendants(root: int) -> list[int]:
    """Every process below ``root``."""
    tree, out, todo = children(), [], [root]
    while todo:
        for c in tree.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def label(pid: int) -> str | None:
    """agent N / evaluator / bag_player from the command line, else None."""
    try:
        argv = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
    except OSError:
        return None
    text = [a.decode(errors='replace') for a in argv]
    exe = next(
        (Path(a).name for a in text if Path(a).name in ('agent', 'evaluator', 'bag_player')), None
    )
    if exe == 'agent':
        ns = next((a.split(':=')[1] for a in text if a.startswith('__ns:=')), '?')
        return f'agent {ns}'
    return exe


def cpu_s(pid: int) -> float | None:
    """User + system CPU time of ``pid`` [s]."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rpartition(')')[2].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / TICK


def thread_cpu_s(pid: int) -> dict[str, float]:
    """User + system CPU time of each thread of ``pid`` by thread name (summed) [s]."""
    out: dict[str, float] = {}
    try:
        tids = os.listdir(f'/proc/{pid}/task')
    except OSError:
        return out
    for tid in tids:
        try:
            stat = Path(f'/proc/{pid}/task/{tid}/stat').read_text()
        except OSError:
            continue
        name = stat[stat.index('(') + 1 : stat.rindex(')')]
        name = 'main' if tid == str(pid) else name
        fields = stat.rpartition(')')[2].split()
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / TICK
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--rate', type=float, default=1.0)
    ap.add_argument('--window', type=float, default=30.0, help='measured wall time [s]')
    ap.add_argument('--warmup', type=float, default=5.0, help='after PLAYING, before [s]')
    ap.add_argument('--executor', default='events')
    ap.add_argument('--scheduler', default='dnn')
    ap.add_argument('--bag')
    ap.add_argument(
        '--profile',
        help='also sample each process with py-spy (PY_SPY or py-spy on PATH) over the window '
        'and write DIR/NAME.txt (collapsed stacks; its own CPU is not counted)',
    )
    ap.add_argument(
        '--threads',
        action='store_true',
        help="also break each process's CPU down by thread name (main: the Python thread)",
    )
    args = ap.parse_args()
    duration = (args.warmup + args.window + 5.0) * args.rate
    with tempfile.TemporaryDirectory() as tmp:
        logs = Path(tmp) / 'logs'
        cmd = [sys.executable, '-m', 'dmv_sched.cli', 'team', '--scheduler', args.scheduler]
        cmd += ['--rate', str(args.rate), '--duration', str(duration)]
        cmd += ['--executor', args.executor, '--log-dir', str(logs)]
        cmd += ['--json', str(Path(tmp) / 'team.json')]
        if args.bag:
            cmd += ['--bag', args.bag]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        player_log = logs / 'bag_player.log'
        while proc.poll() is None:
            if player_log.is_file() and 'PLAYING' in player_log.read_text(errors='replace'):
                break
            time.sleep(0.2)
        time.sleep(args.warmup)
        pids = {p: label(p) for p in descendants(proc.pid)}
        pids = {p: name for p, name in pids.items() if name}
        spies = []
        if args.profile:
            Path(args.profile).mkdir(parents=True, exist_ok=True)
            spy = os.environ.get('PY_SPY', 'py-spy')
            for p, name in pids.items():
                out = Path(args.profile) / (name.replace(' /', '_').replace(' ', '_') + '.txt')
                spies.append(
                    subprocess.Popen(
                        [spy, 'record', '--nonblocking', '-p', str(p), '-d', str(int(args.window))]
                        + ['-r', '50', '-f', 'raw', '-o', str(out)],
                        stdout=subprocess.DEVNULL,
                        stderr=subprocess.DEVNULL,
                    )
                )
        t0, c0 = time.monotonic(), {p: cpu_s(p) for p in pids}
        th0 = {p: thread_cpu_s(p) for p in pids} if args.threads else {}
        time.sleep(args.window)
        t1, c1 = time.monotonic(), {p: cpu_s(p) for p in pids}
        th1 = {p: thread_cpu_s(p) for p in pids} if args.threads else {}
        for spy_proc in spies:
            spy_proc.wait()
        err = proc.communicate()[1]
        if proc.returncode != 0:
            print(f'dmv-sched team failed ({proc.returncode}): {err[-800:]}')
            return 1
    wall = t1 - t0
    print(
        f'executor {args.executor}, scheduler {args.scheduler}, rate {args.rate:g}x, '
        f'{wall:.1f} s of steady replay, load {os.getloadavg()[0]:.1f}'
    )
    rows = sorted(pids.items(), key=lambda kv: kv[1])
    for p, name in rows:
        if c0[p] is None or c1[p] is None:
            print(f'  {name:16s} ended during the window')
            continue
        used = c1[p] - c0[p]
        print(f'  {name:16s} {100 * used / wall:6.2f} % of one core ({used:.2f} s CPU)')
        if p in th1:
            parts = {k: v - th0.get(p, {}).get(k, 0.0) for k, v in th1[p].items()}
            parts = sorted(((v, k) for k, v in parts.items() if v > 0), reverse=True)
            print('      ' + ', '.join(f'{k} {100 * v / wall:.2f}' for v, k in parts))
    return 0


if __name__ == '__main__':
    sys.exit(main())
