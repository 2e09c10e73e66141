"""Diagnostics over a recent window and stale inputs (protocol/health.py), on a fake clock."""

from __future__ import annotations

import pytest

from dmv_sched.protocol.health import CounterWindow, HealthInputs, Level, assess, rates


def inputs(**changes) -> HealthInputs:
    base = {
        'now': 100.0,
        'started': 90.0,
        'initialized': True,
        'waiting_for': 'initialpose',
        'last_odometry': 99.9,
        'odometry_topic': '/fleet/tb3_0/odom',
        'last_metadata': {2: 99.5},
        'teammate_names': {2: '/fleet/tb3_1'},
        'recent': {},
        'window_s': 10.0,
        'odom_timeout_s': 2.0,
        'metadata_timeout_s': 5.0,
        'map_missing_s': None,
    }
    return HealthInputs(**{**base, **changes})


def test_counter_window_counts_only_the_last_window():
    w = CounterWindow(10.0)
    c = {'rejected_bad_odometry': 1, 'input_odometry': 0}
    w.sample(0.0, c)
    for t in range(1, 31):  # sampled every second, as the diagnostics timer does
        c = {'rejected_bad_odometry': 1, 'input_odometry': 20 * t}
        recent, span = w.recent(float(t), c)
        w.sample(float(t), c)
    # the one rejection (before t = 0) is outside the window; 20 odometry messages a second
    assert recent == {'input_odometry': 200}
    assert span == pytest.approx(10.0)
    assert rates(recent, span, ['input_odometry', 'measurement_steps']) == {
        'input_odometry': pytest.approx(20.0),
        'measurement_steps': 0.0,
    }


def test_counter_window_early_in_a_run_covers_what_it_has():
    w = CounterWindow(10.0)
    assert w.recent(0.0, {'a': 3}) == ({'a': 3}, 0.0)  # before any sample: lifetime
    w.sample(0.0, {'a': 3})
    assert w.recent(4.0, {'a': 5}) == ({'a': 2}, 4.0)


def test_counter_window_refuses_an_empty_window():
    with pytest.raises(ValueError, match='window_s must be > 0 s'):
        CounterWindow(0.0)


def test_one_rejection_does_not_latch_warn():
    # the case: one rejected message, then nothing wrong for a whole window
    assert assess(inputs(recent={'rejected_bad_odometry': 1})) == (
        Level.WARN,
        '1 rejected in the last 10 s (rejected_bad_odometry 1)',
    )
    assert assess(inputs(recent={'input_odometry': 200})) == (Level.OK, 'localizing')


def test_stopped_odometry_is_an_error_with_the_reason():
    level, msg = assess(inputs(last_odometry=95.0))
    assert level == Level.ERROR
    assert msg == (
        'no odometry on /fleet/tb3_0/odom for 5.0 s (odom_timeout 2 s): the estimate is not '
        'propagated'
    )
    level, msg = assess(inputs(last_odometry=None, initialized=False))
    assert level == Level.ERROR
    assert msg.startswith('no odometry yet on /fleet/tb3_0/odom for 10.0 s')
    assert msg.endswith('; not initialized: waiting for initialpose')


def test_a_silent_teammate_is_a_warning_naming_it():
    assert assess(inputs(last_metadata={2: 94.0})) == (
        Level.WARN,
        'no teammate metadata: robot 2 (/fleet/tb3_1) 6.0 s',
    )
    assert assess(inputs(last_metadata={2: None}))[1] == (
        'no teammate metadata: robot 2 (/fleet/tb3_1) never'
    )
    # within metadata_timeout of the start nothing is said yet
    assert assess(inputs(last_metadata={2: None}, started=97.0)) == (Level.OK, 'localizing')


def test_not_initialized_is_a_warning_saying_what_it_waits_for():
    assert assess(inputs(initialized=False)) == (
        Level.WARN,
        'not initialized: waiting for initialpose',
    )


def test_belief_timeouts_in_the_window_warn():
    assert assess(inputs(recent={'belief_timeouts': 2})) == (
        Level.WARN,
        '2 belief request timeouts in the last 10 s',
    )


def test_a_missing_landmark_map_is_ranked_like_the_other_conditions():
    no_map = (
        'no landmark map after 7.9 s of input (use_landmarks is set): landmark sightings are '
        'dropped as unknown targets'
    )
    assert assess(inputs(map_missing_s=7.9)) == (Level.WARN, no_map)
    # an ERROR comes first, the map's WARN after it, other WARNs in their order
    level, msg = assess(inputs(map_missing_s=7.9, last_odometry=95.0, last_metadata={2: None}))
    assert level == Level.ERROR
    parts = msg.split('; ')
    assert parts[0].startswith('no odometry on /fleet/tb3_0/odom')
    assert parts[1:] == [no_map, 'no teammate metadata: robot 2 (/fleet/tb3_1) never']
    assert assess(inputs(map_missing_s=None)) == (Level.OK, 'localizing')
