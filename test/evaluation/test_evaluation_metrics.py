"""The figures of dmv_sched.sim.metrics: TrackRecorder sampling, NEES/RMSE of known cases.

Here, not in test/sim, so the fast suite of issue 18 (test/core, test/evaluation, test/learning)
runs them: every figure the evaluation reports comes from this module.
"""

from __future__ import annotations

import numpy as np
import pytest

from dmv_sched.sim.metrics import NEES_BAND, TrackRecorder, robot_errors, team_metrics


def _x(v):
    return np.array([v, 0.0, 0.0])


def test_recorder_takes_latest_belief_at_or_before_each_grid_time():
    rec = TrackRecorder(0, 10)
    P = np.eye(3)
    rec.add(0, _x(0), P)
    rec.add(5, _x(1), P)
    rec.add(10, _x(2), P)  # exactly on the grid: belongs to g = 10
    rec.add(3, _x(99), P)  # earlier than the previous: ignored
    rec.add(25, _x(3), P)
    tr = rec.finish(40)
    np.testing.assert_array_equal(tr.grid_ns, [0, 10, 20, 30, 40])
    np.testing.assert_array_equal(tr.stamp_ns, [0, 10, 10, 25, 25])
    np.testing.assert_array_equal(tr.x[:, 0], [0, 2, 2, 3, 3])


def test_recorder_rejects_bad_period():
    with pytest.raises(ValueError, match='period_ns must be > 0'):
        TrackRecorder(0, 0)


def test_nees_and_rmse_of_a_known_case():
    rec = TrackRecorder(0, 10)
    P = np.diag([0.25, 1.0, 0.01])
    rec.add(0, np.array([0.0, 0.0, 0.1]), P)
    tr = rec.finish(20)

    def gt(rid, t):
        n = len(t)
        return np.full(n, 1.0), np.zeros(n), np.full(n, 0.2)

    e = robot_errors(tr, gt(1, tr.stamp_ns))
    # e = (1, 0, 0.1): 1 / 0.25 + 0.01 / 0.01 = 5
    np.testing.assert_allclose(e['nees'], 5.0)
    np.testing.assert_allclose(e['pos_err'], 1.0)
    m = team_metrics({1: tr}, gt)
    assert m['rmse_position_m'] == pytest.approx(1.0)
    assert m['rmse_heading_rad'] == pytest.approx(0.1)
    assert m['nees_mean'] == pytest.approx(5.0)
    assert m['nees_in_band'] == 1.0
    assert NEES_BAND[0] == pytest.approx(0.2158, abs=1e-4)
    assert NEES_BAND[1] == pytest.approx(9.3484, abs=1e-4)


def test_nees_is_chi2_3_for_consistent_samples():
    rng = np.random.default_rng(5)
    n = 4000
    L = np.array([[0.3, 0, 0], [0.1, 0.2, 0], [0.0, 0.05, 0.1]])
    P = L @ L.T
    err = rng.standard_normal((n, 3)) @ L.T
    rec = TrackRecorder(0, 1)
    for k in range(n):
        rec.add(k, np.zeros(3), P)
    tr = rec.finish(n - 1)
    e = robot_errors(tr, (err[:, 0], err[:, 1], err[:, 2]))
    assert np.mean(e['nees']) == pytest.approx(3.0, abs=0.15)
    lo, hi = NEES_BAND
    assert np.mean((e['nees'] >= lo) & (e['nees'] <= hi)) == pytest.approx(0.95, abs=0.015)


def _track(grid, stamps, xs, Ps):
    from dmv_sched.sim.metrics import Track

    return Track(
        np.array(grid, dtype=np.int64),
        np.array(stamps, dtype=np.int64),
        np.array(xs, dtype=float),
        np.array(Ps, dtype=float),
    )


