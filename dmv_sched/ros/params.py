"""Declared parameters of the nodes: one table per node, the single source of truth.

Each :class:`ParamSpec` gives the name, default (its type is the parameter's
type), unit-bearing description and a validator. Nodes declare every entry with
its description (``ros2 param describe`` shows it), validate all values at
start-up and refuse to start with a precise message; ``<exe> --help`` prints the
same table without starting ROS.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from dmv_sched.core.scheduling import SCHEDULER_NAMES
from dmv_sched.errors import DmvSchedError


class ParameterError(DmvSchedError, ValueError):
    """A node parameter has a value the node cannot run with."""


Validator = Callable[[Any], str | None]


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter.

    Attributes:
        name: parameter name (no namespace).
        default: default value; its Python type is the parameter type
            (bool, int, float, str, or a list of int / float / str).
        description: what it means, with units.
        check: returns None when a value is acceptable, else what is wrong
            and what is expected.
    """

    name: str
    default: Any
    description: str
    check: Validator | None = None


def one_of(*choices: str) -> Validator:
    """Validator: the value is one of ``choices``."""

    def check(value: Any) -> str | None:
        if value not in choices:
            return f'must be one of {", ".join(choices)}'
        return None

    return check


def at_least(low: float, *, strict: bool = False) -> Validator:
    """Validator: a finite number >= low (> low when strict)."""

    def check(value: Any) -> str | None:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return 'must be a number'
        if not math.isfinite(value) or value < low or (strict and value == low):
            return f'must be a finite number {">" if strict else ">="} {low}'
        return None

    return check


def in_range(low: float, high: float) -> Validator:
    """Validator: a number in [low, high]."""

    def check(value: Any) -> str | None:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return 'must be a number'
        if not (low <= value <= high):
            return f'must be in [{low}, {high}]'
        return None

    return check


def list_of_len(n: int, *, positive: bool = False) -> Validator:
    """Validator: a list of n finite numbers (all > 0 when positive)."""

    def check(value: Any) -> str | None:
        if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != n:
            return f'must be a list of {n} numbers'
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in value):
            return f'must be a list of {n} finite numbers'
        if positive and not all(v > 0 for v in value):
            return f'must be a list of {n} numbers > 0'
        return None

    return check


def robot_ids(value: Any) -> str | None:
    """Validator: a non-empty list of distinct robot ids >= 1."""
    if not isinstance(value, Sequence) or isinstance(value, str) or not value:
        return 'must be a non-empty list of robot ids'
    if any(isinstance(v, bool) or not isinstance(v, int) or v < 1 for v in value):
        return 'must hold integer robot ids >= 1'
    if len(set(value)) != len(value):
        return 'must not repeat an id'
    return None


SCHEDULERS = SCHEDULER_NAMES

