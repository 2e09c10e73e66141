"""``dmv-sched team``: the command line of the team runner and its printed table.

This module owns the options (argparse) and the output (table, ``--json``); the run itself
(install layout, process supervision, fault injection, report scraping, the offline
comparison) is :mod:`dmv_sched.ros.team`, the network test bed :mod:`dmv_sched.ros.testbed`.
It must not build node parameters or engine configurations itself.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dmv_sched.ros.team import REPLAY_WAITS

DESCRIPTION = """``dmv-sched team``: the whole system over DDS, as separate processes.

Starts the evaluator, one ``agent`` process per robot (namespace ``/robotN``)
and the ``bag_player``, all from the install layout ``ros2 run`` uses
(``PREFIX/lib/dmv_sched/<exe>``), waits for the player to finish, stops
everything with SIGINT (SIGKILL after a grace period), and prints the
evaluator's report; ``--compare`` also runs the offline engine on the same bag
with the same settings and prints both side by side.

Without ``--bag`` it builds (once, cached) the embedded default: UTIAS MRCLAM
Dataset 6, the paper's scenario (synthetic inter-robot measurements at 1 Hz,
every teammate a candidate), over the window given by ``--start``/``--duration``.

DDS isolation: unless set, ``ROS_DOMAIN_ID`` is chosen from the process id and
``ROS_AUTOMATIC_DISCOVERY_RANGE`` is LOCALHOST.
"""


def add_parser(subparsers, name: str, help_text: str):
    """Add ``dmv-sched team``."""
    p = subparsers.add_parser(
        name,
        help=help_text,
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        '--bag',
        help='rosbag2 bag to play (default: the embedded Dataset 6, '
        'paper scenario, built once and cached)',
    )
    p.add_argument(
        '--scenario',
        choices=('paper', 'real'),
        default='paper',
        help='without --bag: synthetic 1 Hz inter-robot measurements (paper) or '
        'the real sparse ones (default: paper)',
    )
    p.add_argument(
        '--start',
        type=float,
        default=630.0,
        help='without --bag: window start [s after the dataset start] (default 630, '
        'the part of Dataset 6 not used to train the shipped surrogate)',
    )
    p.add_argument(
        '--duration',
        type=float,
        default=120.0,
        help='without --bag: window length [s] (default 120)',
    )
    p.add_argument('--seed', type=int, default=1, help='synthetic-measurement seed (default 1)')
    p.add_argument('--scheduler', default='dnn', help='scheduler of every agent (default dnn)')
    p.add_argument('--q', type=int, default=2, help='measurements per step (default 2)')
    p.add_argument('--rate', type=float, default=5.0, help='replay rate (default 5x real time)')
    p.add_argument(
        '--landmarks-for',
        default='1,2',
        help='robots with absolute (landmark) aiding, comma-separated; "" for none (default 1,2)',
    )
    p.add_argument('--metadata-variant', default='trace', choices=('trace', 'position_cov'))
    p.add_argument('--belief-form', default='full', choices=('full', 'compact'))
    p.add_argument(
        '--metadata-rate',
        type=float,
        default=10.0,
        help='metadata broadcasts per second of message time (default 10)',
    )
    # the wall-time waits of a replay (REPLAY_WAITS: the launch file's defaults too)
    p.add_argument(
        '--belief-timeout',
        type=float,
        default=REPLAY_WAITS['belief_timeout'],
        help=f'GetBelief timeout [s wall] (default {REPLAY_WAITS["belief_timeout"]}: replays '
        'run faster than real time, so a lagging teammate needs more wall time than on a robot)',
    )
    p.add_argument(
        '--belief-wait',
        type=float,
        default=REPLAY_WAITS['belief_wait'],
        help='wait for a lagging teammate before accepting a prediction [s wall] '
        f'(default {REPLAY_WAITS["belief_wait"]})',
    )
    p.add_argument(
        '--metadata-wait',
        type=float,
        default=REPLAY_WAITS['metadata_wait'],
        help="a step's wait for its teammates' metadata stamped at or after it [s wall] "
        f'(default {REPLAY_WAITS["metadata_wait"]}; the agent parameter metadata_wait, 0.5 on '
        'a robot)',
    )
    p.add_argument(
        '--executor',
        choices=('events', 'single_threaded'),
        default='events',
        help="every node's executor: rclpy's EventsExecutor or SingleThreadedExecutor "
        '(default events; the node parameter executor)',
    )
    p.add_argument(
        '--params-file', help='agent params file (default: config/agent.yaml of the package)'
    )
    p.add_argument('--json', help='write the report here')
    p.add_argument(
        '--compare',
        action='store_true',
        help='also run the offline engine on the same bag and report both',
    )
    p.add_argument(
        '--kill',
        default='',
        metavar='ROBOT@S',
        help='fault injection: SIGKILL agent ROBOT S wall seconds into the replay',
    )
    p.add_argument(
        '--restart',
        type=float,
        default=None,
        metavar='S',
        help='with --kill: restart the killed agent S wall seconds after the kill',
    )
    p.add_argument(
        '--netns',
        action='store_true',
        help='separate hosts: every process in its own network namespace on a '
        'bridge, DDS over UDP through real interfaces (needs root and iproute2)',
    )
    p.add_argument(
        '--loss',
        type=float,
        default=0.0,
        metavar='PCT',
        help='with --netns: drop PCT %% of the UDP packets every host receives',
    )
    p.add_argument(
        '--delay',
        type=float,
        default=0.0,
        metavar='MS',
        help='with --netns: hold every frame MS ms on its way between hosts (a userspace '
        'hub of TAP devices replaces the bridge; the kernel has no netem)',
    )
    p.add_argument(
        '--jitter',
        type=float,
        default=0.0,
        metavar='MS',
        help='with --netns: standard deviation of that hold [ms] (Gaussian, clamped at 0, '
        'seeded with --seed; frames may be reordered as on a netem link)',
    )
    p.add_argument(
        '--loops',
        type=int,
        default=1,
        help='play the bag this many times (time jumps back at each restart)',
    )
    p.add_argument('--log-dir', help="keep every process's output here")
    p.add_argument(
        '--tum-dir',
        metavar='DIR',
        help="write each robot's estimate and ground truth as TUM files here "
        '(robotN_estimate.tum, robotN_ground_truth.tum; for evo_ape / evo_rpe)',
    )
    p.add_argument(
        '--bag-output',
        metavar='PATH',
        help="record the team's outputs (pose, schedule, path, markers) with ground truth, "
        'its path and the landmarks into a new MCAP bag here (dmv-sched render draws it)',
    )
    return p


def run(args) -> int:
    """Run ``dmv-sched team``: the run, the table, the JSON report."""
    from dmv_sched.ros.team.report import KEYS, compare_with_offline, fmt
    from dmv_sched.ros.team.runner import run_team_over_dds

    team = run_team_over_dds(args)
    ros = team.ros
    if args.compare:
        team.comparison = compare_with_offline(team.dataset, args, ros)
    result = team.to_json()
    print(
        f'team run over DDS: {args.scheduler}, q={args.q}, rate {args.rate}x, bag {result["bag"]}'
    )
    header = f'{"figure":28s} {"ROS 2 (DDS)":>14s}' + (f' {"offline":>14s}' if args.compare else '')
    print(header)
    for k in KEYS:
        a = ros.get(k)
        line = f'{k:28s} {fmt(a):>14s}'
        if args.compare:
            line += f' {fmt(result["offline"].get(k)):>14s}'
        print(line)
    if 'rmse_relative_difference' in result:
        print(
            'position RMSE difference ROS vs offline: '
            f'{100 * result["rmse_relative_difference"]:.2f} %'
        )
    if result.get('decision_agreement') is not None:
        print(
            'decisions identical to the offline engine (candidates and choices): '
            f'{100 * result["decision_agreement"]:.1f} %'
        )
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2, default=float) + '\n')
        print(f'report written to {args.json}')
    return 0
