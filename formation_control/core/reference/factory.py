"""The reference x_d(t) a scenario's ``trajectory`` section describes: a closed curve
(:mod:`formation_control.core.reference.trajectory`) or a plan through goals
(:mod:`formation_control.core.reference.goals`)."""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from formation_control.core.config.errors import ParameterError
from formation_control.core.config.scenario import TrajectoryParams
from formation_control.core.reference.goals import GoalPath
from formation_control.core.reference.path import Trajectory
from formation_control.core.reference.trajectory import Ellipse, Lemniscate, WaypointSpline


def make_trajectory(params: TrajectoryParams) -> Trajectory:
    """The trajectory object a :class:`TrajectoryParams` describes (``external`` has none:
    :class:`ParameterError`, the one line a tool that needs x_d prints)."""
    if params.external:
        raise ParameterError('trajectory.type', params.type, 'has no reference x_d: the leader '
                             'is a robot (run leader_relay); a simulation needs one of '
                             'ellipse, circle, lemniscate, waypoints')
    if params.type == 'goals':
        return _goal_path(params)
    cx, cy = (float(v) for v in params.center)
    if params.type == 'ellipse':
        return Ellipse(cx, cy, float(params.semi_axes[0]), float(params.semi_axes[1]),
                       float(params.period))
    if params.type == 'circle':
        return Ellipse(cx, cy, float(params.radius), float(params.radius), float(params.period))
    if params.type == 'lemniscate':
        return Lemniscate(cx, cy, float(params.semi_axes[0]), float(params.semi_axes[1]),
                          float(params.period))
    return WaypointSpline(np.asarray(params.waypoints, dtype=float), params.speed)


@lru_cache(maxsize=8)
def _goal_path(params: TrajectoryParams) -> Trajectory:
    """The reference planned through ``params.goals`` (formation_control.core.reference.goals),
    planned once per distinct params (a scenario is checked, simulated and driven from it)."""
    if params.plan is None:
        raise ParameterError('trajectory.type', params.type, 'a goal list needs the scenario '
                             'to plan within (read the config with the parser)')
    return GoalPath(params.start, params.goals, params.speed, params.plan)
