"""Declared parameters of the nodes: one table per node, and the typed objects read from them.

Each :class:`ParamSpec` gives the name, default (its type is the parameter's
type), unit-bearing description and a validator. Nodes declare every entry with
its description (``ros2 param describe`` shows it), validate all values at
start-up and refuse to start with a precise message; ``<exe> --help`` prints the
same table without starting ROS.

The agent's defaults that configure the estimator and the scheduler are not written
here: they are read from :class:`~dmv_sched.sim.settings.EngineConfig` (whose defaults
come from the core dataclasses), so the node and the offline engine cannot disagree
(``test_params.py`` compares them field by field). :class:`AgentParams` is the typed,
frozen object the agent node builds once from its parameter values (units converted
there, not per message), and :func:`agent_parameters` renders team settings as the node
parameters the team runner passes. This module owns the tables and these mappings; it
imports nothing of rclpy (the declaration itself is in :mod:`dmv_sched.ros.declare`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from dmv_sched.core.agent import AgentConfig, MapPoint
from dmv_sched.core.gating import Gate
from dmv_sched.core.measurement import MeasurementNoise
from dmv_sched.core.motion import MotionNoise
from dmv_sched.core.scheduling import SCHEDULER_NAMES
from dmv_sched.errors import DmvSchedError
from dmv_sched.sim.settings import EngineConfig, agent_config, scheduler_metadata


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
            and what is expected (:class:`Bounds` also gives the descriptor's range).
    """

    name: str
    default: Any
    description: str
    check: Validator | None = None


