"""``dmv-sched render``: a PNG of one recorded replay (paths, ellipses, chosen links, landmarks).

rviz2 cannot run here, so this draws from the MCAP bag the evaluator records
(``dmv-sched team --bag-output``; evaluator parameter ``bag_output``) what the rviz2 config
(``config/dmv_sched.rviz``) shows live: every robot's estimated path (solid) and ground
truth (dashed), its 2-sigma position ellipse every ``--ellipse-every`` seconds
(:func:`dmv_sched.io.viz.ellipse_points`, the markers' geometry), a line from robot i to
each teammate j it chose, at the decision's time, between their estimates then, and the
landmarks (``/landmarks``). Reading is :func:`read_replay` (rosbags, no ROS); drawing needs
matplotlib (the dev requirements).

    dmv-sched render --bag out/replay.mcap --out docs/replay.png
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dmv_sched.evaluation.errors import EvaluationError

#: robot colours, the table of dmv_sched.ros.viz (same order)
COLOURS = ('#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2')


@dataclass
class Replay:
    """What a recorded replay holds, per robot id.

    poses: (n, 6) stamp [ns], x, y [m], Pxx, Pxy, Pyy [m^2]; truth: (n, 3) stamp, x, y;
    decisions: (stamp ns, robot, chosen ids); landmarks: id -> (x, y).
    """

    poses: dict[int, np.ndarray] = field(default_factory=dict)
    truth: dict[int, np.ndarray] = field(default_factory=dict)
    decisions: list[tuple[int, int, list[int]]] = field(default_factory=list)
    landmarks: dict[int, tuple[float, float]] = field(default_factory=dict)

    def position_at(self, robot: int, t_ns: int) -> np.ndarray | None:
        """The latest estimate of ``robot`` stamped at or before ``t_ns`` (x, y), or None."""
        p = self.poses.get(robot)
        if p is None or not len(p):
            return None
        k = int(np.searchsorted(p[:, 0], t_ns, side='right')) - 1
        return None if k < 0 else p[k, 1:3]


def read_replay(path: str | Path) -> Replay:
    """Read ``/robotN/pose``, ``/robotN/ground_truth``, ``/robotN/schedule``, ``/landmarks``."""
    import re

    from rosbags.rosbag2 import Reader

    from dmv_sched.io.bag import decode_landmarks
    from dmv_sched.io.msgtypes import typestore

    path = Path(path)
    if not (path / 'metadata.yaml').is_file():
        raise EvaluationError(
            f'{path} is not a rosbag2 bag (no metadata.yaml); record one '
            'with dmv-sched team --bag-output PATH'
        )
    store = typestore()
    topic_re = re.compile(r'/robot(\d+)/(pose|ground_truth|schedule)')
    poses: dict[int, list] = {}
    truth: dict[int, list] = {}
    out = Replay()
    with Reader(path) as reader:
        for conn, _t, raw in reader.messages():
            m = topic_re.fullmatch(conn.topic)
            if conn.topic == '/landmarks':
                lms = decode_landmarks(store.deserialize_cdr(raw, conn.msgtype))
                out.landmarks = {k: (v.x, v.y) for k, v in lms.items()}
                continue
            if m is None:
                continue
            r, kind = int(m.group(1)), m.group(2)
            msg = store.deserialize_cdr(raw, conn.msgtype)
            t = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if kind == 'pose':
                c = msg.pose.covariance
                p = msg.pose.pose.position
                poses.setdefault(r, []).append((t, p.x, p.y, c[0], c[1], c[7]))
            elif kind == 'ground_truth':
                truth.setdefault(r, []).append((t, msg.pose.position.x, msg.pose.position.y))
            else:
                out.decisions.append((t, r, [int(j) for j in msg.chosen]))
    # float stamps (to ~0.3 us at epoch times): enough to draw
    out.poses = {r: np.array(sorted(rows), dtype=float) for r, rows in poses.items()}
    out.truth = {r: np.array(sorted(rows), dtype=float) for r, rows in truth.items()}
    out.decisions.sort()
    if not out.poses:
        raise EvaluationError(f'{path}: no /robotN/pose messages; nothing to draw')
    return out


def render(
    replay: Replay,
    out: str | Path,
    ellipse_every_s: float = 10.0,
    links_every_s: float = 5.0,
    title: str = '',
) -> Path:
    """Draw ``replay`` into the PNG ``out``; the path written."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from dmv_sched.io.viz import ellipse_points

    fig, ax = plt.subplots(figsize=(9, 7.5), dpi=110)
    last_link: dict[int, int] = {}
    n_links = 0
    for t, r, chosen in replay.decisions:
        if t - last_link.get(r, -(10**30)) < links_every_s * 1e9:
            continue
        a = replay.position_at(r, t)
        for j in chosen:
            b = replay.position_at(j, t)
            if a is not None and b is not None:
                colour = COLOURS[(r - 1) % len(COLOURS)]
                ax.plot([a[0], b[0]], [a[1], b[1]], color=colour, lw=0.6, alpha=0.35, zorder=1)
                n_links += 1
        last_link[r] = t
    for r in sorted(replay.poses):
        colour = COLOURS[(r - 1) % len(COLOURS)]
        p = replay.poses[r]
        if r in replay.truth:
            g = replay.truth[r]
            ax.plot(g[:, 1], g[:, 2], '--', color=colour, lw=1.0, alpha=0.8, zorder=2)
        ax.plot(p[:, 1], p[:, 2], '-', color=colour, lw=1.6, label=f'robot {r}', zorder=3)
        next_t = p[0, 0]
        for row in p:
            if row[0] < next_t:
                continue
            P = np.array([[row[3], row[4]], [row[4], row[5]]])
            e = ellipse_points(row[1:3], P, k=2.0)
            ax.plot(e[:, 0], e[:, 1], color=colour, lw=0.8, zorder=4)
            next_t = row[0] + ellipse_every_s * 1e9
        ax.plot(p[-1, 1], p[-1, 2], 'o', color=colour, ms=5, zorder=5)
    if replay.landmarks:
        xy = np.array(list(replay.landmarks.values()))
        ax.scatter(xy[:, 0], xy[:, 1], marker='s', s=30, color='0.35', zorder=5, label='landmarks')
        for lid, (x, y) in replay.landmarks.items():
            ax.annotate(str(lid), (x, y), xytext=(3, 3), textcoords='offset points', fontsize=7)
    ends = [(p[0, 0], p[-1, 0]) for p in replay.poses.values()]
    span = (max(e for _, e in ends) - min(s for s, _ in ends)) * 1e-9
    ax.set_title(
        title
        or f'replay: {len(replay.poses)} robots, {span:.0f} s, '
        f'{len(replay.decisions)} decisions ({n_links} links drawn)'
    )
    ax.set_xlabel('x [m] (map)')
    ax.set_ylabel('y [m] (map)')
    ax.set_aspect('equal', adjustable='datalim')
    ax.grid(True, lw=0.3)
    ax.legend(loc='best', fontsize=8)
    fig.text(
        0.01,
        0.01,
        f'solid: estimate; dashed: ground truth; ellipses: 2-sigma every '
        f'{ellipse_every_s:g} s; thin lines: chosen teammates every {links_every_s:g} s',
        fontsize=7,
    )
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def add_parser(subparsers, name: str, help_text: str):
    """Add ``dmv-sched render``."""
    p = subparsers.add_parser(
        name,
        help=help_text,
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument('--bag', required=True, help='the MCAP bag a replay recorded (--bag-output)')
    p.add_argument('--out', required=True, help='PNG to write')
    p.add_argument(
        '--ellipse-every',
        type=float,
        default=10.0,
        metavar='S',
        help='a 2-sigma ellipse every S seconds per robot (default 10)',
    )
    p.add_argument(
        '--links-every',
        type=float,
        default=5.0,
        metavar='S',
        help="a robot's chosen-teammate links at most every S seconds (default 5)",
    )
    p.add_argument('--title', default='', help='figure title (default: a summary)')
    return p


def run(args) -> int:
    """Run ``dmv-sched render``."""
    replay = read_replay(args.bag)
    path = render(replay, args.out, args.ellipse_every, args.links_every, args.title)
    print(f'wrote {path}', file=sys.stderr)
    return 0
