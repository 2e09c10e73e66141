"""Launch the dmv_sched team: bag player, one agent per robot, evaluator.

    ros2 launch dmv_sched team.launch.py bag:=/path/to/bag rate:=5.0 scheduler:=dnn \
        robots:=1,2,3,4,5 landmarks_for:=1,2 output:=report.json
    ros2 launch dmv_sched team.launch.py --show-args     # every argument with its default

The same processes, with the same parameters, that ``dmv-sched team`` starts: one agent per
robot in namespace ``robotN`` (parameters from ``params_file``, then those the team runner
sets, rendered by the same function from the arguments: :func:`agent_parameters`), the
evaluator and the bag player, without ``use_sim_time`` by default as there (the nodes keep
time by their inputs' stamps; the clock only stamps /diagnostics, and the player's 100 Hz
/clock would cost every node a third of its messages at 1x); the replay's wall-time waits
default to the team runner's (``REPLAY_WAITS``). The player plays once every agent
has announced on ``robotN/ready`` (transient local) that it sees all its teammates. When the
replay has ended (the player's ``replay_end``) and the agents have been quiet for
``quiet_time``, the evaluator writes its report to ``output`` and exits, and the launch
shuts down: every node stops cleanly (exit 0). If the player fails (a bad bag path: its
one-line error), the launch ends at once. Topic names are
relative, so a parent launch can push a namespace (``PushRosNamespace``) around it.
"""

import os
from types import SimpleNamespace

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    LogInfo,
    OpaqueFunction,
    RegisterEventHandler,
    TimerAction,
)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from dmv_sched.ros.team import REPLAY_WAITS

_WAITS = REPLAY_WAITS  # the replay's wall-time waits, as dmv-sched team's

#: argument -> (default, description); defaults are those of `dmv-sched team` where it has one
ARGUMENTS = {
    'bag': (None, 'rosbag2 bag to play (dmv-sched utias2bag / synth2bag)'),
    'robots': ('1,2,3,4,5', 'robot ids of the team, comma-separated: one agent each'),
    'params_file': ('', "agents' parameters file; empty: share/dmv_sched/config/agent.yaml"),
    'use_sim_time': (
        'false',
        'agents and evaluator on the bag clock (/clock from the player): only their '
        '/diagnostics stamps change; dmv-sched team runs without',
    ),
    'scheduler': ('dnn', 'scheduler of every agent (dnn, sg, local_exact, metadata, ...)'),
    'q': ('2', 'measurements per step (max_measurements)'),
    'rate': ('1.0', 'replay rate (bag seconds per wall second)'),
    'landmarks_for': ('1,2', 'robots with landmark aiding, comma-separated; empty for none'),
    'metadata_variant': ('trace', 'metadata the agents broadcast (trace, position_cov)'),
    'belief_form': ('full', 'form of the beliefs exchanged (full, compact)'),
    'metadata_rate': ('10.0', 'metadata broadcast rate [Hz of message time]'),
    'belief_timeout': (str(_WAITS['belief_timeout']), 'give a belief request up after [s]'),
    'belief_wait': (str(_WAITS['belief_wait']), 'accept a predicted belief after this long [s]'),
    'metadata_wait': (str(_WAITS['metadata_wait']), "a step's wait for teammates' metadata [s]"),
    'publish_tf': ('false', 'agents publish /tf (a replay has no robot frames: off as in team)'),
    'executor': ('events', "every node's executor (events, single_threaded)"),
    'start_time_ns': ('auto', "start of agents and evaluator [ns]; auto: the engine's"),
    'start_delay': ('3.0', 'wall time between the team being ready and the replay [s]'),
    'wait_timeout': ('60.0', 'longest wait for the team to be ready [s]; then play anyway'),
    'output': ('', "the evaluator's final report (JSON) at shutdown; empty: none"),
    'tracks_output': ('', "the evaluator's sampled tracks (npz); empty: none"),
    'tum_dir': ('', "the evaluator's per-robot TUM files (estimate, ground truth); empty: none"),
    'bag_output': ('', "the evaluator's MCAP of poses, decisions, ground truth; empty: none"),
    'publish_markers': ('true', "agents' path and markers for rviz2 / Foxglove (a replay)"),
    'quiet_time': ('10.0', 'after the replay, the evaluator ends after this long quiet [s]'),
    'finish_timeout': ('60.0', 'after the replay, shut down at the latest after this long [s]'),
}  # fmt: skip


def _ids(text: str) -> list[int]:
    return [int(v) for v in text.replace('[', '').replace(']', '').split(',') if v.strip()]


def _bool(text: str) -> bool:
    return text.strip().lower() in ('true', '1', 'yes', 'on')


def _start_time_ns(bag: str) -> int:
    """The offline engine's start on this bag (what `dmv-sched team` passes); 0 if unreadable."""
    try:
        from dmv_sched.io.bag import read_bag
        from dmv_sched.sim.engine import start_time

        return start_time(read_bag(bag))
    except Exception:  # a bad bag is the player's to report (its one-line error)
        return 0