@dataclass(frozen=True)
class Bounds:
    """Validator: a finite number in [low, high] (> low when ``strict``).

    Also the range of the parameter's descriptor (``FloatingPointRange`` /
    ``IntegerRange``, which cannot say "strictly greater"; the strict bound is then
    stated in the descriptor's ``additional_constraints`` and checked here).
    """

    low: float
    high: float = math.inf
    strict: bool = False

    def __call__(self, value: Any) -> str | None:
        """None if ``value`` is acceptable, else what is expected."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            return 'must be a number'
        if not math.isfinite(value) or value < self.low or (self.strict and value == self.low):
            return f'must be {self.text()}'
        if value > self.high:
            return f'must be {self.text()}'
        return None

    def text(self) -> str:
        """The bound in words, e.g. 'a finite number > 0.0'."""
        if self.high == math.inf:
            return f'a finite number {">" if self.strict else ">="} {self.low}'
        if self.strict:
            return f'in ({self.low}, {self.high}]'
        return f'in [{self.low}, {self.high}]'


@dataclass(frozen=True)
class OneOf:
    """Validator: the value is one of ``choices``."""

    choices: tuple[str, ...]

    def __call__(self, value: Any) -> str | None:
        """None if ``value`` is one of the choices, else the list."""
        if value not in self.choices:
            return f'must be one of {", ".join(self.choices)}'
        return None


def one_of(*choices: str) -> Validator:
    """Validator: the value is one of ``choices``."""
    return OneOf(tuple(choices))


def at_least(low: float, *, strict: bool = False) -> Validator:
    """Validator: a finite number >= low (> low when strict)."""
    return Bounds(low, math.inf, strict)


def in_range(low: float, high: float) -> Validator:
    """Validator: a number in [low, high]."""
    return Bounds(low, high)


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

    check.text = f'a list of {n} finite numbers' + (' > 0' if positive else '')  # type: ignore[attr-defined]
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


robot_ids.text = 'a non-empty list of distinct robot ids >= 1'  # type: ignore[attr-defined]

#: A ROS name token (REP-144-like): a letter or _, then letters, digits or _.
_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')


def namespace_problem(name: str) -> str | None:
    """None if ``name`` is a valid ROS namespace (absolute or relative), else why not."""
    if not isinstance(name, str) or not name or name == '/':
        return f'{name!r} is not a namespace'
    body = name[1:] if name.startswith('/') else name
    for part in body.split('/'):
        if not _TOKEN.fullmatch(part):
            return (
                f'{name!r} is not a valid namespace (each part a letter or _ then letters, '
                'digits or _; no empty part, no trailing /)'
            )
    return None


def namespaces_list(value: Any) -> str | None:
    """Validator: [""] (the /robotN naming) or a list of valid, distinct namespaces."""
    if not isinstance(value, Sequence) or isinstance(value, str) or not value:
        return 'must be a list of namespaces, or [""]'
    if list(value) == ['']:
        return None
    for v in value:
        why = namespace_problem(v)
        if why is not None:
            return why
    if len(set(value)) != len(value):
        return 'must not repeat a namespace'
    return None


namespaces_list.text = '[""] or a list of distinct ROS namespaces'  # type: ignore[attr-defined]


def frame_name(value: Any) -> str | None:
    """Validator: a TF frame id (no leading /, no spaces, not empty)."""
    if (
        not isinstance(value, str)
        or not value
        or value.startswith('/')
        or any(c.isspace() for c in value)
    ):
        return 'must be a frame id without a leading / or spaces (REP-105: map, odom, base_link)'
    return None


frame_name.text = 'a frame id without a leading / or spaces'  # type: ignore[attr-defined]


def constraint_text(spec: ParamSpec) -> str:
    """What ``spec`` accepts, in words (the descriptor's ``additional_constraints``)."""
    check = spec.check
    if isinstance(check, Bounds):
        if isinstance(spec.default, int) and not isinstance(spec.default, bool):
            return check.text().replace('a finite number', 'an integer')
        return check.text()
    if isinstance(check, OneOf):
        return 'one of: ' + ', '.join(check.choices)
    return str(getattr(check, 'text', ''))


#: The team settings every agent default is read from (defaults of the core dataclasses).
DEFAULTS = EngineConfig()
_MOTION = DEFAULTS.motion_noise
_LANDMARK = DEFAULTS.landmark_noise or DEFAULTS.meas_noise
#: The one agent default that differs from the engine's on purpose: metadata broadcasts
#: per second. The engine broadcasts after every event (0, the protocol of the figures);
#: a node on DDS defaults to 10 Hz of message time to save traffic (a step only needs the
#: metadata stamped before it, and every step start broadcasts anyway). The team runner
#: passes its ``--metadata-rate`` to the agents and to the engine alike.
NODE_METADATA_RATE_HZ = 10.0


def _seconds(ns: int) -> float:
    return ns / 1e9


SCHEDULERS = SCHEDULER_NAMES

#: every node's executor (:class:`dmv_sched.ros.lifecycle.NodeExecutor`)
EXECUTOR_PARAM = ParamSpec(
    'executor',
    'events',
    "Executor serving the node's callbacks: events (rclpy.experimental.EventsExecutor, the "
    'default: about half the CPU per message) or single_threaded (rclpy '
    'SingleThreadedExecutor).',
    one_of('events', 'single_threaded'),
)


AGENT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        'robot_id',
        0,
        'Id of this robot (1-based, as in UTIAS). 0: the id whose entry of team_namespaces '
        "is this node's namespace (with the default naming, N of /robotN).",
        at_least(0),
    ),
    ParamSpec(
        'team',
        [1, 2, 3, 4, 5],
        'Robot ids of the team; metadata and beliefs from other ids are rejected.',
        robot_ids,
    ),
    ParamSpec(
        'team_namespaces',
        [''],
        'Namespace of each robot of team, in the order of team (this robot included), '
        'e.g. ["/fleet/tb3_0", "/fleet/tb3_1"]; a teammate\'s trace and get_belief are '
        "found under its namespace. Relative entries are relative to the team's namespace "
        '(this node\'s namespace without its last part). [""]: robotN next to this robot '
        '(/robot1, /robot2, ...).',
        namespaces_list,
    ),
    ParamSpec(
        'scheduler',
        DEFAULTS.scheduler,
        'Measurement scheduler: ' + ', '.join(SCHEDULERS) + '.',
        one_of(*SCHEDULERS),
    ),
    ParamSpec(
        'max_measurements',
        DEFAULTS.q,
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
        str(DEFAULTS.metadata_variant),
        'Metadata broadcast on trace: "trace" (the paper\'s scalar trace(P-)) or '
        '"position_cov" (the 3 unique entries of the 2x2 position covariance).',
        one_of('trace', 'position_cov'),
    ),
    ParamSpec(
        'belief_form',
        str(DEFAULTS.belief_form),
        'Form of belief responses asked for: "full" (x, y, yaw, 3x3) or "compact" (x, y, 2x2).',
        one_of('full', 'compact'),
    ),
    ParamSpec(
        'metadata_rate',
        NODE_METADATA_RATE_HZ,
        'Most metadata broadcasts per second [Hz of message time]; 0: after every event. It '
        'only matters at measurement times, so a low rate saves DDS traffic.',
        at_least(0.0),
    ),
    ParamSpec(
        'metadata_max_age',
        _seconds(DEFAULTS.metadata_max_age_ns),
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
        _seconds(DEFAULTS.history_ns),
        'Length of the own-belief history kept to answer GetBelief for past stamps [s].',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'alpha_v',
        _MOTION.alpha_v,
        'Odometry linear-velocity noise: sigma_v = alpha_v * |v| [m/s per m/s].',
        at_least(0.0),
    ),
    ParamSpec('sigma_v_min', _MOTION.sigma_v_min, 'Floor of sigma_v [m/s].', at_least(0.0)),
    ParamSpec(
        'sigma_w',
        _MOTION.sigma_w,
        'Odometry angular-velocity noise sigma_w [rad/s].',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'sigma_range',
        DEFAULTS.meas_noise.sigma_range,
        'Range noise sigma of inter-robot measurements [m] (seed paper: 0.147).',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'sigma_bearing',
        DEFAULTS.meas_noise.sigma_bearing,
        'Bearing noise sigma of inter-robot measurements [rad] (seed paper: 0.1).',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'landmark_sigma_range',
        _LANDMARK.sigma_range,
        'Range noise sigma of landmark measurements [m]. The real UTIAS landmark ranges '
        'carry a slowly varying, range-dependent bias; 0.5 m keeps landmark-aided robots '
        'consistent (evidence in the README).',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'landmark_sigma_bearing',
        _LANDMARK.sigma_bearing,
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
        DEFAULTS.gate.probability if DEFAULTS.gate is not None else 0.0,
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
        list(DEFAULTS.initial_covariance),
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
        'startup_wait',
        20.0,
        'A measurement step waits this long at most [s, wall] for the first metadata of a '
        'teammate whose agent runs (discovered) but has not been heard from yet (it is '
        'initializing: at the start of a bag, or after a time jump), so the step '
        'sees the candidates the offline engine sees. Once per teammate: after that wait ran '
        'out, steps do not wait for it until it is heard from. At least metadata_wait.',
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
        'random_seed',
        DEFAULTS.seed,
        'Seed of the random scheduler (combined with robot_id).',
        at_least(0),
    ),
    ParamSpec(
        'map_frame',
        'map',
        'World frame of every output (pose, odometry, trace, schedule, the TF parent; '
        'REP-105), shared by the team: never prefixed.',
        frame_name,
    ),
    ParamSpec(
        'odom_frame',
        'odom',
        "The robot's odometry frame (REP-105), after frame_prefix: with publish_tf the "
        'agent publishes map -> odom_frame once an odom_frame -> base_frame chain is on '
        '/tf, else map -> base_frame.',
        frame_name,
    ),
    ParamSpec(
        'base_frame',
        'base_link',
        "The robot's body frame (REP-105), after frame_prefix: child_frame_id of odometry.",
        frame_name,
    ),
    ParamSpec(
        'frame_prefix',
        'auto',
        'Prefix of odom_frame and base_frame, e.g. "tb3_0/" (several robots on one /tf). '
        '"auto": the last part of the node namespace and "/" (/fleet/tb3_0 -> "tb3_0/", '
        'none in the root namespace); "": no prefix.',
    ),
    ParamSpec(
        'publish_tf',
        True,
        'Publish the estimate on /tf (tf2_msgs/TFMessage): map -> odom when the robot '
        'publishes odom -> base on /tf (REP-105), else map -> base.',
    ),
    ParamSpec(
        'use_odometry_covariance',
        False,
        'For nav_msgs/Odometry on odom: use the twist covariance of each message (v '
        'variance at [0], w at [35] of the 6x6) as the motion noise instead of the '
        'model (alpha_v, sigma_v_min, sigma_w). A zero or invalid covariance falls back '
        'to the model (counted).',
    ),
    ParamSpec(
        'init_from_parameter',
        True,
        'Unless init_from_ground_truth: initialize from initial_pose at the first input. '
        'false: wait for a pose on initialpose or set_pose (live robots).',
    ),
    ParamSpec(
        'odom_timeout',
        2.0,
        'No odometry for this long [s, wall] is an ERROR in /diagnostics.',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'metadata_timeout',
        5.0,
        'A teammate without metadata for this long [s, wall] is a WARN in /diagnostics.',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'diagnostics_window',
        10.0,
        'Rates, rejections and timeouts in /diagnostics are counted over the last this '
        'many seconds [s, wall] (lifetime totals are kept beside them).',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'publish_markers',
        False,
        'Publish path (nav_msgs/Path of the estimate) and markers (visualization_msgs/'
        'MarkerArray: 2-sigma ellipse, links to the teammates chosen, landmarks) for rviz2 / '
        'Foxglove; off on robots, on in replays (dmv-sched team, team.launch.py).',
    ),
    ParamSpec(
        'marker_rate',
        2.0,
        'At most this many path and marker publications per second [Hz, wall] (only while '
        'someone subscribes).',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'diagnostics_period', 1.0, 'Period of /diagnostics status [s].', at_least(0.0, strict=True)
    ),
    EXECUTOR_PARAM,
)