AGENT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        'robot_id',
        0,
        'Id of this robot (1-based, as in UTIAS). 0: take N from the node namespace /robotN.',
        at_least(0),
    ),
    ParamSpec(
        'team',
        [1, 2, 3, 4, 5],
        'Robot ids of the team; metadata and beliefs from other ids are rejected.',
        robot_ids,
    ),
    ParamSpec(
        'scheduler',
        'dnn',
        'Measurement scheduler: ' + ', '.join(SCHEDULERS) + '.',
        one_of(*SCHEDULERS),
    ),
    ParamSpec(
        'max_measurements',
        2,
        'Budget q: teammate measurements processed per measurement step (>= 1).',
        at_least(1),
    ),
    ParamSpec(
        'model_path',
        '',
        'ONNX surrogate for the dnn scheduler; empty: the model shipped in share/dmv_sched/models.',
    ),
    ParamSpec(
        'metadata_variant',
        'trace',
        'Metadata broadcast on trace: "trace" (the paper\'s scalar trace(P-)) or '
        '"position_cov" (the 3 unique entries of the 2x2 position covariance).',
        one_of('trace', 'position_cov'),
    ),
    ParamSpec(
        'belief_form',
        'full',
        'Form of belief responses asked for: "full" (x, y, yaw, 3x3) or "compact" (x, y, 2x2).',
        one_of('full', 'compact'),
    ),
    ParamSpec(
        'metadata_rate',
        10.0,
        'Most metadata broadcasts per second [Hz of message time]; 0: after every event. It '
        'only matters at measurement times, so a low rate saves DDS traffic.',
        at_least(0.0),
    ),
    ParamSpec(
        'metadata_max_age',
        2.0,
        'Teammate metadata older than this [s] makes the teammate unavailable.',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'belief_timeout',
        1.0,
        'Timeout of one GetBelief request [s]; on timeout the next best teammate is tried.',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'belief_history',
        20.0,
        'Length of the own-belief history kept to answer GetBelief for past stamps [s].',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'alpha_v',
        2.253,
        'Odometry linear-velocity noise: sigma_v = alpha_v * |v| [m/s per m/s].',
        at_least(0.0),
    ),
    ParamSpec('sigma_v_min', 0.0, 'Floor of sigma_v [m/s].', at_least(0.0)),
    ParamSpec(
        'sigma_w',
        0.587,
        'Odometry angular-velocity noise sigma_w [rad/s].',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'sigma_range',
        0.147,
        'Range noise sigma of inter-robot measurements [m] (seed paper: 0.147).',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'sigma_bearing',
        0.1,
        'Bearing noise sigma of inter-robot measurements [rad] (seed paper: 0.1).',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'landmark_sigma_range',
        0.5,
        'Range noise sigma of landmark measurements [m]. The real UTIAS landmark ranges '
        'carry a slowly varying, range-dependent bias; 0.5 m keeps landmark-aided robots '
        'consistent (evidence in the README).',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'landmark_sigma_bearing',
        0.03,
        'Bearing noise sigma of landmark measurements [rad].',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'use_message_covariance',
        False,
        'Use the covariance carried by each RelativeMeasurement (when not all zeros) '
        'instead of the sigma parameters.',
    ),
    ParamSpec(
        'gate_probability',
        0.997,
        'Chi-square innovation gate (2 dof) probability; 0 disables gating.',
        in_range(0.0, 0.999999),
    ),
    ParamSpec(
        'use_landmarks',
        False,
        'Fuse measurements of the static landmarks (absolute aiding) from /landmarks.',
    ),
    ParamSpec(
        'initial_pose',
        [0.0, 0.0, 0.0],
        'Prior pose [x m, y m, yaw rad] in map, used unless init_from_ground_truth.',
        list_of_len(3),
    ),
    ParamSpec(
        'initial_covariance',
        [0.01, 0.01, 0.01],
        'Diagonal of the prior covariance [m^2, m^2, rad^2]; also the prior after a reset.',
        list_of_len(3, positive=True),
    ),
    ParamSpec(
        'init_from_ground_truth',
        True,
        'Initialize the pose from the first ground_truth message (UTIAS replays).',
    ),
    ParamSpec(
        'start_time_ns',
        0,
        'Ignore input stamped before this time [ns]; the team runner passes the offline '
        "engine's start so both runs start alike. 0: start at the first input.",
        at_least(0),
    ),
    ParamSpec(
        'time_jump_threshold',
        2.0,
        'An input this much older than the newest of its topic [s] means time jumped back '
        '(bag restarted): the agent resets to its prior and says so.',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'max_future',
        10.0,
        'Teammate metadata or belief requests stamped this much ahead of our own time [s] '
        'are rejected as bogus.',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'belief_wait',
        0.3,
        'Retry policy: a teammate that has not processed up to the stamp asked answers '
        '"not_ready" and is asked again every 10 ms; after this long [s, wall] the request '
        'allows a prediction from its latest belief. Must be < belief_timeout.',
        at_least(0.0),
    ),
    ParamSpec(
        'reorder_window',
        0.1,
        'Inputs are processed in stamp order once odometry has reached their stamp plus '
        'this much [s of message time], so a measurement delivered a little after later '
        'odometry (separate topics are not ordered) is not late. 0: no margin.',
        at_least(0.0),
    ),
    ParamSpec(
        'idle_flush',
        1.0,
        'When no input at all has arrived for this long [s, wall] (end of data, or a '
        'source stopped), inputs still waiting for odometry are processed anyway.',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'metadata_wait',
        0.5,
        "A measurement step at t uses each measured teammate's latest metadata stamped "
        'before t; it waits for metadata stamped at or after t (so that choice is final) '
        'from teammates heard within metadata_max_age, at most this long [s, wall], then '
        'goes on with what it has.',
        at_least(0.0),
    ),
    ParamSpec(
        'belief_resend',
        0.4,
        'A GetBelief request without any answer after this long [s, wall] is sent again '
        '(lost request or response), until belief_timeout. Must be < belief_timeout.',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'pose_rate',
        10.0,
        'Rate of pose [Hz of message time]: at each multiple of 1/pose_rate after '
        'start_time_ns the latest estimate is published; 0: after every input.',
        at_least(0.0),
    ),
    ParamSpec(
        'random_seed', 0, 'Seed of the random scheduler (combined with robot_id).', at_least(0)
    ),
    ParamSpec('frame_id', 'map', 'World frame of the published pose (REP-105).'),
    ParamSpec(
        'diagnostics_period', 1.0, 'Period of /diagnostics status [s].', at_least(0.0, strict=True)
    ),
)


def validate(specs: Sequence[ParamSpec], values: Mapping[str, Any], *, node: str) -> None:
    """Check every value; raise one ParameterError listing all problems."""
    problems = []
    for spec in specs:
        value = values.get(spec.name, spec.default)
        if spec.check is not None:
            why = spec.check(value)
            if why is not None:
                problems.append(f'  {spec.name} = {value!r}: {why}')
    if problems:
        raise ParameterError(
            f'{node}: invalid parameters:\n'
            + '\n'.join(problems)
            + '\nFix them in the params file or with --ros-args -p NAME:=VALUE.'
        )


