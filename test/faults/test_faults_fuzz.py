"""Property-based fuzzing of the UTIAS parser and the message validators.

Each strategy mixes well-formed inputs with random values (team ids, finite values,
SPD covariances from random factors, valid stamps, UTIAS lines of random numbers)
and garbage, so both paths run: garbage raises only our errors, and what is accepted
is checked (values kept exactly, message round trips, a DMV update with it stays
finite and positive definite). Each test reports its accepted share in the terminal
summary and asserts it is at least 20%.
"""

import math
import string

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message

from dmv_sched.core.dmv import dmv_update
from dmv_sched.errors import DmvSchedError
from dmv_sched.io.utias import load_dataset
from dmv_sched.ros import convert
from dmv_sched_interfaces.msg import (
    Belief,
    RelativeMeasurement,
    RelativeMeasurementArray,
    TraceMetadata,
)

MIN_ACCEPTED = 0.2
HEADER = '# UTIAS fuzz\n'
SETTINGS = settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
finite = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)


def spd(n):
    """SPD n x n matrices L L^T + eps I from random factors L (entries in [-3, 3])."""
    return st.tuples(
        st.lists(st.floats(-3.0, 3.0), min_size=n * n, max_size=n * n),
        st.floats(1e-6, 1.0),
    ).map(lambda a: _spd(np.reshape(a[0], (n, n)), a[1]))


def _spd(L, eps):
    P = L @ L.T + eps * np.eye(len(L))
    return 0.5 * (P + P.T)


def _check_update(x_j, P_j, z=None, R=None, x_i=None):
    """A DMV update of a robot (default 2 m from the teammate) stays finite and SPD."""
    if x_i is None:
        x_i = np.array([x_j[0] - 2.0, x_j[1] + 1.0, 0.3])
    P_i = np.diag([0.2, 0.3, 0.05])
    if z is None:
        z = np.array([math.hypot(2.0, 1.0), 0.1])
    R = np.diag([0.02, 0.01]) if R is None else R
    res = dmv_update(x_i, P_i, x_j, P_j, z, R)
    assert np.isfinite(res.x).all() and np.isfinite(res.P).all()
    assert np.linalg.eigvalsh(res.P).min() > 0.0
    assert np.linalg.det(res.P) <= np.linalg.det(P_i) * (1 + 1e-9)


# --- metadata -----------------------------------------------------------------------

TEAM, ME = (1, 2, 3), 1

valid_metadata = st.tuples(
    st.sampled_from([2, 3]),
    st.floats(1e-9, 1e6),
    st.sampled_from(['trace', 'position_cov']),
    spd(2).map(lambda P: [P[0, 0], P[0, 1], P[1, 1]]),
    st.integers(0, 2**31 - 1),
    st.integers(0, 999_999_999),
)
garbage_metadata = st.tuples(
    st.integers(0, 70000),
    floats,
    st.sampled_from(['trace', 'position_cov', '', 'x' * 300]),
    st.lists(floats, max_size=5),
    st.integers(0, 2**31 - 1),
    st.integers(0, 999_999_999),
)


def test_metadata_validator(fuzz_share):
    seen = {'accepted': 0, 'total': 0}

    @SETTINGS
    @given(st.one_of(valid_metadata, garbage_metadata))
    @example((2, 1e6, 'trace', [], 0, 0))  # the largest trace accepted
    @example((2, float(np.nextafter(1e6, 2e6)), 'trace', [], 0, 0))  # just above: rejected
    @example((3, 5e-324, 'position_cov', [1.0, 0.0, 1.0], 2**31 - 1, 999_999_999))
    @example((3, 1.0, 'position_cov', [1.0, 1.0, 1.0], 1, 0))  # singular block: rejected
    @example((1, 1.0, 'trace', [], 1, 0))  # our own id: rejected
    def run(case):
        agent_id, trace, variant, pc, sec, nsec = case
        m = TraceMetadata()
        m.agent_id, m.trace, m.variant, m.position_cov = agent_id, trace, variant, pc
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
        mine = variant if variant in ('trace', 'position_cov') else 'trace'
        other = 'trace' if mine == 'position_cov' else 'position_cov'
        seen['total'] += 1
        raw = serialize_message(m)  # the agent reads metadata from the CDR bytes (raw=True)
        try:
            md = convert.metadata_from_cdr(raw, TEAM, ME, mine)
        except convert.Rejected as err:
            assert err.reason.startswith('metadata_')
            with pytest.raises(convert.Rejected) as ref:  # the message route agrees
                convert.metadata_from_msg(m, TEAM, ME, mine)
            assert ref.value.reason == err.reason
            return
        assert convert.metadata_from_msg(m, TEAM, ME, mine) == md
        seen['accepted'] += 1
        assert md.agent_id == agent_id and md.agent_id in TEAM and md.agent_id != ME
        assert md.trace == trace and 0.0 < md.trace <= 1e6
        assert md.stamp_ns == sec * 1_000_000_000 + nsec
        if mine == 'position_cov':
            assert md.position_cov == tuple(pc)
            a, b, c = md.position_cov
            _check_update(np.array([0.0, 0.0]), np.array([[a, b], [b, c]]))
        else:
            assert md.position_cov is None
        back = TraceMetadata()
        convert.metadata_to_msg(back, md, mine, 'map')
        assert convert.metadata_from_cdr(serialize_message(back), TEAM, ME, mine) == md
        # a receiver of the other variant refuses it
        try:
            convert.metadata_from_cdr(raw, TEAM, ME, other)
        except convert.Rejected as err:
            assert err.reason == 'metadata_wrong_variant'
        else:
            raise AssertionError('metadata of the other variant accepted')

    run()
    fuzz_share('metadata validator', seen['accepted'], seen['total'], MIN_ACCEPTED)