def type_name(value: Any) -> str:
    """The ROS parameter type of a Python value, as ``ros2 param`` names it."""
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'integer'
    if isinstance(value, float):
        return 'double'
    if isinstance(value, str):
        return 'string'
    if isinstance(value, bytes | bytearray):
        return 'byte array'
    if isinstance(value, Sequence) or hasattr(value, 'typecode'):
        items = list(value)
        return f'{type_name(items[0])} array' if items else 'array'
    return type(value).__name__


def coerce(spec: ParamSpec, value: Any, *, node: str) -> Any:
    """``value`` as the type of ``spec``'s default, or ParameterError (one line) naming it.

    The one conversion accepted: an integer for a double (``-p rate:=5``), also inside a
    double array. Anything else of another type is refused, e.g. a string for a number.
    """
    default = spec.default
    want = type_name(default)
    if isinstance(default, list):
        elem = default[0] if default else ''
        if isinstance(value, str | bytes) or not (
            isinstance(value, Sequence) or hasattr(value, 'typecode')
        ):
            return _type_error(spec, value, want, node)
        items = list(value)
        try:
            return [
                coerce(ParamSpec(spec.name, elem, spec.description), v, node=node) for v in items
            ]
        except ParameterError:
            return _type_error(spec, value, want, node)
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(default, float):
        if isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        ok = isinstance(value, float)
    else:  # a string (an enum's default is a str subclass: any str is its type)
        ok = isinstance(value, str)
    return value if ok else _type_error(spec, value, want, node)