def agent_parameters(get: dict, robots: list[int], t_start: int) -> dict[int, dict]:
    """Each agent's parameters over the params file: those ``dmv-sched team`` sets.

    ``get``: the launch arguments (name -> text). They are read into the options
    ``dmv-sched team`` has and rendered by its own functions
    (:func:`dmv_sched.ros.team.settings.runner_agent_parameters`), so the two cannot drift
    apart; then the launch's own switches (sim time, markers, TF).
    """
    from dmv_sched.ros.team.settings import runner_agent_parameters, team_settings

    opts = SimpleNamespace(
        scheduler=get['scheduler'],
        q=int(get['q']),
        landmarks_for=get['landmarks_for'],
        metadata_variant=get['metadata_variant'],
        belief_form=get['belief_form'],
        metadata_rate=float(get['metadata_rate']),
        belief_timeout=float(get['belief_timeout']),
        belief_wait=float(get['belief_wait']),
        metadata_wait=float(get['metadata_wait']),
        executor=get['executor'],
        rate=float(get['rate']),
    )
    settings = team_settings(opts)
    out = {}
    for r in robots:
        params = runner_agent_parameters(settings, opts, r, tuple(robots), t_start)
        params.update(
            publish_markers=_bool(get['publish_markers']),
            publish_tf=_bool(get['publish_tf']),
        )
        if _bool(get['use_sim_time']):  # off: the node's own default, as dmv-sched team
            params['use_sim_time'] = True
        out[r] = params
    return out


def _team(context):
    get = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    robots = _ids(get['robots'])
    landmarks_for = _ids(get['landmarks_for'])
    sim_time = _bool(get['use_sim_time'])
    share = get_package_share_directory('dmv_sched')
    params_file = get['params_file'] or os.path.join(share, 'config', 'agent.yaml')
    t_start = (
        _start_time_ns(get['bag']) if get['start_time_ns'] == 'auto' else int(get['start_time_ns'])
    )
    per_robot = agent_parameters(get, robots, t_start)
    agents = [
        Node(
            package='dmv_sched',
            executable='agent',
            namespace=f'robot{r}',
            name='agent',
            parameters=[params_file, per_robot[r]],
            output='screen',
        )
        for r in robots
    ]
    evaluator = Node(
        package='dmv_sched',
        executable='evaluator',
        name='evaluator',
        parameters=[
            {
                'use_sim_time': sim_time,
                'team': robots,
                'output': get['output'],
                'tracks_output': get['tracks_output'],
                'tum_dir': get['tum_dir'],
                'bag_output': get['bag_output'],
                'start_time_ns': t_start,
                'exit_after_replay': True,
                'quiet_time': float(get['quiet_time']),
                'executor': get['executor'],
            }
        ],
        output='screen',
        # its final report (metrics over the whole run) can take longer than launch's 5 s
        # before it escalates a shutdown to SIGTERM and SIGKILL
        sigterm_timeout='30',
        sigkill_timeout='30',
    )
    topics = [
        f'/robot{r}/{t}' for r in robots for t in ('odom_input', 'measurements', 'ground_truth')
    ]
    if landmarks_for:
        topics.append('/landmarks')
    player = Node(
        package='dmv_sched',
        executable='bag_player',
        name='bag_player',
        parameters=[
            {
                'use_sim_time': False,
                'bag': get['bag'],
                'rate': float(get['rate']),
                'topics': topics,
                'wait_subscribers': 1,
                'wait_ready': True,
                'wait_end_subscribers': 1,  # the evaluator reads the replay from its start
                'wait_timeout': float(get['wait_timeout']),
                'start_delay': float(get['start_delay']),
                'drain_time': 30.0,  # at most: until every reader has acknowledged every record
                'executor': get['executor'],
            }
        ],
        output='screen',
    )

    def on_player_exit(event, _context):
        if event.returncode != 0:
            return [
                LogInfo(msg=f'bag_player failed (exit code {event.returncode}): shutting down'),
                EmitEvent(event=Shutdown(reason='bag_player failed')),
            ]
        return [  # the evaluator ends the launch; this is the backstop
            TimerAction(
                period=float(get['finish_timeout']),
                actions=[EmitEvent(event=Shutdown(reason='finish_timeout after the replay'))],
            ),
        ]

    def on_evaluator_exit(event, _context):
        return [
            LogInfo(msg=f'evaluator finished (exit code {event.returncode}): shutting down'),
            EmitEvent(event=Shutdown(reason='evaluator finished')),
        ]

    return [
        evaluator,
        *agents,
        player,
        RegisterEventHandler(OnProcessExit(target_action=player, on_exit=on_player_exit)),
        RegisterEventHandler(OnProcessExit(target_action=evaluator, on_exit=on_evaluator_exit)),
    ]


def generate_launch_description():
    """The arguments, then the team (built once they are known: robots is a list)."""
    args = [
        DeclareLaunchArgument(name, description=text)
        if default is None
        else DeclareLaunchArgument(name, default_value=default, description=text)
        for name, (default, text) in ARGUMENTS.items()
    ]
    return LaunchDescription([*args, OpaqueFunction(function=_team)])