def format_help(prog: str, summary: str, specs: Sequence[ParamSpec]) -> str:
    """The text of ``<exe> --help``: usage and the parameter table."""
    lines = [
        f'usage: ros2 run dmv_sched {prog} [--ros-args -p NAME:=VALUE ... '
        f'--params-file FILE -r __ns:=/robotN]',
        '',
        summary,
        '',
        'parameters (name, type, default: description):',
    ]
    for spec in specs:
        kind = type(spec.default).__name__
        if isinstance(spec.default, list):
            kind = f'{type(spec.default[0]).__name__}[]' if spec.default else 'list'
        lines.append(f'  {spec.name} ({kind}, {spec.default!r}): {spec.description}')
    lines.append('')
    lines.append('use_sim_time (bool, False) is honoured as on every ROS 2 node.')
    return '\n'.join(lines)


def wants_help(argv: Sequence[str]) -> bool:
    """True if -h/--help is given before any --ros-args."""
    for arg in argv[1:]:
        if arg == '--ros-args':
            return False
        if arg in ('-h', '--help'):
            return True
    return False


PLAYER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('bag', '', 'Path of the rosbag2 bag to play (folder with metadata.yaml).'),
    ParamSpec(
        'rate', 1.0, 'Playback rate: bag seconds per wall second (> 0).', at_least(0.0, strict=True)
    ),
    ParamSpec('start_offset', 0.0, 'Skip this much of the bag from its start [s].', at_least(0.0)),
    ParamSpec('duration', 0.0, 'Play this much bag time [s]; 0: to the end.', at_least(0.0)),
    ParamSpec(
        'loops',
        1,
        'Times to play the bag; each loop restarts the clock (time jumps back).',
        at_least(1),
    ),
    ParamSpec('publish_clock', True, 'Publish /clock (rosgraph_msgs/Clock) from bag time.'),
    ParamSpec(
        'clock_rate',
        100.0,
        'Rate of /clock in bag time [Hz] between messages (>= 1).',
        at_least(1.0),
    ),
    ParamSpec('topics', [''], 'Topics to play; [""]: all.'),
    ParamSpec(
        'wait_subscribers',
        0,
        'Before playing, wait until every played topic has this many subscribers.',
        at_least(0),
    ),
    ParamSpec(
        'wait_timeout', 30.0, 'Longest wait for subscribers [s]; then play anyway.', at_least(0.0)
    ),
    ParamSpec(
        'start_delay',
        0.0,
        'Wall time to wait after the subscribers are there, before playing [s] (lets '
        'the nodes discover each other).',
        at_least(0.0),
    ),
    ParamSpec(
        'drain_time',
        1.0,
        'Wall time to stay up after the last message so reliable readers get it [s].',
        at_least(0.0),
    ),
)


EVALUATOR_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        'team',
        [1, 2, 3, 4, 5],
        'Robot ids whose pose, ground truth and schedule are read.',
        robot_ids,
    ),
    ParamSpec('output', '', 'Write the final report (JSON) here at shutdown; empty: do not.'),
    ParamSpec(
        'tracks_output',
        '',
        'Write the sampled tracks (npz: per robot grid_ns, stamp_ns, x, P) here at '
        'shutdown; empty: do not.',
    ),
    ParamSpec(
        'start_time_ns',
        0,
        'Origin of the metrics grid [ns] (the team runner passes the engine start); '
        "0: the first pose's stamp.",
        at_least(0),
    ),
    ParamSpec(
        'record_period',
        0.1,
        'Grid period of the accuracy metrics [s of message time].',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'report_period',
        5.0,
        'Wall-time period of the live report in the log [s].',
        at_least(0.0, strict=True),
    ),
)


def params_yaml(specs: Sequence[ParamSpec], header: Sequence[str], extra: str = '') -> str:
    """A ROS 2 params file holding every parameter's default, its description as a comment."""
    import json

    lines = [f'# {h}' if h else '#' for h in header]
    lines += ['/**:', '  ros__parameters:']
    for spec in specs:
        lines.append(f'    # {spec.description}')
        v = spec.default
        if isinstance(v, bool):
            text = 'true' if v else 'false'
        elif isinstance(v, str):
            text = json.dumps(v)
        elif isinstance(v, list):
            text = '[' + ', '.join(json.dumps(x) for x in v) + ']'
        else:
            text = repr(v)
        lines.append(f'    {spec.name}: {text}')
    return '\n'.join(lines) + '\n' + extra


AGENT_YAML_HEADER = (
    'Parameters of the dmv_sched agent (one per robot, namespace /robotN), with their',
    'defaults. Generated from dmv_sched/ros/params.py (test_config_matches_params checks it).',
    'Load: ros2 run dmv_sched agent --ros-args -r __ns:=/robot1 --params-file agent.yaml',
    "Units SI (m, s, rad), frames REP-105 (map). '/**' applies to every agent.",
)
AGENT_YAML_EXTRA = (
    '\n# Per-robot settings, e.g. absolute aiding (landmarks) for robots 1 and 2 only:\n'
    '/robot1/agent:\n  ros__parameters:\n    use_landmarks: true\n'
    '/robot2/agent:\n  ros__parameters:\n    use_landmarks: true\n'
)


def agent_yaml() -> str:
    """The text of config/agent.yaml."""
    return params_yaml(AGENT_PARAMS, AGENT_YAML_HEADER, AGENT_YAML_EXTRA)
