"""The one parser of scenario parameters: a ROS 2 params file (``/**: ros__parameters:``) or the
flat dotted parameters a node holds, into a :class:`Scenario`.

:data:`SCHEMA` lists every scenario parameter with its type, unit, range and default; the nodes
declare exactly these (with descriptors), and :func:`scenario_from_parameters` validates them.
"""
from __future__ import annotations

import math
from pathlib import Path
from dataclasses import replace
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple, Union


from formation_control.core.config.errors import ParameterError
from formation_control.core.config.names import check_follower_name
from formation_control.core.control.slots import circular_slots, offset_slots, slot_goal
from formation_control.core.config.scenario import (ControllerParams, FeasibilityParams,
                                                    FormationParams, DEFAULT_LEADER_HEADING,
                                                    EXTERNAL_DURATION, PlanLimits,
                                                    RATE_LIMIT_CHOICES, RobotParams, SafetyParams,
                                                    Scenario, TrajectoryParams, poses_from_flat,
                                                    safety_params)
from formation_control.core.reference.feasibility import lap_samples_problem
from formation_control.core.reference.factory import make_trajectory
from formation_control.core.config.params_file import (MAX_CONFIG_BYTES, MAX_DEPTH, as_rcl_reads,
                                                       check_ros_value, flatten, read_params_file,
                                                       read_params_text, ros_params_document)
from formation_control.core.config.scenario_keys import (GOALS_SETTLE, MAX_COORDINATE, MAX_STEPS,
                                                         MAX_WAYPOINTS, MIN_SAMPLES_PER_PERIOD,
                                                         ROS_OPTIONS, SCHEMA, SCHEMA_BY_NAME,
                                                         SECTIONS, known_option, node_option_names,
                                                         parameter, unknown_key_error)

#: The config package's one validator, with the schema and params-file I/O it builds on.
__all__ = ['GOALS_SETTLE', 'MAX_CONFIG_BYTES', 'MAX_COORDINATE', 'MAX_DEPTH', 'MAX_STEPS',
           'MAX_WAYPOINTS', 'MIN_SAMPLES_PER_PERIOD', 'ROS_OPTIONS', 'SCHEMA', 'SCHEMA_BY_NAME',
           'SECTIONS', 'as_rcl_reads', 'check_ros_value', 'flatten', 'known_option',
           'load_scenario', 'node_option_names', 'parameter', 'rate_limit_value',
           'read_params_file', 'read_params_text', 'ros_params_document',
           'scenario_from_parameters', 'unknown_key_error']


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, value, 'must be a number')
    try:
        out = float(value)
    except OverflowError:
        raise ParameterError(name, value, 'must be finite (an integer beyond a double)') from None
    if not math.isfinite(out):
        raise ParameterError(name, value, 'must be finite')
    spec = SCHEMA_BY_NAME.get(name)
    if spec is not None and spec.minimum is not None and out < spec.minimum:
        raise ParameterError(name, value, f'must be >= {spec.minimum:g} ({spec.description})')
    if spec is not None and spec.maximum is not None and out > spec.maximum:
        raise ParameterError(name, value, f'must be <= {spec.maximum:g} ({spec.description})')
    return out