def test_team_metrics_of_two_robots_by_hand():
    """Every figure of team_metrics on a case small enough to compute by hand.

    Robot 1 on grid 0, 10, 20 (ground truth absent at stamp 20); robot 2 on grid 10, 20,
    30 with its heading across the +-pi seam. Errors e = truth - estimate.
    """
    D = np.diag
    t1 = _track(
        [0, 10, 20],
        [0, 10, 20],
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [5.0, 5.0, 0.0]],
        [D([1.0, 1.0, 1.0]), D([0.25, 4.0, 1.0]), D([1.0, 1.0, 1.0])],
    )
    t2 = _track(
        [10, 20, 30],
        [5, 15, 30],
        [[0.0, 0.0, -np.pi + 0.05], [0.0, 3.0, 0.0], [0.0, 0.0, 0.0]],
        [D([1.0, 1.0, 0.01]), D([1.0, 9.0, 1.0]), D([4.0, 1.0, 1.0])],
    )

    def gt(rid, t):
        t = np.asarray(t)
        if rid == 1:  # truth (2, 0, 0.1) at 0 and 10; absent (NaN) at 20
            x = np.where(t < 20, 2.0, np.nan)
            return x, np.zeros(len(t)), np.full(len(t), 0.1)
        # robot 2: truth at the origin, heading pi - 0.05 (0.1 from the estimate, wrapped)
        return np.zeros(len(t)), np.zeros(len(t)), np.where(t == 5, np.pi - 0.05, 0.0)

    m = team_metrics({2: t2, 1: t1}, gt)
    # robot 1: e = (2, 0, 0.1), (1, 0, 0.1); NEES 4 + 0.01 and 1 / 0.25 + 0.01
    r1 = m['per_robot']['1']
    assert r1['samples'] == 2
    assert r1['rmse_position_m'] == pytest.approx(np.sqrt((4 + 1) / 2), rel=1e-12)
    assert r1['rmse_heading_rad'] == pytest.approx(0.1, rel=1e-12)
    assert r1['nees_mean'] == pytest.approx((4.01 + 4.01) / 2, rel=1e-12)
    # robot 2: e = (0, 0, -0.1) wrapped, (0, -3, 0), (0, 0, 0); NEES 1, 1, 0
    r2 = m['per_robot']['2']
    assert r2['samples'] == 3
    assert r2['rmse_position_m'] == pytest.approx(np.sqrt(9 / 3), rel=1e-12)
    assert r2['rmse_heading_rad'] == pytest.approx(np.sqrt(0.01 / 3), rel=1e-9)
    assert r2['nees_mean'] == pytest.approx(2 / 3, rel=1e-9)
    lo, hi = NEES_BAND
    assert r2['nees_in_band'] == pytest.approx(2 / 3)  # NEES 0 is below the band
    # team: pooled over the five valid samples
    assert m['rmse_position_m'] == pytest.approx(np.sqrt((4 + 1 + 0 + 9 + 0) / 5), rel=1e-12)
    assert m['rmse_heading_rad'] == pytest.approx(np.sqrt((0.01 * 3) / 5), rel=1e-9)
    assert m['nees_mean'] == pytest.approx((4.01 + 4.01 + 1 + 1 + 0) / 5, rel=1e-9)
    assert m['nees_in_band'] == pytest.approx(4 / 5)
    # series on the union grid 0, 10, 20, 30 (seconds from the first)
    s = m['series']
    np.testing.assert_allclose(s['t_s'], [0.0, 1e-8, 2e-8, 3e-8])
    team = s['team_rmse_m']
    np.testing.assert_allclose(team[:2], [2.0, np.sqrt((1 + 0) / 2)], rtol=1e-12)
    assert team[2] == pytest.approx(3.0) and team[3] == pytest.approx(0.0)  # robot 1 invalid
    np.testing.assert_allclose(s['robots']['1']['pos_err'][:2], [2.0, 1.0])
    assert np.isnan(s['robots']['1']['pos_err'][2]) and np.isnan(s['robots']['1']['pos_err'][3])
    assert np.isnan(s['robots']['2']['pos_err'][0])
    np.testing.assert_allclose(s['robots']['2']['trace'][1:], [2.01, 11.0, 6.0])
    np.testing.assert_allclose(s['robots']['1']['nees'][:2], [4.01, 4.01])
    assert np.isnan(s['robots']['1']['nees'][2])


def test_nees_band_edges_are_inside_and_an_empty_track_has_no_figures():
    lo, hi = NEES_BAND
    t = _track([0, 1, 2, 3], [0, 1, 2, 3], np.zeros((4, 3)), [np.eye(3)] * 4)
    a, b = np.sqrt(lo), np.sqrt(hi - 9.0)  # NEES = a^2 = lo and 3^2 + b^2 = hi, exactly
    truth = (np.array([a, 3.0, 3.0, a * (1 - 1e-9)]), np.array([0, b, b * (1 + 1e-9), 0]))

    def gt(rid, stamps):
        n = len(stamps)
        return truth[0][:n], truth[1][:n], np.zeros(n)

    e = robot_errors(t, gt(1, t.stamp_ns))
    assert e['nees'][0] == lo and e['nees'][1] == hi  # the edges themselves
    assert e['nees'][2] > hi and e['nees'][3] < lo
    m = team_metrics({1: t}, gt)
    assert m['nees_in_band'] == 0.5  # the two band edges count as inside
    empty = team_metrics({1: _track([], [], np.zeros((0, 3)), np.zeros((0, 3, 3)))}, gt)
    assert empty['rmse_position_m'] is None and empty['per_robot']['1']['samples'] == 0
    none = team_metrics({}, gt)  # no robot at all: no figure (not 0 m), no series
    assert none['rmse_position_m'] is None and none['nees_mean'] is None
    assert none['per_robot'] == {} and none['series'] == {}


