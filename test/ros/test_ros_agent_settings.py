"""The agent's settings from its parameter values (dmv_sched.ros.agent_settings), in process."""

from __future__ import annotations

import numpy as np
import pytest

from dmv_sched.core.agent import BeliefForm, MetadataVariant
from dmv_sched.ros.agent_settings import agent_settings, robot_id_from_namespace
from dmv_sched.ros.params import AGENT_PARAMS, ParameterError

DEFAULTS = {s.name: s.default for s in AGENT_PARAMS}


def settings(ns='/robot3', **changes):
    return agent_settings({**DEFAULTS, **changes}, ns, '/robot3/agent')


@pytest.mark.parametrize(
    ('ns', 'rid'), [('/robot3', 3), ('/robot12/', 12), ('/team/robot2', 2), ('/rover1x', None)]
)
def test_the_robot_id_comes_from_a_namespace_ending_in_robot_n(ns, rid):
    assert robot_id_from_namespace(ns) == rid


def test_defaults_give_the_documented_units():
    s = settings()
    rt, core = s.runtime, s.core
    assert (rt.robot_id, rt.team, s.teammates) == (3, (1, 2, 3, 4, 5), (1, 2, 4, 5))
    assert (rt.form, rt.variant) == (BeliefForm.FULL, MetadataVariant.TRACE)
    assert (rt.reorder_ns, rt.jump_ns, rt.max_future_ns) == (100_000_000, 2 * 10**9, 10 * 10**9)
    assert (rt.belief_wait_s, rt.belief_resend_s, rt.belief_timeout_s) == (0.3, 0.4, 1.0)
    assert (rt.metadata_wait_s, rt.idle_flush_s, rt.pose_period_ns) == (0.5, 1.0, 100_000_000)
    assert (core.q, core.history_ns, core.metadata_max_age_ns) == (2, 20 * 10**9, 2 * 10**9)
    assert core.metadata_period_ns == 100_000_000 and core.gate is not None
    np.testing.assert_allclose(np.diag(s.R_robot), [0.147**2, 0.1**2])
    np.testing.assert_allclose(np.diag(s.R_landmark), [0.5**2, 0.03**2])


def test_zero_rates_and_probability_switch_things_off():
    s = settings('/robot2', pose_rate=0.0, metadata_rate=0.0, gate_probability=0.0, robot_id=2)
    assert (s.runtime.pose_period_ns, s.core.metadata_period_ns, s.core.gate) == (0, 0, None)
    assert s.runtime.robot_id == 2  # the parameter (a robot_id of another namespace is refused)


@pytest.mark.parametrize(
    ('ns', 'changes', 'match'),
    [
        ('/rover', {}, "robot_id is 0 and the namespace '/rover' does not end in /robotN"),
        ('/robot3', {'team': [1, 2]}, r'robot_id 3 is not in team \[1, 2\]; fix team'),
        (
            '/robot3',
            {'belief_resend': 1.0},
            r'belief_resend \(1.0 s\) must be shorter than belief_timeout \(1.0 s\)',
        ),
        ('/robot3', {'belief_wait': 2.0}, 'or teammates time out while we wait'),
    ],
)
def test_rules_across_parameters_refuse_with_the_fix(ns, changes, match):
    with pytest.raises(ParameterError, match=match):
        settings(ns, **changes)


def test_teammates_are_found_under_the_listed_namespaces():
    s = settings(
        '/fleet/tb3_1',
        team=[1, 2, 3],
        robot_id=0,
        team_namespaces=['tb3_0', '/fleet/tb3_1', '/other/tb3_2'],
    )
    assert s.runtime.robot_id == 2  # its namespace's place in team_namespaces
    assert s.namespaces == {1: '/fleet/tb3_0', 2: '/fleet/tb3_1', 3: '/other/tb3_2'}
    assert s.runtime.teammate_names == {1: '/fleet/tb3_0', 3: '/other/tb3_2'}
    # frames: the namespace's last part prefixes odom and base (frame_prefix auto)
    assert (s.frame_id, s.odom_frame, s.base_frame) == ('map', 'tb3_1/odom', 'tb3_1/base_link')


def test_the_default_naming_is_robot_n_next_to_this_robot():
    s = settings('/team/robot3')
    assert s.namespaces[1] == '/team/robot1' and s.namespaces[3] == '/team/robot3'
    assert s.base_frame == 'robot3/base_link'
    p = settings('/team/robot3', frame_prefix='', base_frame='base_footprint')
    assert p.base_frame == 'base_footprint'


@pytest.mark.parametrize(
    ('ns', 'changes', 'match'),
    [
        (
            '/fleet/tb3_0',
            {'team': [1, 2], 'team_namespaces': ['tb3_0']},
            r'team_namespaces has 1 entries \[.tb3_0.\] but team has 2 ids \[1, 2\]',
        ),
        (
            '/fleet/tb3_0',
            {'team': [1, 2], 'team_namespaces': ['tb3_0', 'a//b']},
            r"team_namespaces = \['tb3_0', 'a//b'\]: 'a//b' is not a valid namespace",
        ),
        (
            '/fleet/tb3_0',
            {'team': [1, 2], 'team_namespaces': ['tb3_0', '/fleet/tb3_0']},
            'resolve to repeated namespaces',
        ),
        (
            '/fleet/tb3_0',
            {'team': [1, 2], 'robot_id': 2, 'team_namespaces': ['tb3_0', 'tb3_1']},
            "robot 2 belongs in namespace '/fleet/tb3_1' but this node runs in '/fleet/tb3_0'",
        ),
        (
            '/tb3_0',
            {'team': [1, 2], 'robot_id': 0},
            "robot_id is 0 and the namespace '/tb3_0' does not end in /robotN",
        ),
        (
            '/tb3_0',
            {'team': [1, 2], 'robot_id': 1},
            r"robot 1 belongs in namespace '/robot1' but this node runs in '/tb3_0'.*"
            'team_namespaces',
        ),
        ('/robot1', {'team': [1, 2], 'map_frame': '/map'}, 'map_frame = .*leading /'),
    ],
)
def test_names_that_cannot_be_resolved_are_refused(ns, changes, match):
    with pytest.raises(ParameterError, match=match):
        settings(ns, **changes)