def _numbers(name: str, value: Any, length: Optional[int] = None) -> Tuple[float, ...]:
    """A list of finite numbers (integers accepted), each within +-MAX_COORDINATE."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ParameterError(name, value, 'must be a list of numbers')
    out = tuple(_number(name, v) for v in value)
    if length is not None and len(out) != length:
        raise ParameterError(name, list(value), f'must have {length} numbers')
    for v in out:
        if abs(v) > MAX_COORDINATE:
            raise ParameterError(name, list(value), f'every value must lie within '
                                 f'+-{MAX_COORDINATE:g}')
    return out


def rate_limit_value(value: Any, name: str = 'controller.theta_d_rate_limit') -> str:
    """``auto`` | ``on`` | ``off`` from a config or option value: YAML's booleans (``on``
    unquoted is true in YAML 1.1, as ROS reads it) are on and off."""
    if value is True:
        return 'on'
    if value is False:
        return 'off'
    if isinstance(value, str) and value.strip().lower() in RATE_LIMIT_CHOICES:
        return value.strip().lower()
    raise ParameterError(name, value, f'must be one of {", ".join(RATE_LIMIT_CHOICES)} '
                         '(or true / false)')


def _get(params: Mapping[str, Any], name: str, required: bool = False) -> Any:
    value = params.get(name)
    if value is None:
        value = SCHEMA_BY_NAME[name].default
    if value is None and required:
        raise ParameterError(name, None, f'is required ({SCHEMA_BY_NAME[name].description})')
    return value


def scenario_from_parameters(params: Mapping[str, Any]) -> Scenario:
    """Validate flat dotted parameters (None = not set) into a :class:`Scenario`.

    Keys outside the scenario sections (node options) are ignored; an unknown key inside a
    section is refused, so a typo never passes silently.
    """
    for name, value in params.items():
        section = name.split('.', 1)[0]
        if section in SECTIONS and name not in SCHEMA_BY_NAME and value is not None:
            known = ', '.join(s.name for s in SCHEMA if s.name.startswith(section + '.'))
            raise ParameterError(name, value, f'is not a known parameter of section {section!r} '
                                 f'(known: {known})')

    def num(name: str, required: bool = False) -> Optional[float]:
        value = _get(params, name, required)
        return None if value is None else _number(name, value)

    robot = RobotParams(num('robot.wheel_radius', True) or 0.0,
                        num('robot.wheel_base', True) or 0.0,
                        num('robot.max_wheel_speed', True) or 0.0,
                        num('robot.max_linear_speed'), num('robot.max_angular_speed'))
    gains = [num(f'controller.{key}', True) or 0.0 for key in
             ('eta_v', 'eta_omega', 'sample_time', 'epsilon', 'omega_margin')]
    controller = ControllerParams(gains[0], gains[1], gains[2], gains[3], gains[4],
                                  rate_limit_value(_get(params,
                                                        'controller.theta_d_rate_limit')))
    trajectory = _trajectory(params)
    leader = _leader_pose(params)
    formation = _formation(params)
    feasibility = FeasibilityParams(num('feasibility.delta_theta') or 0.99,
                                    num('feasibility.zeta') or 0.01)
    if trajectory.type == 'goals':         # planned from the leader's start, within its limits
        trajectory = _with_plan(trajectory, robot, controller, formation, leader,
                                num('feasibility.delta_theta') or 0.99)
    period = EXTERNAL_DURATION if trajectory.external else make_trajectory(trajectory).period
    too_long = '' if trajectory.external else lap_samples_problem(period,
                                                                  controller.sample_time)
    if too_long:
        key = {'goals': 'trajectory.goals', 'waypoints': 'trajectory.waypoints'}.get(
            trajectory.type, 'trajectory.period')
        raise ParameterError(key, params.get(key), too_long)
    if trajectory.type == 'goals':
        period += GOALS_SETTLE
    elif period < MIN_SAMPLES_PER_PERIOD * controller.sample_time:
        key = 'trajectory.speed' if trajectory.type == 'waypoints' else 'trajectory.period'
        raise ParameterError(key, period if key == 'trajectory.period' else trajectory.speed,
                             f'one lap of x_d takes {period:.3g} s, less than '
                             f'{MIN_SAMPLES_PER_PERIOD} sample times of '
                             f'{controller.sample_time:g} s')
    duration = num('duration')
    if duration is None:
        duration = period
    steps = duration / controller.sample_time
    if steps > MAX_STEPS:
        raise ParameterError('duration', duration, f'is {steps:.3g} sample times of '
                             f'{controller.sample_time:g} s; at most {MAX_STEPS:.0e} are allowed')
    return Scenario(robot, controller, trajectory,
                    None if leader is None else (leader[0], leader[1], leader[2]),
                    formation, duration, feasibility,
                    _safety(params, robot, controller.sample_time))


def _safety(params: Mapping[str, Any], robot: RobotParams, tau: float) -> SafetyParams:
    enabled = _get(params, 'safety.enabled')
    if not isinstance(enabled, bool):
        raise ParameterError('safety.enabled', enabled, 'must be true or false')

    def num(name: str) -> Optional[float]:
        value = _get(params, name)
        return None if value is None else _number(name, value)

    return safety_params(robot, tau, enabled, num('safety.robot_radius'),
                         num('safety.lookahead'), num('safety.gamma'),
                         num('safety.sensing_range'))


def _trajectory(params: Mapping[str, Any]) -> TrajectoryParams:
    kind = _get(params, 'trajectory.type', True)
    if not isinstance(kind, str):
        raise ParameterError('trajectory.type', kind, 'must be a string')
    center = _numbers('trajectory.center', _get(params, 'trajectory.center'), 2)
    fields: Dict[str, Any] = {'type': kind, 'center': (center[0], center[1])}
    if kind in ('ellipse', 'lemniscate'):
        axes = _numbers('trajectory.semi_axes', _get(params, 'trajectory.semi_axes', True), 2)
        fields['semi_axes'] = (axes[0], axes[1])
    if kind == 'circle':
        fields['radius'] = _number('trajectory.radius', _get(params, 'trajectory.radius', True))
    if kind in ('ellipse', 'circle', 'lemniscate'):
        fields['period'] = _number('trajectory.period', _get(params, 'trajectory.period', True))
    if kind == 'waypoints':
        flat = _numbers('trajectory.waypoints', _get(params, 'trajectory.waypoints', True))
        fields['waypoints'] = _points('trajectory.waypoints', flat, 'points')
        if _collinear(fields['waypoints']):
            raise ParameterError('trajectory.waypoints', list(flat), 'all points lie on one '
                                 'line: a closed path through them turns back on itself')
        fields['speed'] = _number('trajectory.speed', _get(params, 'trajectory.speed', True))
    if kind == 'goals':
        flat = _numbers('trajectory.goals', _get(params, 'trajectory.goals') or [])
        fields['goals'] = _points('trajectory.goals', flat, 'goals')
        fields['speed'] = _number('trajectory.speed', _get(params, 'trajectory.speed', True))
    if kind == 'external':
        for key in ('max_speed', 'min_turn_radius'):
            fields[key] = _number(f'trajectory.{key}', _get(params, f'trajectory.{key}', True))
    return TrajectoryParams(**fields)


def _points(name: str, flat: Sequence[float], what: str) -> Tuple[Tuple[float, float], ...]:
    """A flat [x1, y1, x2, y2, ...] list [m] of parameter ``name`` as (x, y) pairs, at most
    MAX_WAYPOINTS of them (``what`` they are, in the refusal)."""
    if len(flat) % 2:
        raise ParameterError(name, list(flat), 'must be a flat list [x1, y1, x2, y2, ...]')
    if len(flat) > 2 * MAX_WAYPOINTS:
        raise ParameterError(name, f'{len(flat) // 2} {what}', f'at most {MAX_WAYPOINTS} {what}')
    return tuple((flat[i], flat[i + 1]) for i in range(0, len(flat), 2))


def _with_plan(trajectory: TrajectoryParams, robot: RobotParams, controller: ControllerParams,
               formation: Optional[FormationParams],
               leader: Optional[Tuple[float, float, float]],
               delta_theta: float) -> TrajectoryParams:
    """A goal list with what its plan starts from (the leader's pose) and must keep."""
    slots = tuple(s.offset for s in formation.slots) if formation is not None else ()
    size = formation.size if formation is not None else 0.0
    plan = PlanLimits(robot.v_max, robot.omega_max - controller.omega_margin, delta_theta,
                      slots, size or 0.0)
    start = leader if leader is not None else (trajectory.center[0], trajectory.center[1],
                                               DEFAULT_LEADER_HEADING)
    return replace(trajectory, start=(float(start[0]), float(start[1]), float(start[2])),
                   plan=plan)


def _collinear(points: Sequence[Tuple[float, float]]) -> bool:
    """True when every point lies within 1e-9 of the scale on the line through two far-apart
    points (the point farthest from the first, and the point farthest from that one; all the
    points coincide: True). O(n): a list of many waypoints is checked in linear time."""
    if len(points) < 2:
        return True

    def farthest(p: Tuple[float, float]) -> Tuple[float, float]:
        return max(points, key=lambda q: math.hypot(q[0] - p[0], q[1] - p[1]))
    a = farthest(points[0])
    b = farthest(a)
    length = math.hypot(b[0] - a[0], b[1] - a[1])
    if length == 0.0:
        return True
    return all(abs((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])) / length
               <= 1e-9 * length for p in points)


