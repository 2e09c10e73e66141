"""From the agent's declared parameter values to its typed settings, built once at start-up.

Owns the mapping of the ``agent`` node's parameters (:data:`~dmv_sched.ros.params.AGENT_PARAMS`,
already validated one by one) to what the node runs with: the robot id (from the
parameter or the ``/robotN`` namespace), the rules across parameters (robot in team,
resend and wait shorter than the timeout), the protocol's
:class:`~dmv_sched.protocol.runtime.RuntimeSettings` and the core's
:class:`~dmv_sched.core.agent.AgentConfig` (units converted once, by
:class:`~dmv_sched.ros.params.AgentParams`; the core configuration through
:func:`~dmv_sched.sim.settings.agent_config`, as in the offline engine), and the scheduler.
It must not import rclpy nor declare parameters: the node reads the values and hands
them over, so every rule here runs in a unit test.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from dmv_sched.core.agent import AgentConfig, BeliefForm, MetadataVariant
from dmv_sched.core.scheduling import Scheduler
from dmv_sched.errors import DmvSchedError
from dmv_sched.protocol.runtime import RuntimeSettings
from dmv_sched.ros.params import AgentParams, ParameterError, robot_id_from_namespace
from dmv_sched.sim.settings import EngineConfig, robot_scheduler

__all__ = ['AgentSettings', 'agent_scheduler', 'agent_settings', 'robot_id_from_namespace']


@dataclass(frozen=True)
class AgentSettings:
    """Everything the agent node runs with.

    Attributes:
        runtime: the protocol settings (robot id, team, form, variant, windows, policy).
        core: the estimator's configuration (landmarks come later, from /landmarks).
        R_robot, R_landmark: 2x2 measurement noise of teammate / landmark sightings
            [m^2, rad^2] (unless a message carries its own).
        frame_id: world frame of the outputs (map_frame); use_message_covariance: as
            the parameter.
        odom_frame, base_frame: the robot's frames (frame_prefix applied).
        namespaces: robot id -> absolute namespace (this robot and its teammates).
        publish_tf, use_odometry_covariance: as the parameters.
    """

    runtime: RuntimeSettings
    core: AgentConfig
    R_robot: np.ndarray
    R_landmark: np.ndarray
    frame_id: str
    use_message_covariance: bool
    params: AgentParams | None = None
    odom_frame: str = 'odom'
    base_frame: str = 'base_link'
    namespaces: Mapping[int, str] = dataclasses.field(default_factory=dict)
    publish_tf: bool = True
    use_odometry_covariance: bool = False

    @property
    def teammates(self) -> tuple[int, ...]:
        """The team without this robot."""
        return tuple(j for j in self.runtime.team if j != self.runtime.robot_id)


def agent_settings(p: Mapping[str, Any], namespace: str, node: str) -> AgentSettings:
    """The settings of parameter values ``p`` for a node in ``namespace`` (named ``node``).

    The values are validated and converted once by
    :meth:`~dmv_sched.ros.params.AgentParams.from_values` (the rules across parameters,
    the team settings with the engine's defaults); the core configuration is
    :func:`~dmv_sched.sim.settings.agent_config` of those settings, the function the
    offline engine uses.
    """
    params = AgentParams.from_values(p, namespace, node=node)
    v = params.values
    runtime = RuntimeSettings(
        robot_id=params.robot_id,
        team=params.team,
        form=BeliefForm(params.settings.belief_form),
        variant=MetadataVariant(params.settings.metadata_variant),
        reorder_ns=params.reorder_ns,
        jump_ns=params.time_jump_ns,
        idle_flush_s=float(v['idle_flush']),
        max_future_ns=params.max_future_ns,
        metadata_wait_s=float(v['metadata_wait']),
        startup_wait_s=float(v['startup_wait']),
        belief_wait_s=float(v['belief_wait']),
        belief_resend_s=float(v['belief_resend']),
        belief_timeout_s=float(v['belief_timeout']),
        start_time_ns=params.start_time_ns,
        pose_period_ns=params.pose_period_ns,
        init_from_ground_truth=bool(v['init_from_ground_truth']),
        initial_pose=tuple(float(x) for x in v['initial_pose']),
        initial_covariance=tuple(float(x) for x in v['initial_covariance']),
        init_from_parameter=bool(v['init_from_parameter']),
        window_s=float(v['diagnostics_window']),
        odom_timeout_s=float(v['odom_timeout']),
        metadata_timeout_s=float(v['metadata_timeout']),
        odometry_topic=f'{params.namespaces[params.robot_id]}/odom(_input)',
        teammate_names={j: ns for j, ns in params.namespaces.items() if j != params.robot_id},
    )
    return AgentSettings(
        runtime=runtime,
        core=params.agent_config(),
        R_robot=params.R_robot,
        R_landmark=params.R_landmark,
        frame_id=params.map_frame,
        use_message_covariance=bool(v['use_message_covariance']),
        params=params,
        odom_frame=params.odom_frame,
        base_frame=params.base_frame,
        namespaces=dict(params.namespaces),
        publish_tf=bool(v['publish_tf']),
        use_odometry_covariance=bool(v['use_odometry_covariance']),
    )


def agent_scheduler(p: Mapping[str, Any], robot_id: int | None = None) -> Scheduler:
    """The scheduler the parameters name, as the engine builds it for robot ``robot_id``.

    :func:`~dmv_sched.sim.settings.robot_scheduler` of the team settings (seed
    random_seed * 1000 + robot id, also when the id comes from the namespace).
    """
    name = p['scheduler']
    rid = int(robot_id or p['robot_id'] or 0)
    try:
        sched = robot_scheduler(
            dataclasses.replace(EngineConfig(), **_scheduler_fields(p)),
            rid,
        )
    except DmvSchedError as err:
        raise ParameterError(f'scheduler {name!r}: {err}') from err
    if sched.metadata is not None and sched.metadata != p['metadata_variant']:
        raise ParameterError(
            f'scheduler {name!r} reads {sched.metadata!r} metadata but metadata_variant is '
            f'{p["metadata_variant"]!r}; set -p metadata_variant:={sched.metadata}'
        )
    return sched


def _scheduler_fields(p: Mapping[str, Any]) -> dict[str, Any]:
    return {
        'scheduler': p['scheduler'],
        'seed': int(p['random_seed']),
        'model_path': p['model_path'] or None,
        'metadata_variant': p['metadata_variant'],
    }