# --- beliefs ------------------------------------------------------------------------

EXPECTED_ID = 3

valid_belief = st.one_of(
    st.tuples(
        st.just(EXPECTED_ID),
        st.just(0),
        st.lists(finite, min_size=3, max_size=3),
        spd(3).map(lambda P: P.ravel().tolist()),
    ),
    st.tuples(
        st.just(EXPECTED_ID),
        st.just(1),
        st.lists(finite, min_size=2, max_size=2),
        spd(2).map(lambda P: [P[0, 0], P[0, 1], P[1, 1]]),
    ),
)
garbage_belief = st.tuples(
    st.integers(0, 9),
    st.integers(0, 2),
    st.lists(floats, max_size=10),
    st.lists(floats, max_size=10),
)


def test_belief_validator(fuzz_share):
    seen = {'accepted': 0, 'total': 0}

    @SETTINGS
    @given(
        st.one_of(valid_belief, garbage_belief),
        st.integers(0, 2**31 - 1),
        st.sampled_from([True, True, True, False]),  # answers to the stamp asked, mostly
    )
    @example((3, 0, [0.0, 0.0, np.pi], np.eye(3).ravel().tolist()), 0, True)
    @example((3, 1, [1e4, -1e4], [1.0, 0.0, 1e-6]), 2**31 - 1, True)
    @example((3, 1, [0.0, 0.0], [1.0, 1.0, 1.0]), 1, True)  # singular: rejected
    @example((3, 0, [0.0, 0.0, 0.0], np.eye(3).ravel().tolist()), 5, False)  # wrong stamp
    def run(case, sec, right_stamp):
        agent_id, form, state, cov = case
        b = Belief()
        b.agent_id, b.form, b.state, b.covariance = agent_id, form, state, cov
        b.stamp.sec = sec
        expected = sec * 1_000_000_000 + (0 if right_stamp else 1)
        mine = 'compact' if form == 1 else 'full'
        seen['total'] += 1
        try:
            got = convert.belief_from_msg(b, EXPECTED_ID, expected, mine)
        except convert.Rejected as err:
            assert err.reason.startswith('belief_')
            return
        seen['accepted'] += 1
        assert right_stamp and got.stamp_ns == expected
        assert np.isfinite(got.x).all() and np.linalg.eigvalsh(got.P).min() > 0
        n = 3 if mine == 'full' else 2
        np.testing.assert_array_equal(got.x[:n], state)
        if mine == 'full':
            np.testing.assert_array_equal(got.P.ravel(), np.reshape(cov, (3, 3)).ravel())
        else:
            np.testing.assert_array_equal(got.P[[0, 0, 1], [0, 1, 1]], cov)
        back = Belief()
        convert.belief_to_msg(back, EXPECTED_ID, got, mine)
        assert convert.belief_from_msg(back, EXPECTED_ID, expected, mine) == got
        _check_update(got.x, got.P)

    run()
    fuzz_share('belief validator', seen['accepted'], seen['total'], MIN_ACCEPTED)


# --- measurements -------------------------------------------------------------------

ROBOT = 1
DEFAULT_R = np.diag([0.02, 0.01])