def _formation(params: Mapping[str, Any]) -> Optional[FormationParams]:
    present = {name: params.get(name) for name in SCHEMA_BY_NAME
               if name.startswith('formation.') and params.get(name) is not None}
    if not present:
        return None
    radius = present.get('formation.radius')
    angles = present.get('formation.angles')
    offsets = present.get('formation.offsets')
    if offsets is not None and (radius is not None or angles is not None):
        raise ParameterError('formation.offsets', offsets,
                             'give either offsets or radius + angles, not both')
    if offsets is not None:
        flat = _numbers('formation.offsets', offsets)
        if len(flat) % 2 or not flat:
            raise ParameterError('formation.offsets', list(flat),
                                 'must be a flat list [x1, y1, x2, y2, ...]')
        slots = offset_slots([(flat[i], flat[i + 1]) for i in range(0, len(flat), 2)])
        size = None
    else:
        if radius is None or angles is None:
            missing = 'formation.radius' if radius is None else 'formation.angles'
            raise ParameterError(missing, None, 'is required with a formation (or give '
                                 'formation.offsets)')
        size = _number('formation.radius', radius)
        if size <= 0.0:
            raise ParameterError('formation.radius', radius, 'must be > 0 with followers (R_f = '
                                 '0 puts every follower on the leader)')
        slots = circular_slots(size, _numbers('formation.angles', angles))
    points = [slot.offset for slot in slots]
    for i, p in enumerate(points):
        for j in range(i):
            if math.hypot(p[0] - points[j][0], p[1] - points[j][1]) < 1e-6:
                raise ParameterError('formation.offsets' if offsets is not None
                                     else 'formation.angles', None,
                                     f'slots {j + 1} and {i + 1} are the same point')
        if offsets is not None and math.hypot(*p) < 1e-6:
            raise ParameterError('formation.offsets', list(p), f'slot {i + 1} is on the leader')
    followers_value = present.get('formation.followers')
    if followers_value is None:
        followers = tuple(f'robot{i + 1}' for i in range(len(slots)))
    else:
        if not isinstance(followers_value, (list, tuple)) or not all(
                isinstance(f, str) for f in followers_value):
            raise ParameterError('formation.followers', followers_value,
                                 'must be a list of names')
        followers = tuple(check_follower_name(f) for f in followers_value)
    poses_value = present.get('formation.initial_poses')
    if poses_value is None:
        poses = _slot_start_poses(params, slots)
    else:
        poses = poses_from_flat('formation.initial_poses',
                                _numbers('formation.initial_poses', poses_value))
    return FormationParams(followers, slots, poses, size)


