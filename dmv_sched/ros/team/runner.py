"""The team over DDS as separate processes: evaluator, one agent per robot, the bag player.

It owns the order of a run: read the bag, (with ``--netns``) bring the test bed's hosts up,
start the evaluator and the agents from the install layout, start the player, which plays
once every agent has announced that it sees its teammates (``robotN/ready``), watch the
processes and inject the planned fault, stop everything with SIGINT (SIGKILL after a grace
period), then collect the reports into a :class:`~dmv_sched.ros.team.report.TeamResult`.
The parameters of each process are built as name -> value tables and rendered once
(:func:`ros_args`). It starts processes but imports nothing of rclpy.
"""

from __future__ import annotations

import math
import subprocess
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dmv_sched.ros.team.errors import TeamError
from dmv_sched.ros.team.faults import KillPlan
from dmv_sched.ros.team.install import default_params_file, executable
from dmv_sched.ros.team.report import TeamResult, last_json
from dmv_sched.ros.team.scenario import default_bag
from dmv_sched.ros.team.settings import runner_agent_parameters, team_settings
from dmv_sched.ros.team.supervise import Team

#: agents' exit codes the watch accepts while the replay runs (0: done; -9: the fault plan)
_AGENT_EXITS = (None, 0, -9)


def ros_value(v: Any) -> str:
    """A parameter value as ``-p NAME:=VALUE`` writes it (YAML: true, [1,2], "a")."""
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, list | tuple):
        return '[' + ','.join(f'"{x}"' if isinstance(x, str) else ros_value(x) for x in v) + ']'
    if v == '':
        return '""'  # rcl refuses '-p name:=' (an empty string is YAML "")
    return str(v)


def ros_args(params: Mapping[str, Any]) -> list[str]:
    """``-p NAME:=VALUE`` arguments for every entry of ``params``, in order."""
    out: list[str] = []
    for name, value in params.items():
        out += ['-p', f'{name}:={ros_value(value)}']
    return out


def _check(args) -> None:
    if args.q < 1:
        raise TeamError(f'--q must be >= 1; got {args.q}')
    if args.rate <= 0:
        raise TeamError(f'--rate must be > 0; got {args.rate}')
    from dmv_sched.core.scheduling import SCHEDULER_NAMES

    if args.scheduler not in SCHEDULER_NAMES:
        raise TeamError(
            f'unknown scheduler {args.scheduler!r}; choose from {", ".join(SCHEDULER_NAMES)}'
        )
    if args.loss and not args.netns:
        raise TeamError('--loss works on the links between hosts: add --netns')
    if (args.delay or args.jitter) and not args.netns:
        raise TeamError('--delay and --jitter work on the links between hosts: add --netns')


def _hosts_up(args, robots):
    """The test bed's hosts (``--netns``), up; None without it."""
    if not args.netns:
        return None
    from dmv_sched.ros.testbed.netns import NetnsHosts

    hosts = NetnsHosts(
        ['evaluator', 'bag_player', *(f'agent{r}' for r in robots)],
        delay_ms=args.delay,
        jitter_ms=args.jitter,
        seed=args.seed,
    )
    try:
        hosts.up()
        if args.loss:
            hosts.set_loss(args.loss)
    except BaseException:
        hosts.down()
        raise
    return hosts


