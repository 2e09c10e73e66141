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

__all__ = ['estimate_file', 'ground_truth_file', 'write_team_tum']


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