def _type_error(spec: ParamSpec, value: Any, want: str, node: str):
    example = repr(spec.default).replace("'", '"') if not isinstance(spec.default, bool) else 'true'
    shown = list(value) if hasattr(value, 'typecode') else value
    raise ParameterError(
        f'{node}: parameter {spec.name} = {shown!r} is {_article(type_name(value))}, it takes '
        f'{_article(want)} (e.g. -p {spec.name}:={example}); fix it in the params file or the '
        'command line'
    )


def _article(kind: str) -> str:
    return f'{"an" if kind[:1] in "aeiou" else "a"} {kind}'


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
        1,
        'Before playing, wait until every played topic has this many subscribers.',
        at_least(0),
    ),
    ParamSpec(
        'wait_ready',
        True,
        'Before playing, wait until the agent of every robot in the bag has announced on '
        'robotN/ready (transient local) that it sees all its teammates.',
    ),
    ParamSpec(
        'wait_end_subscribers',
        1,
        'Before playing, wait until replay_end has this many subscribers (the evaluator: it '
        'reads the whole replay and reports after its end); 0: do not wait.',
        at_least(0),
    ),
    ParamSpec(
        'wait_timeout',
        30.0,
        'Longest wait for subscribers, ready agents and the replay_end subscribers [s]; then '
        'play anyway.',
        at_least(0.0),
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
        'At most this wall time after the last message, until every reliable reader has '
        'acknowledged every record (a reader behind loses what the player has not sent) [s].',
        at_least(0.0),
    ),
    EXECUTOR_PARAM,
)