valid_element = st.tuples(
    st.integers(0, 40),
    st.just(ROBOT),
    st.floats(1e-3, 100.0),
    st.floats(-10.0, 10.0),
    st.one_of(st.just([0.0] * 4), spd(2).map(lambda P: P.ravel().tolist())),
)
garbage_element = st.tuples(
    st.integers(0, 40),
    st.integers(0, 9),
    floats,
    floats,
    st.lists(floats, min_size=4, max_size=4),
)


def test_measurement_validator(fuzz_share):
    seen = {'accepted': 0, 'total': 0}

    @SETTINGS
    @given(
        st.one_of(st.just(ROBOT), st.integers(0, 9)),
        st.lists(st.one_of(valid_element, garbage_element), max_size=6),
        st.booleans(),
    )
    @example(ROBOT, [(2, ROBOT, 1.0, np.pi, [0.0] * 4)], False)  # bearing at +pi
    @example(ROBOT, [(2, ROBOT, 1.0, -np.pi, [0.02, 0.0, 0.0, 0.01])], True)
    @example(ROBOT, [(2, ROBOT, 5e-324, 0.0, [0.0] * 4), (3, ROBOT, 0.0, 0.0, [0.0] * 4)], False)
    @example(ROBOT, [(2, ROBOT, 1.0, 0.0, [1.0, 1.0, 1.0, 1.0])], True)  # singular R: dropped
    @example(2, [(2, 2, 1.0, 0.0, [0.0] * 4)], False)  # another robot's array: rejected
    def run(observer, elements, use_cov):
        arr = RelativeMeasurementArray()
        arr.observer_id = observer
        for target, obs, rng_, brg, cov in elements:
            m = RelativeMeasurement()
            m.target_id, m.observer_id, m.range, m.bearing = target, obs, rng_, brg
            m.covariance = cov
            arr.measurements.append(m)
        seen['total'] += max(1, len(elements))
        try:
            _, meas, bad = convert.measurements_from_msg(arr, ROBOT, lambda _t: DEFAULT_R, use_cov)
        except convert.Rejected as err:
            assert observer != ROBOT and err.reason == 'wrong_observer'
            return
        assert observer == ROBOT
        seen['accepted'] += len(meas)
        assert len(meas) + sum(bad.values()) == len(elements)
        kept = [e for e in elements if e[1] == ROBOT and math.isfinite(e[2]) and e[2] > 0]
        kept = [e for e in kept if math.isfinite(e[3])]
        by_target = iter(meas)
        for target, _obs, rng_, brg, cov in kept:
            C = np.reshape(cov, (2, 2))
            if use_cov and np.any(C) and not _is_spd(C):
                continue
            m = next(by_target)
            assert m.target_id == target and m.z[0] == rng_
            assert -math.pi <= m.z[1] <= math.pi
            assert abs(math.remainder(m.z[1] - brg, 2 * math.pi)) <= 1e-12 * max(1.0, abs(brg))
            want = C if use_cov and np.any(C) else DEFAULT_R
            np.testing.assert_array_equal(m.R, want)
            r, b = float(m.z[0]), float(m.z[1])
            x_j = np.array([r * math.cos(b + 0.3), r * math.sin(b + 0.3)])  # seen from yaw 0.3
            if r > 1e-6:  # the estimates, not z, must be apart (z's range may be tiny)
                _check_update(x_j, np.diag([0.01, 0.01]), z=m.z, R=m.R, x_i=np.array([0, 0, 0.3]))
        assert next(by_target, None) is None

    run()
    fuzz_share('measurement validator', seen['accepted'], seen['total'], MIN_ACCEPTED)


def _is_spd(C):
    if not np.isfinite(C).all() or not np.allclose(C, C.T, rtol=1e-9, atol=1e-12):
        return False
    try:
        np.linalg.cholesky(C)
    except np.linalg.LinAlgError:
        return False
    return True


# --- the UTIAS parser ---------------------------------------------------------------

T0 = 1248444175


def _stamp(ms: int) -> str:
    return f'{T0 + ms // 1000}.{ms % 1000:03d}'


garbage_line = st.one_of(
    st.text(alphabet=string.printable, max_size=60),
    st.lists(
        st.one_of(
            st.floats(allow_nan=True, allow_infinity=True).map(repr),
            st.integers(-(10**12), 10**12).map(str),
            st.sampled_from(['', 'nan', '1e309', '-0', '1248444175.103']),
        ),
        max_size=6,
    ).map('\t'.join),
).map(lambda s: ('garbage', s))
odometry_line = st.tuples(st.integers(1, 60_000), finite, finite).map(
    lambda a: ('odometry', (a[0], a[1], a[2]), f'{_stamp(a[0])} {a[1]!r} {a[2]!r}')
)
measurement_line = st.tuples(
    st.integers(1, 60_000), st.sampled_from([14, 90]), st.floats(1e-3, 50.0), finite
).map(lambda a: ('measurement', a, f'{_stamp(a[0])}\t{a[1]} {a[2]!r} {a[3]!r}'))


