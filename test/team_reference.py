"""References for the team fault tests: the offline engine on the same bag and window.

A fault run's RMSE is judged against what the same window gives without the fault (the
clean run: the offline engine with the run's scheduler and settings, which the clean
ROS team reproduces to < 5%, test_ros_team.py) and without cooperation at all (the
``none`` scheduler: dead reckoning plus the landmark updates), not against a fixed 1 m
that dead reckoning alone meets on these windows.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from types import SimpleNamespace


def engine_summary(rep: dict, scheduler: str) -> dict:
    """The offline engine's summary on the bag of team report ``rep``, with ``scheduler``."""
    s = rep['settings']
    bag = Path(rep['bag'])
    key = (
        str(bag),
        bag.stat().st_mtime_ns if bag.exists() else 0,
        scheduler,
        s['q'],
        ','.join(str(r) for r in s['landmarks_for']),
        s['metadata_variant'],
        s['belief_form'],
        s['metadata_rate'],
    )
    return _engine_summary(key)


@functools.cache
def _engine_summary(key: tuple) -> dict:
    """One offline run per bag and settings in a session: the fault tests of one window
    (lossy 10 %, 30 %, delayed) share their clean and ``none`` references."""
    from dmv_sched.io.bag import read_bag
    from dmv_sched.ros.team.report import offline_reference

    bag, _, scheduler, q, landmarks_for, metadata_variant, belief_form, metadata_rate = key
    args = SimpleNamespace(
        scheduler=scheduler,
        q=q,
        landmarks_for=landmarks_for,
        metadata_variant=metadata_variant,
        belief_form=belief_form,
        metadata_rate=metadata_rate,
    )
    summary, _ = offline_reference(read_bag(bag), args)
    return summary


def pooled_rmse(summary: dict, robots) -> float:
    """Position RMSE pooled over ``robots`` (ids as str) from per-robot RMSE and samples."""
    per = summary['per_robot']
    n = sum(per[r]['samples'] for r in robots)
    return math.sqrt(sum(per[r]['samples'] * per[r]['rmse_position_m'] ** 2 for r in robots) / n)


def references(rep: dict, robots) -> tuple[float, float]:
    """(clean, none): the pooled RMSE of ``robots`` without the fault and without cooperation."""
    clean = pooled_rmse(engine_summary(rep, rep['settings']['scheduler']), robots)
    none = pooled_rmse(engine_summary(rep, 'none'), robots)
    return clean, none
