"""The launch file starts the agents with the parameters ``dmv-sched team`` gives them.

No processes: the launch file's :func:`agent_parameters` with its default arguments, against
the team runner's with ``dmv-sched team``'s default options, on the same bag. Before, the
launch's agents waited 0.5 s for metadata, 0.6 s for a belief prediction and 2 s for a belief
(the team's: 3.0 / 2.0 / 4.0 s) and published /tf (the team's do not), so on a loaded machine
they made other decisions than the team's (a 6.8% RMSE difference in a comparison run).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from dmv_sched.cli import build_parser
from dmv_sched.io.bag import read_bag
from dmv_sched.ros.team.settings import runner_agent_parameters, team_settings
from dmv_sched.sim.engine import start_time

LAUNCH_FILE = Path(__file__).resolve().parents[2] / 'launch' / 'team.launch.py'


def load_launch_file():
    spec = importlib.util.spec_from_file_location('team_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_launch_agents_get_the_parameters_of_dmv_sched_team(short_bag):
    launch = load_launch_file()
    get = {name: default for name, (default, _) in launch.ARGUMENTS.items()}
    get['bag'] = str(short_bag)
    get['rate'] = '5.0'  # dmv-sched team's default rate (the launch's is 1x)
    robots = launch._ids(get['robots'])
    data = read_bag(short_bag)
    t_start = start_time(data)  # what the launch's start_time_ns:=auto reads from the bag
    from_launch = launch.agent_parameters(get, robots, t_start)

    parser, _ = build_parser()
    args = parser.parse_args(['team', '--bag', str(short_bag)])
    team = tuple(data.robot_ids)
    assert tuple(robots) == team
    settings = team_settings(args)
    for r in team:
        from_team = runner_agent_parameters(settings, args, r, team, t_start)
        assert from_launch[r] == from_team, r
    # what made them differ before
    assert from_launch[1]['metadata_wait'] == 3.0 and from_launch[1]['publish_tf'] is False
    assert from_launch[1]['reorder_window'] == 2.5  # 500 ms of wall time at 5x