EVALUATOR_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        'team',
        [1, 2, 3, 4, 5],
        'Robot ids whose pose, ground truth and schedule are read.',
        robot_ids,
    ),
    ParamSpec(
        'team_namespaces',
        [''],
        "Namespace of each robot of team, in the order of team (as the agents' "
        'team_namespaces); relative entries are relative to this node\'s namespace. [""]: '
        "robotN in this node's namespace.",
        namespaces_list,
    ),
    ParamSpec('output', '', 'Write the final report (JSON) here at shutdown; empty: do not.'),
    ParamSpec(
        'tracks_output',
        '',
        'Write the sampled tracks (npz: per robot grid_ns, stamp_ns, x, P) here at '
        'shutdown; empty: do not.',
    ),
    ParamSpec(
        'publish_paths',
        True,
        "Publish robotN/ground_truth_path (nav_msgs/Path of each robot's ground truth) at "
        'most 2 Hz while someone subscribes.',
    ),
    ParamSpec(
        'tum_dir',
        '',
        "Write each robot's estimate and ground truth in TUM format (robotN_estimate.tum, "
        'robotN_ground_truth.tum: the metric samples, for evo_ape / evo_rpe) into this '
        'directory at shutdown; empty: do not.',
    ),
    ParamSpec(
        'bag_output',
        '',
        "Record what the evaluator reads (every robot's pose, schedule, ground_truth, "
        'path, markers and ground_truth_path, and the landmarks) into a new rosbag2 MCAP '
        'bag at this path, at the header stamps; empty: do not.',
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
        _seconds(DEFAULTS.record_period_ns),
        'Grid period of the accuracy metrics [s of message time].',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'report_period',
        5.0,
        'Wall-time period of the live report in the log [s].',
        at_least(0.0, strict=True),
    ),
    ParamSpec(
        'exit_after_replay',
        True,
        'Once the bag player has announced the end of the replay (replay_end) and the agents '
        'are done (see quiet_time), write the report and exit (status 0).',
    ),
    ParamSpec(
        'quiet_time',
        10.0,
        'After the end of the replay the evaluator finishes once every robot has published '
        'its pose up to the end and nothing came for 1 s, or at the latest after this much '
        'wall time without any pose or decision [s] (an agent that stopped early).',
        at_least(0.0, strict=True),
    ),
    EXECUTOR_PARAM,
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


def team_namespace(namespace: str) -> str:
    """The team's namespace of an agent in ``namespace``: it without its last part ('' at /)."""
    return namespace.rstrip('/').rpartition('/')[0]


def resolve_team_namespaces(
    entries: Sequence[str],
    team: Sequence[int],
    namespace: str,
    *,
    node: str = 'agent',
    base: str | None = None,
) -> dict[int, str]:
    """Robot id -> absolute namespace of every robot of ``team``.

    ``entries`` is the team_namespaces parameter: [""] gives ``<team ns>/robotN``; else
    one namespace per id of ``team``, relative ones resolved against the team's
    namespace (:func:`team_namespace` of ``namespace``, or ``base`` when given: the
    evaluator sits at the team's level). Raises ParameterError when the lengths differ
    or two robots resolve to one namespace.
    """
    base = team_namespace(namespace) if base is None else base.rstrip('/')
    if list(entries) == ['']:
        return {int(j): f'{base}/robot{int(j)}' for j in team}
    if len(entries) != len(team):
        raise ParameterError(
            f'{node}: team_namespaces has {len(entries)} entries {list(entries)} but team has '
            f'{len(team)} ids {list(team)}; give one namespace per id, in the order of team'
        )
    out = {}
    for j, e in zip(team, entries, strict=True):
        out[int(j)] = e.rstrip('/') if e.startswith('/') else f'{base}/{e}'.replace('//', '/')
    if len(set(out.values())) != len(out):
        raise ParameterError(
            f'{node}: team_namespaces {list(entries)} resolve to repeated namespaces '
            f'{list(out.values())} (team namespace {base or "/"!r}); give each robot its own'
        )
    return out


def robot_id_from_namespace(
    namespace: str, namespaces: Mapping[int, str] | None = None
) -> int | None:
    """The id whose team namespace is ``namespace`` (default naming: N of .../robotN), or None."""
    ns = '/' + namespace.strip('/')
    if namespaces is None:
        m = re.fullmatch(r'.*/robot(\d+)', ns)
        return int(m.group(1)) if m else None
    for j, name in namespaces.items():
        if name == ns:
            return j
    return None


def frame_prefix_of(prefix: str, namespace: str) -> str:
    """The frame prefix of ``prefix`` ('auto': the namespace's last part and '/')."""
    if prefix != 'auto':
        return prefix
    last = namespace.rstrip('/').rpartition('/')[2]
    return f'{last}/' if last else ''