def _leader_pose(params: Mapping[str, Any]) -> Tuple[float, float, float]:
    """``leader.initial_pose``, else [x_d(0), y_d(0), DEFAULT_LEADER_HEADING]: filled in here,
    once, for every reader of the scenario."""
    given = _get(params, 'leader.initial_pose')
    if given is not None:
        pose = _numbers('leader.initial_pose', given, 3)
        return pose[0], pose[1], pose[2]
    trajectory = _trajectory(params)
    if trajectory.external or trajectory.type == 'goals':   # it starts where it is
        return trajectory.center[0], trajectory.center[1], DEFAULT_LEADER_HEADING
    x0, y0 = make_trajectory(trajectory).position(0.0)
    return float(x0), float(y0), DEFAULT_LEADER_HEADING


def _slot_start_poses(params: Mapping[str, Any], slots: Sequence[Any]) -> Tuple[
        Tuple[float, float, float], ...]:
    """Followers start on their slots around the leader's start pose, with its heading."""
    pose = _leader_pose(params)
    out = []
    for slot in slots:
        gx, gy = slot_goal(pose[0], pose[1], pose[2], slot.radius, slot.angle)
        out.append((gx, gy, float(pose[2])))
    return tuple(out)


def load_scenario(path: Union[str, Path]) -> Scenario:
    """Read and validate a params file (``config/*.yaml``) into a :class:`Scenario`."""
    return scenario_from_parameters(read_params_file(path))