def test_recorder_skips_grid_times_before_the_first_belief_and_ends_inclusive():
    rec = TrackRecorder(0, 10)
    P = np.eye(3)
    rec.add(25, _x(1), P)  # grid 0, 10, 20 come before any belief: not emitted
    rec.add(30, _x(2), P)
    rec.add(31, _x(3), P)
    tr = rec.finish(50)
    np.testing.assert_array_equal(tr.grid_ns, [30, 40, 50])
    np.testing.assert_array_equal(tr.stamp_ns, [30, 31, 31])
    np.testing.assert_array_equal(tr.x[:, 0], [2, 3, 3])
    assert TrackRecorder(0, 10).finish(100).grid_ns.shape == (0,)


def test_position_error_is_euclidean_and_a_sample_missing_any_truth_is_invalid():
    """e = (3, 4) gives 5 m (not 7, not 4); a NaN in x, y or yaw of the truth drops the sample."""
    t = _track([0, 10, 20], [0, 10, 20], np.zeros((3, 3)), [np.diag([1.0, 4.0, 1.0])] * 3)

    def gt(rid, stamps):
        # sample 0 valid; sample 1 has no heading truth; sample 2 no y
        return np.array([3.0, 1.0, 1.0]), np.array([4.0, 1.0, np.nan]), np.array([0.0, np.nan, 0.0])

    e = robot_errors(t, gt(1, t.stamp_ns))
    assert e['pos_err'][0] == 5.0
    np.testing.assert_array_equal(e['valid'], [True, False, False])
    assert e['nees'][0] == pytest.approx(9.0 + 16.0 / 4.0, rel=1e-12)
    assert np.isnan(e['nees'][1:]).all()
    m = team_metrics({1: t}, gt)
    assert m['per_robot']['1']['samples'] == 1
    assert m['rmse_position_m'] == 5.0 and m['rmse_heading_rad'] == 0.0
    assert m['nees_mean'] == pytest.approx(13.0, rel=1e-12) and m['nees_in_band'] == 0.0


def test_live_score_in_chunks_equals_team_metrics_over_the_same_samples():
    """The evaluator's live line (LiveScore, fed as the stream goes) = the full report's figures."""
    from dmv_sched.io.utias import RobotData
    from dmv_sched.sim.metrics import LiveScore

    rng = np.random.default_rng(7)
    period, t_end = 100, 30_000
    recorders = {r: TrackRecorder(0, period) for r in (1, 2)}
    gt_rows: dict[int, list] = {1: [], 2: []}
    live = LiveScore()
    gt_t = np.arange(0, t_end, 13)  # ground truth faster than the beliefs, not on their grid
    belief_t = np.sort(rng.choice(np.arange(1, t_end), 600, replace=False))
    truth = {
        r: (
            np.cumsum(rng.normal(0, 0.05, gt_t.size)),
            rng.normal(0, 1, gt_t.size),
            rng.uniform(-3.1, 3.1, gt_t.size),
        )
        for r in (1, 2)
    }
    gi = bi = 0
    for step, t_now in enumerate(range(0, t_end + 1000, 250)):
        while gi < gt_t.size and gt_t[gi] <= t_now:
            for r in (1, 2):
                x, y, yaw = truth[r]
                gt_rows[r].append((int(gt_t[gi]), float(x[gi]), float(y[gi]), float(yaw[gi])))
            gi += 1
        while bi < belief_t.size and belief_t[bi] <= t_now + 120:  # beliefs ahead of the truth
            for r in (1, 2):
                P = np.diag(rng.uniform(0.01, 0.5, 3))
                recorders[r].add(int(belief_t[bi]), rng.normal(0, 1, 3), P)
            bi += 1
        if step % 3 == 0:
            live.update(recorders, gt_rows)
    live.update(recorders, gt_rows)
    # the report over exactly the samples scored: those emitted, all covered by ground truth now
    tracks = {r: rec.emitted() for r, rec in recorders.items()}

    def ground_truth(r, t_ns):
        rows = sorted(gt_rows[r])
        a = np.array(rows, dtype=float)
        f, z = np.zeros(0), np.zeros(0, dtype=np.int64)
        t = np.array([v[0] for v in rows], np.int64)
        return RobotData(r, z, f, f, z, z, f, f, t, a[:, 1], a[:, 2], a[:, 3]).ground_truth_at(t_ns)

    full = team_metrics(tracks, ground_truth)
    assert live.samples == sum(v['samples'] for v in full['per_robot'].values()) > 400
    assert live.rmse_position_m == pytest.approx(full['rmse_position_m'], rel=1e-12)
    assert live.nees_in_band == pytest.approx(full['nees_in_band'], rel=1e-12)
