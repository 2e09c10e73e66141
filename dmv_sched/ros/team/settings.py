"""The team runner's settings: ``dmv-sched team``'s options as one team-settings object.

It owns :func:`team_settings` (the options -> :class:`~dmv_sched.sim.settings.EngineConfig`,
built once per run) and :func:`runner_agent_parameters` (the node parameters the runner
sets on each agent, rendered from those settings by
:func:`dmv_sched.ros.params.agent_parameters`). The agents over DDS and the offline
``--compare`` run therefore read the same object; nothing here is copied by hand. It
starts nothing and imports nothing of rclpy.
"""

from __future__ import annotations

from typing import Any

from dmv_sched.ros.params import agent_parameters
from dmv_sched.ros.team import replay_reorder_window
from dmv_sched.sim.settings import EngineConfig

#: The agent parameters ``dmv-sched team``'s options decide; the params file gives the rest.
RUNNER_SET = (
    'robot_id',
    'team',
    'scheduler',
    'max_measurements',
    'use_landmarks',
    'metadata_variant',
    'belief_form',
    'metadata_rate',
    'random_seed',
)


def landmarks_for(args) -> tuple[int, ...]:
    """The ``--landmarks-for`` robots."""
    return tuple(int(v) for v in args.landmarks_for.split(',') if v.strip())


def team_settings(args) -> EngineConfig:
    """The team settings of ``dmv-sched team``'s ``args`` (the engine's form, no oracle)."""
    return EngineConfig(
        scheduler=args.scheduler,
        q=args.q,
        seed=0,
        landmarks_for=landmarks_for(args),
        metadata_variant=args.metadata_variant,
        belief_form=args.belief_form,
        metadata_period_ns=int(1e9 / args.metadata_rate) if args.metadata_rate > 0 else 0,
        oracle=False,
    )


def runner_agent_parameters(
    settings: EngineConfig, args, robot: int, team: tuple[int, ...], t_start: int
) -> dict[str, Any]:
    """The parameters the runner sets on agent ``robot`` (the params file gives the rest).

    :data:`RUNNER_SET` of the settings, plus the run's own: the engine's start
    and the GetBelief timing, the reorder window scaled with the rate
    (:func:`~dmv_sched.ros.team.replay_reorder_window`). No TF: a replay has no robot
    frames, and each agent would take every teammate's /tf (at 5x about 200 deliveries
    per second each) for nothing.
    No sim time either: an agent keeps time by its inputs' stamps (its timers run on the
    steady clock), so ``use_sim_time`` only moved its /diagnostics stamps to bag time, for
    the price of the player's 100 Hz /clock in every agent (a third of the messages it took
    at 1x); /diagnostics is stamped with wall time.
    """
    rendered = agent_parameters(settings, robot, team)
    out: dict[str, Any] = {}
    out.update({k: rendered[k] for k in RUNNER_SET})
    out.update(
        {
            'belief_timeout': args.belief_timeout,
            'belief_wait': args.belief_wait,
            'metadata_wait': args.metadata_wait,
            'reorder_window': replay_reorder_window(args.rate),
            'start_time_ns': t_start,
            'executor': args.executor,
            'publish_tf': False,
            # a replay is meant to be watched: path and markers on (off on robots)
            'publish_markers': True,
        }
    )
    return out
