"""Each robot's estimate and ground truth as TUM files, sample for sample what the metrics use.

:func:`write_team_tum` writes, per robot N, ``robotN_estimate.tum`` and
``robotN_ground_truth.tum`` into a directory. The rows are the samples
:func:`dmv_sched.sim.metrics.team_metrics` scores: at each grid time the latest belief
(stamped s) and ground truth interpolated at s (linear, heading on the circle:
:meth:`dmv_sched.io.utias.RobotData.ground_truth_at`); samples without ground truth are
left out of both files, as the metrics leave them out.

Time association: both files carry the same stamps, row for row, so evo's association
(nearest stamp within ``--t_max_diff``, default 0.01 s) pairs every estimate with its own
ground-truth row at a time difference of 0; evo interpolates nothing. Consecutive grid
times that hold the same belief (no newer input in between) repeat that row in both
files, so evo weighs the samples as the metrics do. ``evo_ape tum GT EST`` (translation
part, no alignment) then gives the project's ``per_robot[N].rmse_position_m``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from dmv_sched.io.tum import write_tum
from dmv_sched.sim.metrics import GroundTruth, Track

__all__ = ['estimate_file', 'ground_truth_file', 'write_team_bag', 'write_team_tum']


def estimate_file(directory: str | Path, robot: int) -> Path:
    """``DIR/robotN_estimate.tum``."""
    return Path(directory) / f'robot{robot}_estimate.tum'


def ground_truth_file(directory: str | Path, robot: int) -> Path:
    """``DIR/robotN_ground_truth.tum``."""
    return Path(directory) / f'robot{robot}_ground_truth.tum'


def write_team_tum(
    directory: str | Path, tracks: Mapping[int, Track], ground_truth: GroundTruth
) -> dict[int, int]:
    """Write every robot's two TUM files into ``directory``; robot -> rows per file."""
    out = {}
    for rid, tr in sorted(tracks.items()):
        gx, gy, gyaw = ground_truth(rid, tr.stamp_ns)
        valid = np.isfinite(gx) & np.isfinite(gy) & np.isfinite(gyaw)
        t = tr.stamp_ns[valid]
        note = (
            f'dmv_sched robot {rid}: {{}} at the {int(valid.sum())} metric samples '
            '(grid of the estimate; ground truth interpolated at the belief stamps)'
        )
        write_tum(
            estimate_file(directory, rid),
            t,
            tr.x[valid, 0],
            tr.x[valid, 1],
            tr.x[valid, 2],
            comment=note.format('estimate'),
        )
        out[rid] = write_tum(
            ground_truth_file(directory, rid),
            t,
            gx[valid],
            gy[valid],
            gyaw[valid],
            comment=note.format('ground truth'),
        )
    return out


def write_team_bag(path: str | Path, dataset, result) -> dict[str, int]:
    """An engine run as an MCAP bag with the evaluator's layout (``dmv-sched render`` draws it).

    ``/robotN/pose`` (PoseWithCovarianceStamped at each distinct belief stamp of the metric
    grid), ``/robotN/ground_truth`` (the dataset's, within the run's span),
    ``/robotN/schedule`` (ScheduleDecision with the fields an engine decision has: candidates,
    chosen, prior and achieved trace) and ``/landmarks``. Returns messages per topic.
    """
    from dmv_sched.io.bag import WORLD_FRAME, _landmark_cloud
    from dmv_sched.io.record import BagRecorder

    rec = BagRecorder(path)
    t_lo = min(int(tr.stamp_ns[0]) for tr in result.tracks.values() if len(tr.stamp_ns))
    t_hi = max(int(tr.stamp_ns[-1]) for tr in result.tracks.values() if len(tr.stamp_ns))
    for rid, tr in sorted(result.tracks.items()):
        _, first = np.unique(tr.stamp_ns, return_index=True)
        rec.write_pose_covariances(
            f'/robot{rid}/pose', tr.stamp_ns[first], tr.x[first], tr.P[first], WORLD_FRAME
        )
        r = dataset.robots[rid]
        keep = (r.gt_t_ns >= t_lo) & (r.gt_t_ns <= t_hi)
        rows = zip(r.gt_t_ns[keep], r.gt_x[keep], r.gt_y[keep], r.gt_yaw[keep], strict=True)
        rec.write_poses(f'/robot{rid}/ground_truth', rows, WORLD_FRAME)
    for d in result.decisions:
        rec.write_decision(
            f'/robot{d.robot}/schedule',
            d.stamp_ns,
            d.robot,
            d.candidate_ids or [],
            d.chosen,
            d.prior_trace,
            d.achieved_trace,
            WORLD_FRAME,
        )
    if dataset.landmarks:
        cloud = _landmark_cloud(rec.store, dataset.landmarks, t_lo)
        rec.write_message('/landmarks', 'sensor_msgs/msg/PointCloud2', t_lo, cloud)
    return rec.close()
