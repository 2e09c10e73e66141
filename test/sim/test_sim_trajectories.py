"""TUM files of an engine run: what evo reads, and evo_ape's RMSE equals the project's."""

from __future__ import annotations

import numpy as np
import pytest
from evo_check import evo_ape_rmse

from dmv_sched.io.errors import DatasetError
from dmv_sched.io.tum import read_tum, write_tum
from dmv_sched.sim.engine import EngineConfig, run_team
from dmv_sched.sim.trajectories import estimate_file, ground_truth_file, write_team_tum


def test_tum_rows_are_exact_and_planar(tmp_path):
    t = np.array([1_248_444_175_000_000_001, 1_248_444_175_100_000_000], dtype=np.int64)
    yaw = np.array([0.5, -3.0])
    n = write_tum(tmp_path / 'a.tum', t, np.array([1.0, 2.0]), np.array([-1.0, 0.25]), yaw)
    assert n == 2
    lines = (tmp_path / 'a.tum').read_text().splitlines()
    assert lines[0] == '# timestamp tx ty tz qx qy qz qw'
    assert lines[1].split()[:5] == ['1248444175.000000001', '1.0', '-1.0', '0.0', '0.0']
    stamps, poses = read_tum(tmp_path / 'a.tum')
    assert stamps.tolist() == t.tolist()
    np.testing.assert_allclose(poses[:, 5], np.sin(yaw / 2))
    np.testing.assert_allclose(2 * np.arctan2(poses[:, 5], poses[:, 6]), yaw, atol=1e-15)
    with pytest.raises(DatasetError, match=r'pose 1 at 1248444175100000000 ns is not finite'):
        write_tum(tmp_path / 'b.tum', t, np.array([1.0, np.nan]), np.zeros(2), np.zeros(2))
    (tmp_path / 'c.tum').write_text('1.0 2.0 3.0\n')
    with pytest.raises(DatasetError, match=r'c.tum:1: a TUM line is'):
        read_tum(tmp_path / 'c.tum')


def test_evo_ape_on_an_engine_run_equals_rmse_position_per_robot(short_synth, tmp_path):
    cfg = EngineConfig(scheduler='sg', q=2, seed=0, landmarks_for=(1, 2))
    res = run_team(short_synth, cfg)
    rows = write_team_tum(tmp_path, res.tracks, short_synth.ground_truth_at)
    per = res.metrics['per_robot']
    assert sorted(rows) == list(short_synth.robot_ids)
    for rid, n in rows.items():
        assert n == per[str(rid)]['samples'] > 250  # 30 s at the 10 Hz grid
        ours = per[str(rid)]['rmse_position_m']
        theirs = evo_ape_rmse(
            ground_truth_file(tmp_path, rid), estimate_file(tmp_path, rid), tmp_path / f'{rid}.zip'
        )
        assert theirs == pytest.approx(ours, rel=0.01), (rid, theirs, ours)
        assert theirs == pytest.approx(ours, rel=1e-9)  # the very samples: equal to rounding


def test_an_engine_run_as_an_mcap_bag_that_render_reads(short_synth, tmp_path):
    from dmv_sched.evaluation.render import read_replay
    from dmv_sched.sim.trajectories import write_team_bag

    res = run_team(short_synth, EngineConfig(scheduler='sg', q=2, seed=0, landmarks_for=(1, 2)))
    counts = write_team_bag(tmp_path / 'run', short_synth, res)
    replay = read_replay(tmp_path / 'run')
    assert counts['/landmarks'] == 1 and len(replay.landmarks) == 15
    assert (
        len(replay.decisions)
        == len(res.decisions)
        == sum(v for k, v in counts.items() if k.endswith('/schedule'))
    )
    d = res.decisions[0]
    assert (d.stamp_ns, d.robot, d.chosen) in replay.decisions
    for rid, tr in res.tracks.items():
        stamps = np.unique(tr.stamp_ns)
        assert replay.poses[rid].shape == (len(stamps), 6)
        k = int(np.searchsorted(tr.stamp_ns, stamps[-1]))
        np.testing.assert_allclose(replay.poses[rid][-1, 1:3], tr.x[k, :2])
        np.testing.assert_allclose(replay.poses[rid][-1, 3:], tr.P[k, [0, 0, 1], [0, 1, 1]])
        assert len(replay.truth[rid]) > 0