@dataclass(frozen=True)
class AgentParams:
    """The agent's parameters, validated and converted once at start-up.

    Built by :meth:`from_values` from the declared values; the node reads these fields
    (SI units, times in int ns where they meet message stamps) and never converts units
    per message.

    Attributes:
        values: the validated parameter values, read-only (name -> value).
        robot_id: this robot's id (from ``robot_id`` or the namespace /robotN).
        team: ids of the team, this robot included.
        settings: the team settings this agent runs with (its ``landmarks_for`` holds
            this robot when ``use_landmarks``); :meth:`agent_config` and
            :func:`~dmv_sched.sim.settings.robot_scheduler` read it, as the engine does.
        R_robot, R_landmark: 2x2 noise of teammate and landmark measurements [m^2, rad^2].
        pose_period_ns: period of pose [ns of message time]; 0: after every input.
        reorder_ns, time_jump_ns, max_future_ns: reorder_window, time_jump_threshold
            and max_future [ns].
        start_time_ns: inputs before this are ignored [ns].
        namespaces: robot id -> its absolute namespace (team_namespaces resolved).
        map_frame, odom_frame, base_frame: the frames of the outputs (prefix applied to
            odom and base).
    """

    values: Mapping[str, Any]
    robot_id: int
    team: tuple[int, ...]
    settings: EngineConfig
    R_robot: Any
    R_landmark: Any
    pose_period_ns: int
    reorder_ns: int
    time_jump_ns: int
    max_future_ns: int
    start_time_ns: int
    namespaces: Mapping[int, str] = field(default_factory=dict)
    map_frame: str = 'map'
    odom_frame: str = 'odom'
    base_frame: str = 'base_link'

    @property
    def teammates(self) -> tuple[int, ...]:
        """The team without this robot."""
        return tuple(j for j in self.team if j != self.robot_id)

    def agent_config(self, landmarks: Mapping[int, MapPoint] | None = None) -> AgentConfig:
        """The core configuration (:func:`~dmv_sched.sim.settings.agent_config`)."""
        return agent_config(self.settings, self.robot_id, self.team, landmarks)

    @classmethod
    def from_values(
        cls, values: Mapping[str, Any], namespace: str = '', *, node: str = 'agent'
    ) -> AgentParams:
        """Validate ``values`` (defaults for missing names) and convert them once.

        Raises ParameterError naming every bad value and what to do.
        """
        p = {s.name: values.get(s.name, s.default) for s in AGENT_PARAMS}
        validate(AGENT_PARAMS, p, node=node)
        team = tuple(int(v) for v in p['team'])
        names = resolve_team_namespaces(p['team_namespaces'], team, namespace, node=node)
        default_naming = list(p['team_namespaces']) == ['']
        rid = int(p['robot_id']) or robot_id_from_namespace(
            namespace, None if default_naming else names
        )
        if not rid and default_naming:
            raise ParameterError(
                f'{node}: robot_id is 0 and the namespace {namespace!r} does not end in '
                "/robotN; pass -p robot_id:=N or -r __ns:=/robotN, or list the team's "
                'namespaces in team_namespaces'
            )
        if not rid:
            raise ParameterError(
                f'{node}: robot_id is 0 and the namespace {namespace!r} is none of the team '
                f'namespaces {dict(names)}; pass -p robot_id:=N, or list this namespace in '
                'team_namespaces'
            )
        if rid not in team:
            raise ParameterError(f'robot_id {rid} is not in team {list(team)}; fix team')
        own = '/' + namespace.strip('/')
        if namespace and names[rid] != own:  # '' : no node (the settings checked alone)
            how = (
                'fix team_namespaces or robot_id'
                if p['team_namespaces'] != ['']
                else f"run it in {names[rid]!r} (-r __ns:={names[rid]}) or list the team's "
                'namespaces in team_namespaces'
            )
            raise ParameterError(
                f'{node}: robot {rid} belongs in namespace {names[rid]!r} but this node runs '
                f'in {own!r}, so its teammates would not find it; {how}'
            )
        prefix = frame_prefix_of(str(p['frame_prefix']), namespace)
        for name, why in (
            ('belief_resend', ''),
            ('belief_wait', ', or teammates time out while we wait'),
        ):
            if p[name] >= p['belief_timeout']:
                raise ParameterError(
                    f'{name} ({p[name]} s) must be shorter than belief_timeout '
                    f'({p["belief_timeout"]} s){why}'
                )
        gp = float(p['gate_probability'])
        rate = float(p['metadata_rate'])
        try:
            needs = scheduler_metadata(
                p['scheduler'], p['model_path'] or None, p['metadata_variant']
            )
        except DmvSchedError as err:
            raise ParameterError(f'{node}: scheduler {p["scheduler"]!r}: {err}') from err
        if needs is not None and needs != p['metadata_variant']:
            raise ParameterError(
                f'{node}: scheduler {p["scheduler"]!r} reads {needs!r} metadata but '
                f'metadata_variant is {p["metadata_variant"]!r}; set -p metadata_variant:={needs}'
            )
        try:
            settings = EngineConfig(
                scheduler=p['scheduler'],
                q=int(p['max_measurements']),
                seed=int(p['random_seed']),
                landmarks_for=(rid,) if p['use_landmarks'] else (),
                metadata_variant=p['metadata_variant'],
                belief_form=p['belief_form'],
                motion_noise=MotionNoise(
                    alpha_v=float(p['alpha_v']),
                    sigma_w=float(p['sigma_w']),
                    sigma_v_min=float(p['sigma_v_min']),
                ),
                meas_noise=MeasurementNoise(float(p['sigma_range']), float(p['sigma_bearing'])),
                landmark_noise=MeasurementNoise(
                    float(p['landmark_sigma_range']), float(p['landmark_sigma_bearing'])
                ),
                gate=Gate(gp) if gp > 0 else None,
                initial_covariance=tuple(float(v) for v in p['initial_covariance']),
                metadata_period_ns=int(1e9 / rate) if rate > 0 else 0,
                metadata_max_age_ns=int(p['metadata_max_age'] * 1e9),
                history_ns=int(p['belief_history'] * 1e9),
                oracle=False,
                model_path=p['model_path'] or None,
            )
        except DmvSchedError as err:
            raise ParameterError(f'{node}: {err}') from err
        pose_rate = float(p['pose_rate'])
        return cls(
            values=MappingProxyType(p),
            robot_id=rid,
            team=team,
            settings=settings,
            R_robot=settings.meas_noise.R,
            R_landmark=(settings.landmark_noise or settings.meas_noise).R,
            pose_period_ns=int(round(1e9 / pose_rate)) if pose_rate > 0 else 0,
            reorder_ns=int(p['reorder_window'] * 1e9),
            time_jump_ns=int(p['time_jump_threshold'] * 1e9),
            max_future_ns=int(p['max_future'] * 1e9),
            start_time_ns=int(p['start_time_ns']),
            namespaces=MappingProxyType(names),
            map_frame=str(p['map_frame']),
            odom_frame=prefix + str(p['odom_frame']),
            base_frame=prefix + str(p['base_frame']),
        )


