"""Parameters a user can trust (issue 15, items 2 and 5): integers for doubles, read-only
start-up parameters with their ranges, the package's one-line error for a wrong type.

The first tests are in-process (the pure checks of ``dmv_sched.ros.params`` and the
descriptors of ``dmv_sched.ros.declare``); the last start the agent, the player and the
evaluator as processes and talk to them through rclpy's parameter client.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix

from dmv_sched.ros.params import (
    AGENT_PARAMS,
    EVALUATOR_PARAMS,
    PLAYER_PARAMS,
    ParameterError,
    ParamSpec,
    at_least,
    coerce,
    constraint_text,
)

LIB = Path(get_package_prefix('dmv_sched')) / 'lib' / 'dmv_sched'
SPECS = {s.name: s for s in (*AGENT_PARAMS, *PLAYER_PARAMS, *EVALUATOR_PARAMS)}


@pytest.mark.parametrize(
    ('name', 'given', 'expected'),
    [
        ('rate', 5, 5.0),  # -p rate:=5
        ('belief_timeout', 2, 2.0),  # -p belief_timeout:=2
        ('belief_timeout', 2.5, 2.5),
        ('initial_pose', [1, 2, 0], [1.0, 2.0, 0.0]),  # an integer array for a double array
        ('max_measurements', 3, 3),
        ('team', [1, 2], [1, 2]),
        ('use_landmarks', True, True),
        ('scheduler', 'sg', 'sg'),
    ],
)
def test_integers_are_accepted_for_doubles(name, given, expected):
    got = coerce(SPECS[name], given, node='/n')
    assert got == expected and type(got) is type(expected)
    if isinstance(expected, list):
        assert [type(v) for v in got] == [type(v) for v in expected]


@pytest.mark.parametrize(
    ('name', 'given', 'message'),
    [
        (
            'belief_timeout',
            'fast',
            "/n: parameter belief_timeout = 'fast' is a string, it takes a double "
            '(e.g. -p belief_timeout:=1.0)',
        ),
        (
            'max_measurements',
            2.5,
            'parameter max_measurements = 2.5 is a double, it takes an integer',
        ),
        ('use_landmarks', 1, 'parameter use_landmarks = 1 is an integer, it takes a bool'),
        ('scheduler', 3, 'parameter scheduler = 3 is an integer, it takes a string'),
        ('rate', True, 'parameter rate = True is a bool, it takes a double'),
        ('team', [1.5, 2.0], 'parameter team = [1.5, 2.0] is a double array, it takes'),
        ('initial_pose', 'zero', "parameter initial_pose = 'zero' is a string"),
    ],
)
def test_any_other_type_is_one_line_naming_the_parameter(name, given, message):
    with pytest.raises(ParameterError) as err:
        coerce(SPECS[name], given, node='/n')
    text = str(err.value)
    assert message in text
    assert '\n' not in text and 'fix it in the params file' in text


def test_constraints_say_what_each_parameter_accepts():
    assert constraint_text(SPECS['rate']) == 'a finite number > 0.0'
    assert constraint_text(SPECS['max_measurements']) == 'an integer >= 1'
    assert constraint_text(SPECS['gate_probability']) == 'in [0.0, 0.999999]'
    assert constraint_text(SPECS['belief_form']) == 'one of: full, compact'
    assert constraint_text(SPECS['team']).startswith('a non-empty list of distinct robot ids')
    assert constraint_text(SPECS['initial_covariance']) == 'a list of 3 finite numbers > 0'


def test_every_startup_parameter_has_a_read_only_descriptor_with_its_range():
    from dmv_sched.ros.declare import descriptor

    for spec in SPECS.values():
        d = descriptor(spec)
        assert d.read_only and d.description == spec.description
    d = descriptor(SPECS['rate'])
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (
        0.0,
        math.inf,
    )
    assert d.additional_constraints == 'a finite number > 0.0'
    d = descriptor(SPECS['gate_probability'])
    assert d.floating_point_range[0].to_value == 0.999999
    d = descriptor(SPECS['max_measurements'])
    assert d.integer_range[0].from_value == 1 and d.integer_range[0].to_value == 2**63 - 1
    d = descriptor(ParamSpec('n', 3, 'a count', at_least(0)))
    assert d.integer_range[0].from_value == 0 and not d.floating_point_range


# -- real processes ---------------------------------------------------------------------


@pytest.fixture
def client_node():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('param_test_client', context=ctx)
    node.test_executor = SingleThreadedExecutor(context=ctx)
    node.test_executor.add_node(node)
    try:
        yield node
    finally:
        node.test_executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _wait(node, future, timeout_s=20.0):
    node.test_executor.spin_until_future_complete(future, timeout_sec=timeout_s)
    assert future.done(), 'no answer from the parameter service'
    return future.result()


@pytest.mark.ros
def test_agent_takes_integers_and_refuses_runtime_changes(procs, client_node):
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    from dmv_sched.ros.declare import RESTART_REASON

    agent = procs.start(
        [
            str(LIB / 'agent'),
            '--ros-args',
            '-r',
            '__ns:=/robot1',
            '-p',
            'team:=[1,3]',
            '-p',
            'scheduler:=sg',
            '-p',
            'belief_timeout:=2',  # integers for doubles, as a user types them
            '-p',
            'metadata_rate:=5',
            '-p',
            'pose_rate:=10',
            '-p',
            'initial_pose:=[1,2,0]',
        ],
        env={**os.environ},
    )
    cli = AsyncParameterClient(client_node, '/robot1/agent')
    assert cli.wait_for_services(timeout_sec=60.0), agent.poll()
    got = _wait(
        client_node, cli.get_parameters(['belief_timeout', 'metadata_rate', 'initial_pose'])
    )
    values = got.values
    assert values[0].type == ParameterType.PARAMETER_DOUBLE and values[0].double_value == 2.0
    assert values[1].type == ParameterType.PARAMETER_DOUBLE and values[1].double_value == 5.0
    assert list(values[2].double_array_value) == [1.0, 2.0, 0.0]
    desc = _wait(client_node, cli.describe_parameters(['max_measurements', 'belief_timeout']))
    q, timeout = desc.descriptors
    assert q.read_only and q.integer_range[0].from_value == 1
    assert timeout.read_only and timeout.floating_point_range[0].from_value == 0.0
    assert timeout.additional_constraints == 'a finite number > 0.0'
    res = _wait(client_node, cli.set_parameters([Parameter('max_measurements', value=0)]))
    assert not res.results[0].successful
    assert res.results[0].reason == f'max_measurements: {RESTART_REASON}'
    res = _wait(client_node, cli.set_parameters([Parameter('scheduler', value='bogus')]))
    assert not res.results[0].successful and RESTART_REASON in res.results[0].reason
    got = _wait(client_node, cli.get_parameters(['max_measurements', 'scheduler']))
    assert got.values[0].integer_value == 2 and got.values[1].string_value == 'sg'
    assert agent.poll() is None  # still running


@pytest.mark.ros
@pytest.mark.parametrize(
    ('exe', 'args', 'expected'),
    [
        (
            'agent',
            ['-r', '__ns:=/robot1', '-p', 'belief_timeout:=fast'],
            "ERROR: /robot1/agent: parameter belief_timeout = 'fast' is a string, it takes a "
            'double (e.g. -p belief_timeout:=1.0)',
        ),
        (
            'evaluator',
            ['-p', 'record_period:=[1,2]'],
            'ERROR: /evaluator: parameter record_period = [1, 2] is an integer array',
        ),
        # rate:=5 is accepted: the player gets as far as the bag
        ('bag_player', ['-p', 'rate:=5', '-p', 'bag:=/nonexistent'], 'is not a rosbag2 bag'),
        (
            'bag_player',
            ['-p', 'rate:=fast', '-p', 'bag:=/nonexistent'],
            "ERROR: /bag_player: parameter rate = 'fast' is a string, it takes a double",
        ),
    ],
)
def test_a_wrong_type_is_the_packages_one_line_error(procs, exe, args, expected):
    proc = procs.start([str(LIB / exe), '--ros-args', *args])
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, (out, err)
    assert expected in err, err
    assert 'Traceback' not in err and 'InvalidParameterTypeException' not in err


def _ros2_cli() -> str | None:
    import shutil
    import sys

    here = Path(sys.prefix) / 'bin' / 'ros2'
    return str(here) if here.is_file() else shutil.which('ros2')


@pytest.mark.ros
@pytest.mark.skipif(
    _ros2_cli() is None,
    reason='the real ros2 CLI is not installed here (../shared/ros2-tools/install.sh, run by '
    'make setup when ../shared is there, installs it)',
)
def test_real_ros2_param_describe_get_and_set(procs):
    import subprocess
    import time

    from dmv_sched.ros.declare import RESTART_REASON

    ros2 = _ros2_cli()
    agent = procs.start(
        [str(LIB / 'agent'), '--ros-args', '-r', '__ns:=/robot1', '-p', 'team:=[1,3]']
        + ['-p', 'scheduler:=sg', '-p', 'belief_timeout:=2']
    )

    def cli(*args: str) -> str:
        res = subprocess.run(
            # 2 s to discover the node (on localhost it takes well under 1 s; the loop
            # below asks again until it is found): 5 s made this test 45 s of the suite
            [ros2, 'param', *args, '--no-daemon', '--spin-time', '2'],
            capture_output=True,
            text=True,
            timeout=60,
        )
        return res.stdout + res.stderr

    out = ''
    for _ in range(12):  # until the node is discovered
        out = cli('describe', '/robot1/agent', 'belief_timeout')
        if 'Read only: true' in out:
            break
        time.sleep(1.0)
    assert 'Type: double' in out and 'Read only: true' in out, out
    assert 'Min value: 0.0' in out and 'a finite number > 0.0' in out, out
    assert 'Double value is: 2.0' in cli('get', '/robot1/agent', 'belief_timeout')
    out = cli('set', '/robot1/agent', 'max_measurements', '0')
    assert f'Setting parameter failed: max_measurements: {RESTART_REASON}' in out, out
    assert 'Integer value is: 2' in cli('get', '/robot1/agent', 'max_measurements')
    assert agent.poll() is None


@pytest.mark.parametrize('spec', list(SPECS.values()), ids=list(SPECS))
def test_every_default_is_a_plain_type_and_passes_its_own_check(spec):
    # defaults read from the team settings (e.g. BeliefForm, a StrEnum) are rendered plain,
    # so the value a params file or -p gives (a str) is of the declared type
    plain = (bool, int, float, str, list)
    assert type(spec.default) in plain, (spec.name, type(spec.default))
    assert coerce(spec, spec.default, node='/n') == spec.default
    text = str(spec.default) if isinstance(spec.default, str) else None
    if text is not None:
        assert coerce(spec, text, node='/n') == text
