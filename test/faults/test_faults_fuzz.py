"""Property-based fuzzing: the UTIAS parser and the message validators raise only our errors."""

import math
import string

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dmv_sched.errors import DmvSchedError
from dmv_sched.io.utias import load_dataset
from dmv_sched.ros import convert
from dmv_sched_interfaces.msg import (
    Belief,
    RelativeMeasurement,
    RelativeMeasurementArray,
    TraceMetadata,
)

HEADER = '# UTIAS fuzz\n'
SETTINGS = settings(
    max_examples=150,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

line = st.one_of(
    st.text(alphabet=string.printable, max_size=60),
    st.lists(
        st.one_of(
            st.floats(allow_nan=True, allow_infinity=True).map(repr),
            st.integers(-(10**12), 10**12).map(str),
            st.sampled_from(['', 'nan', '1e309', '-0', '1248444175.103']),
        ),
        max_size=6,
    ).map('\t'.join),
)


def write_dataset(root, robot_lines, meas_lines):
    (root / 'Barcodes.dat').write_text(HEADER + '1 5\n2 14\n6 90\n')
    (root / 'Landmark_Groundtruth.dat').write_text(HEADER + '6 1.0 2.0 0.001 0.001\n')
    for r in (1, 2):
        (root / f'Robot{r}_Odometry.dat').write_text(
            HEADER + '1248444175.103 0.1 0.0\n' + '\n'.join(robot_lines) + '\n'
        )
        (root / f'Robot{r}_Measurement.dat').write_text(
            HEADER + '1248444175.200 14 2.0 0.1\n' + '\n'.join(meas_lines) + '\n'
        )
        (root / f'Robot{r}_Groundtruth.dat').write_text(
            HEADER + '1248444175.103 0.0 0.0 0.0\n1248444176.103 0.1 0.0 0.0\n'
        )


@SETTINGS
@given(st.lists(line, max_size=8), st.lists(line, max_size=8), st.booleans())
def test_utias_parser_raises_only_dataset_errors(tmp_path_factory, odo, meas, strict):
    root = tmp_path_factory.mktemp('ds')
    write_dataset(root, odo, meas)
    try:
        ds = load_dataset(root, strict=strict)
    except DmvSchedError:
        return
    for r in ds.robots.values():
        assert np.all(np.diff(r.odom_t_ns) >= 0)
        assert np.all(np.isfinite(r.odom_v)) and np.all(np.isfinite(r.odom_w))
        assert np.all(r.meas_range > 0)


floats = st.floats(allow_nan=True, allow_infinity=True, width=64)


@SETTINGS
@given(
    st.integers(0, 70000),
    floats,
    st.sampled_from(['trace', 'position_cov', '', 'x' * 300]),
    st.lists(floats, max_size=5),
    st.integers(0, 2**31 - 1),
)
def test_metadata_validator(agent_id, trace, variant, pc, sec):
    m = TraceMetadata()
    m.agent_id, m.trace, m.variant, m.position_cov = agent_id, trace, variant, pc
    m.header.stamp.sec = sec
    for mine in ('trace', 'position_cov'):
        try:
            md = convert.metadata_from_msg(m, (1, 2, 3), 1, mine)
        except convert.Rejected:
            continue
        assert md.agent_id in (2, 3) and math.isfinite(md.trace) and md.trace > 0


@SETTINGS
@given(
    st.integers(0, 9),
    st.integers(0, 2),
    st.lists(floats, max_size=10),
    st.lists(floats, max_size=10),
    st.integers(0, 2**31 - 1),
)
def test_belief_validator(agent_id, form, state, cov, sec):
    b = Belief()
    b.agent_id, b.form, b.state, b.covariance = agent_id, form, state, cov
    b.stamp.sec = sec
    for mine in ('full', 'compact'):
        try:
            got = convert.belief_from_msg(b, 3, sec * 1_000_000_000, mine)
        except (convert.Rejected, DmvSchedError):
            continue
        assert np.all(np.isfinite(got.x))
        assert np.linalg.eigvalsh(got.P).min() > 0


@SETTINGS
@given(
    st.integers(0, 9),
    st.lists(
        st.tuples(
            st.integers(0, 40),
            st.integers(0, 9),
            floats,
            floats,
            st.lists(floats, min_size=4, max_size=4),
        ),
        max_size=6,
    ),
)
def test_measurement_validator(observer, elements):
    arr = RelativeMeasurementArray()
    arr.observer_id = observer
    for target, obs, rng_, brg, cov in elements:
        m = RelativeMeasurement()
        m.target_id, m.observer_id, m.range, m.bearing, m.covariance = target, obs, rng_, brg, cov
        arr.measurements.append(m)
    for use_cov in (False, True):
        try:
            _, meas, _bad = convert.measurements_from_msg(
                arr, 1, lambda _t: np.diag([0.02, 0.01]), use_cov
            )
        except convert.Rejected:
            continue
        for m in meas:
            assert m.z[0] > 0 and math.isfinite(m.z[1]) and -math.pi <= m.z[1] <= math.pi
            assert np.linalg.eigvalsh(m.R).min() > 0