def run_team_over_dds(args) -> TeamResult:
    """Run the team as ``args`` (``dmv-sched team``'s options) say; its :class:`TeamResult`."""
    from dmv_sched.io.bag import read_bag
    from dmv_sched.sim.engine import start_time

    _check(args)
    bag = (
        Path(args.bag)
        if args.bag
        else default_bag(args.scenario, args.start, args.duration, args.seed)
    )
    dataset = read_bag(bag)
    robots = tuple(dataset.robot_ids)
    t_start = start_time(dataset)
    settings = team_settings(args)
    kill = KillPlan.parse(args.kill, args.restart, robots)
    params_file = Path(args.params_file) if args.params_file else default_params_file()
    log_dir = Path(args.log_dir) if args.log_dir else Path(tempfile.mkdtemp(prefix='dmv-team-'))
    log_dir.mkdir(parents=True, exist_ok=True)
    hosts = _hosts_up(args, robots)
    team = Team(log_dir, hosts)
    report_path = log_dir / 'evaluator.json'
    report_path.unlink(missing_ok=True)
    evaluator = {  # no use_sim_time: it keeps time by message stamps (no /clock to take)
        'team': list(robots),
        'output': str(report_path),
        'tracks_output': str(log_dir / 'tracks.npz'),
        'start_time_ns': t_start,
        'executor': args.executor,
        'tum_dir': str(Path(args.tum_dir).resolve()) if getattr(args, 'tum_dir', None) else '',
        'bag_output': (
            str(Path(args.bag_output).resolve()) if getattr(args, 'bag_output', None) else ''
        ),
    }

    def start_agent(r: int, name: str | None = None) -> None:
        team.start(
            name or f'agent{r}',
            [
                executable('agent'),
                '--ros-args',
                '-r',
                f'__ns:=/robot{r}',
                '--params-file',
                params_file,
                *ros_args(runner_agent_parameters(settings, args, r, robots, t_start)),
            ],
        )

    try:
        team.start('evaluator', [executable('evaluator'), '--ros-args', *ros_args(evaluator)])
        for r in robots:
            start_agent(r)
        topics = [
            f'/robot{r}/{t}' for r in robots for t in ('odom_input', 'measurements', 'ground_truth')
        ]
        if settings.landmarks_for:
            topics.append('/landmarks')
        player_params = {
            'bag': str(bag),
            'rate': args.rate,
            'topics': topics,
            # the player starts the replay once every agent has announced on robotN/ready
            # that it sees all its teammates (a cold start can take longer than any fixed
            # delay; launch/team.launch.py relies on the same); after 60 s it plays anyway
            'wait_subscribers': 1,
            'wait_ready': True,
            'wait_end_subscribers': 1,  # the evaluator, there from the first record
            'wait_timeout': 60.0,
            'start_delay': 3.0,
            'drain_time': 30.0,  # at most: until the evaluator has all the ground truth
            'loops': args.loops,
            'executor': args.executor,
        }
        wall0 = time.monotonic()
        player = team.start(
            'bag_player', [executable('bag_player'), '--ros-args', *ros_args(player_params)]
        )
        expected = args.loops * dataset.duration_s() / args.rate + 90.0
        play0 = None  # wall time playback started (fault times count from there)
        while player.poll() is None:
            if play0 is None and 'PLAYING' in team.output('bag_player'):
                play0 = time.monotonic()
            if time.monotonic() - wall0 > expected:
                raise TeamError(
                    f'the bag player did not finish within {expected:.0f} s; logs in {log_dir}'
                )
            watched = [n for n in team.procs if n.startswith('agent') and n != kill.process]
            team.check_running(watched, allowed=_AGENT_EXITS)
            now = time.monotonic() - (play0 if play0 is not None else math.inf)
            kill.step(now, team, lambda r: start_agent(r, f'agent{r}_restarted'))
            time.sleep(0.1)
        if player.returncode != 0:
            raise TeamError(
                f'bag_player failed ({player.returncode}):\n' + team.output('bag_player')[-3000:]
            )
        # the evaluator finishes by itself once the agents are quiet after the replay's end
        # (replay_end, quiet_time), as under ros2 launch; the report is then written
        try:
            team.procs['evaluator'].wait(timeout=60.0)
        except subprocess.TimeoutExpired:
            pass
        team.stop()
        evaluation = None
        if report_path.is_file():
            evaluation = last_json(report_path.read_text(), 'evaluator')
        if evaluation is None:
            raise TeamError('the evaluator wrote no report:\n' + team.output('evaluator')[-3000:])
        agents, latencies = {}, {}
        for name in team.procs:
            if name.startswith('agent'):
                counters = last_json(team.output(name), 'counters')
                latency = last_json(team.output(name), 'latency_ms')
                if counters is not None:
                    agents[name] = counters
                if latency is not None:
                    latencies[name] = latency
        result = TeamResult(
            bag=str(bag),
            settings={
                'scheduler': args.scheduler,
                'q': args.q,
                'rate': args.rate,
                'landmarks_for': list(settings.landmarks_for),
                'metadata_variant': args.metadata_variant,
                'belief_form': args.belief_form,
                'metadata_rate': args.metadata_rate,
                'belief_timeout': args.belief_timeout,
                'belief_wait': args.belief_wait,
                'metadata_wait': args.metadata_wait,
                'executor': args.executor,
                'start_time_ns': t_start,
                'ros_domain_id': team.env['ROS_DOMAIN_ID'],
            },
            ros=evaluation,
            player=last_json(team.output('bag_player'), 'bag_player'),
            agents=agents,
            latency_ms=latencies,
            faults=kill.report(),
            log_dir=str(log_dir),
            netns_traffic=hosts.traffic() if hosts is not None else None,
            loss_percent=args.loss,
            dropped_packets=hosts.dropped() if hosts is not None and args.loss else None,
            delay_ms=args.delay,
            jitter_ms=args.jitter,
            dataset=dataset,
        )
    finally:
        team.stop(grace_s=5.0)
        if hosts is not None:
            hosts.down()
    if hosts is not None:
        result.link_emulator = hosts.hub_summary  # known once the hub has stopped
    return result