def mostly(valid, garbage):
    """Three valid lines in four (hypothesis's one_of weighs branches, not strategies)."""
    return st.integers(0, 3).flatmap(lambda k: valid if k else garbage)


def write_dataset(root, odo_lines, meas_lines):
    (root / 'Barcodes.dat').write_text(HEADER + '1 5\n2 14\n6 90\n')
    (root / 'Landmark_Groundtruth.dat').write_text(HEADER + '6 1.0 2.0 0.001 0.001\n')
    for r in (1, 2):
        (root / f'Robot{r}_Odometry.dat').write_text(
            HEADER + f'{T0}.000 0.1 0.0\n' + '\n'.join(odo_lines) + '\n'
        )
        meas = meas_lines if r == 1 else []  # robot 1 sees robot 2 (barcode 14) and landmark 6
        (root / f'Robot{r}_Measurement.dat').write_text(HEADER + '\n'.join(meas) + '\n')
        (root / f'Robot{r}_Groundtruth.dat').write_text(
            HEADER + f'{T0}.000 0.0 0.0 0.0\n{T0 + 1}.000 0.1 0.0 0.0\n'
        )


def _value(text):
    """What a well-formed field holds (a Python float parses repr exactly)."""
    return float(text)


def test_utias_parser(tmp_path_factory, fuzz_share):
    seen = {'accepted': 0, 'total': 0}

    @SETTINGS
    @given(
        st.lists(mostly(odometry_line, garbage_line), max_size=8),
        st.lists(
            st.one_of(measurement_line, measurement_line, measurement_line, garbage_line),
            max_size=8,
        ),
        st.sampled_from([False, False, False, True]),  # strict: the first malformed line raises
    )
    @example([('odometry', (0, 0.5, -0.5), f'{T0}.000 0.5 -0.5')], [], False)  # equal stamps
    @example(
        [
            ('odometry', (2, 1.0, 0.0), f'{_stamp(2)} 1.0 0.0'),
            ('odometry', (1, 2.0, 0.0), f'{_stamp(1)} 2.0 0.0'),
        ],
        [],
        True,
    )  # out of order
    @example([], [('measurement', (5, 90, 1e-3, np.pi), f'{_stamp(5)} 90 0.001 {np.pi!r}')], True)
    def run(odo, meas, strict):
        root = tmp_path_factory.mktemp('ds')
        write_dataset(root, [x[-1] for x in odo], [x[-1] for x in meas])
        seen['total'] += len(odo) + len(meas)
        try:
            ds = load_dataset(root, strict=strict)
        except DmvSchedError:
            assert strict and any(x[0] == 'garbage' and x[1].strip() for x in odo + meas)
            return
        r1 = ds.robots[1]
        good_odo = [x[1] for x in odo if x[0] == 'odometry']
        good_meas = [x[1] for x in meas if x[0] == 'measurement']
        # kept exactly, sorted by time (stable), after the fixed first record
        want = sorted(((T0 * 1000 + ms) * 1_000_000, v, w) for ms, v, w in good_odo)
        want = sorted(want, key=lambda t: t[0])
        got = list(zip(r1.odom_t_ns[1:].tolist(), r1.odom_v[1:], r1.odom_w[1:], strict=True))
        assert len(got) >= len(want)
        kept_odo = [g for g in got if (g[0], g[1], g[2]) in set(want)]
        assert sorted(kept_odo) == sorted(want)
        assert np.all(np.diff(r1.odom_t_ns) >= 0)
        assert np.all(np.isfinite(r1.odom_v)) and np.all(np.isfinite(r1.odom_w))
        assert np.all(r1.meas_range > 0)
        subject = {14: 2, 90: 6}
        want_m = sorted(
            ((T0 * 1000 + ms) * 1_000_000, subject[bc], rg, br) for ms, bc, rg, br in good_meas
        )
        got_m = sorted(
            zip(r1.meas_t_ns.tolist(), r1.meas_subject.tolist(), r1.meas_range, r1.meas_bearing,
                strict=True)
        )  # fmt: skip
        assert all(m in got_m for m in want_m)
        seen['accepted'] += len(want) + len(want_m)

    run()
    fuzz_share('UTIAS parser (records)', seen['accepted'], seen['total'], MIN_ACCEPTED)