def agent_parameters(settings: EngineConfig, robot_id: int, team: Sequence[int]) -> dict[str, Any]:
    """The agent node parameters that set ``settings`` for robot ``robot_id`` of ``team``.

    The inverse of :meth:`AgentParams.from_values` for the team settings: the agent's
    ``AgentParams.settings`` equals ``settings`` (up to ``landmarks_for``, which a node
    only knows for itself, and ``oracle`` / ``record_period_ns``, which are the engine's).
    The team runner adds its run-time parameters (``use_sim_time``, ``start_time_ns``,
    timeouts).
    """
    s = settings
    lm = s.landmark_noise or s.meas_noise
    return {
        'robot_id': int(robot_id),
        'team': [int(r) for r in team],
        'scheduler': s.scheduler,
        'max_measurements': s.q,
        'model_path': s.model_path or '',
        'metadata_variant': str(s.metadata_variant),
        'belief_form': str(s.belief_form),
        'metadata_rate': 1e9 / s.metadata_period_ns if s.metadata_period_ns else 0.0,
        'metadata_max_age': _seconds(s.metadata_max_age_ns),
        'belief_history': _seconds(s.history_ns),
        'alpha_v': s.motion_noise.alpha_v,
        'sigma_v_min': s.motion_noise.sigma_v_min,
        'sigma_w': s.motion_noise.sigma_w,
        'sigma_range': s.meas_noise.sigma_range,
        'sigma_bearing': s.meas_noise.sigma_bearing,
        'landmark_sigma_range': lm.sigma_range,
        'landmark_sigma_bearing': lm.sigma_bearing,
        'gate_probability': s.gate.probability if s.gate is not None else 0.0,
        'use_landmarks': int(robot_id) in s.landmarks_for,
        'initial_covariance': [float(v) for v in s.initial_covariance],
        'random_seed': s.seed,
    }
