"""The one parser of scenario parameters: a ROS 2 params file (``/**: ros__parameters:``) or the
flat dotted parameters a node holds, into a :class:`Scenario`.

:data:`SCHEMA` lists every scenario parameter with its type, unit, range and default; the nodes
declare exactly these (with descriptors), and :func:`scenario_from_parameters` validates them.
"""
from __future__ import annotations

import difflib
import math
import re
from pathlib import Path
from dataclasses import replace
from typing import Any, Dict, FrozenSet, Mapping, Optional, Sequence, Tuple, Union


from formation_control.core.config import strict_yaml
from formation_control.core.config.errors import ParameterError
from formation_control.core.config.names import check_follower_name
from formation_control.core.config.schema import Option
from formation_control.core.control.slots import circular_slots, offset_slots, slot_goal
from formation_control.core.config.scenario import (ControllerParams, FeasibilityParams,
                                                    FormationParams, DEFAULT_LEADER_HEADING,
                                                    EXTERNAL_DURATION, PlanLimits,
                                                    RATE_LIMIT_CHOICES, RobotParams, SafetyParams,
                                                    Scenario, TrajectoryParams, poses_from_flat,
                                                    safety_params)
from formation_control.core.options.option_tables import NODE_OPTIONS
from formation_control.core.reference.feasibility import lap_samples_problem
from formation_control.core.reference.factory import make_trajectory


def parameter(name: str, kind: str, description: str, minimum: Optional[float] = None,
              maximum: Optional[float] = None, default: Any = None) -> Option:
    """One scenario parameter of the params file (an :class:`Option`, as a node option is):
    its dotted name, kind, description with unit, range and default."""
    return Option(name, kind, default, description, minimum=minimum, maximum=maximum)


def node_option_names() -> FrozenSet[str]:
    """Every node option's name (:mod:`formation_control.core.options`)."""
    return NODE_OPTIONS


SCHEMA: Tuple[Option, ...] = (
    parameter('robot.wheel_radius', 'double', 'wheel radius R [m]', 1e-4, 10.0),
    parameter('robot.wheel_base', 'double', 'track width L [m]', 1e-4, 100.0),
    parameter('robot.max_wheel_speed', 'double', 'motor limit omega_{r,l}^max [rad/s]', 1e-6, 1e6),
    parameter('robot.max_linear_speed', 'double',
              'v_max [m/s], optional, at most R omega_max_wheel / 2 (3)', 1e-9, 1e6),
    parameter('robot.max_angular_speed', 'double',
              'omega_max [rad/s], optional, at most R omega_max_wheel / L (3)', 1e-9, 1e6),
    parameter('controller.eta_v', 'double', 'eta_v of (11) [1/m]', 1e-9, 1e6),
    parameter('controller.eta_omega', 'double', 'eta_omega of (12) [1/rad]', 1e-9, 1e6),
    parameter('controller.sample_time', 'double', 'sample time tau [s], in (0, 1)',
              1e-5, 0.999999),
    parameter('controller.epsilon', 'double', 'epsilon_theta of (8) [rad/s]', 1e-12, 1e6),
    parameter('controller.omega_margin', 'double', 'Omega_max of (12), (14) [rad/s]',
              1e-12, 1e6),
    parameter('controller.theta_d_rate_limit', 'string',
              "on: theta_d_hat of (7) clipped to [-Omega_max, Omega_max] before (12), so "
              "|omega| <= w_max by construction; off: the paper's law; auto: on in realtime, "
              'off in lockstep and offline (YAML true / false read as on / off)',
              default='auto'),
    parameter('trajectory.type', 'string',
              'ellipse | circle | lemniscate | waypoints | goals | external (the leader is a '
              'robot)'),
    parameter('trajectory.center', 'double_array', 'centre [x, y] [m]', default=[0.0, 0.0]),
    parameter('trajectory.semi_axes', 'double_array',
              'semi-axes [a, b] [m] (ellipse, lemniscate)'),
    parameter('trajectory.radius', 'double', 'radius [m] (circle)', 1e-9, 1e6),
    parameter('trajectory.period', 'double', 'period T [s] (ellipse, circle, lemniscate)',
              1e-9, 1e12),
    parameter('trajectory.waypoints', 'double_array', 'closed spline points [x1, y1, ...] [m]'),
    parameter('trajectory.speed', 'double',
              'speed along the waypoint spline; goals: the cruise speed [m/s]', 1e-9, 1e6),
    parameter('trajectory.goals', 'double_array',
              'goals: [x1, y1, x2, y2, ...] [m] in order from the leader\'s start (none: it holds '
              'its start pose until a goal comes on /formation/goal_pose)'),
    parameter('trajectory.max_speed', 'double',
              'external: the fastest the leader robot goes [m/s] (its envelope)', 1e-9, 1e6),
    parameter('trajectory.min_turn_radius', 'double',
              'external: the tightest turn of the leader robot [m] (its envelope)', 1e-9, 1e6),
    parameter('leader.initial_pose', 'double_array',
              f'leader start [x m, y m, theta rad]; default [x_d(0), y_d(0), '
              f'{DEFAULT_LEADER_HEADING}]'),
    parameter('formation.radius', 'double', 'formation radius R_f [m] of (35)', 0.0, 1e6),
    parameter('formation.angles', 'double_array', 'slot angles alpha_i [rad] of (35)'),
    parameter('formation.offsets', 'double_array',
              'slot offsets [x1, y1, ...] in the leader frame [m] (instead of radius + angles)'),
    parameter('formation.followers', 'string_array', 'follower names = namespaces'),
    parameter('formation.initial_poses', 'double_array',
              'follower starts [x, y, theta, ...] [m, m, rad]; default: their slots at t = 0'),
    parameter('duration', 'double', 'run length [s]; default one period of x_d (external: '
              f'{EXTERNAL_DURATION:g} s)', 1e-9, 1e9),
    parameter('feasibility.delta_theta', 'double', 'delta_theta of (5), (9), in (0, 1)',
              1e-9, 0.999999999, 0.99),
    parameter('feasibility.zeta', 'double', 'zeta of (17), (23), in (0, 1)', 1e-9, 0.999999999,
              0.01),
    parameter('safety.enabled', 'bool', 'filter every follower command through the collision '
              'barrier (beyond the paper)', default=False),
    parameter('safety.robot_radius', 'double', 'radius r [m] of the disc that bounds one robot; '
              'centres kept >= 2 r apart; default 0.75 robot.wheel_base', 1e-4, 100.0),
    parameter('safety.lookahead', 'double', 'look-ahead distance l [m] of the point the barrier '
              'acts on; default 0.25 safety.robot_radius', 1e-6, 100.0),
    parameter('safety.gamma', 'double', 'barrier rate gamma [1/s]: the gap may shrink by gamma '
              'tau of itself per step; <= 1 / tau; default 5', 1e-6, 1e6),
    parameter('safety.sensing_range', 'double', 'neighbours farther than this [m] are ignored; '
              'default 10 (r + l), at least 2 (r + l) + 2 tau sqrt(v_max^2 + (l omega_max)^2)',
              1e-6, 1e6),
)
SCHEMA_BY_NAME: Dict[str, Option] = {spec.name: spec for spec in SCHEMA}
SECTIONS = ('robot', 'controller', 'trajectory', 'leader', 'formation', 'feasibility',
            'safety')


#: Deepest nesting of sections a params file may have (the schema's is 2).
MAX_DEPTH = 16


def flatten(tree: Mapping[str, Any], prefix: str = '', depth: int = 0) -> Dict[str, Any]:
    """Nested dicts -> dotted names, as ROS 2 reads a params file."""
    if depth > MAX_DEPTH:
        raise ParameterError('CONFIG', prefix.rstrip('.'), f'nested deeper than {MAX_DEPTH} '
                             'sections')
    out: Dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        inner = flatten(value, name + '.', depth + 1) if isinstance(value, Mapping) else {
            name: value}
        for key, item in inner.items():
            if key in out:
                raise ParameterError(key, item, 'is given twice (as a dotted name and in its '
                                     'section): give it once')
            out[key] = item
    return out


#: Largest coordinate or length a config may give [m]: beyond it float64 positions lose the
#: 1e-10 m the lockstep contract is held to, and 1e300 overflows the spline maths.
MAX_COORDINATE = 1e6

#: A reference lap must span at least this many sample times.
MIN_SAMPLES_PER_PERIOD = 10

#: Most sample periods one run may have (1e9: 116 days at tau = 0.01 s).
MAX_STEPS = 1_000_000_000

#: A goal list's run lasts its arrival at the last goal and this long after [s] by default.
GOALS_SETTLE = 10.0

#: Most waypoints a spline reference may pass through.
MAX_WAYPOINTS = 10_000

#: Largest params file read [bytes]: a config is a few kB; a bigger file is refused before
#: YAML parsing (a 50 MB list took minutes and gigabytes to refuse).
MAX_CONFIG_BYTES = 1 << 20

#: ROS's own parameters, accepted as well as the node options (``qos_overrides.*`` too).
ROS_OPTIONS = frozenset(('use_sim_time', 'start_type_description_service'))


def known_option(name: str) -> bool:
    """True for a scenario parameter, a node option or one of ROS's own parameters."""
    return (name in SCHEMA_BY_NAME or name in node_option_names() or name in ROS_OPTIONS
            or name.startswith('qos_overrides.'))


def unknown_key_error(name: str, value: Any) -> ParameterError:
    """The error for a parameter that no node and no scenario section knows, with the nearest
    known name as a hint."""
    known = sorted(set(SCHEMA_BY_NAME) | node_option_names() | ROS_OPTIONS)
    near = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
    if not near and '.' in name:       # a misspelled section: compare with the section names
        section, rest = name.split('.', 1)
        close = difflib.get_close_matches(section, SECTIONS, n=1, cutoff=0.6)
        if close:
            fixed = f'{close[0]}.{rest}'
            near = [fixed if fixed in SCHEMA_BY_NAME else f'section {close[0]!r}']
    hint = f' (did you mean {near[0]}?)' if near else ''
    return ParameterError(name, value, f'is not a known parameter{hint}')


def read_params_file(path: Union[str, Path]) -> Dict[str, Any]:
    """Flat parameters of a ROS 2 params file: the ``/**`` entry's ``ros__parameters``.

    Raises :class:`ParameterError` for a missing or unreadable file, one that is not a params
    file, a node-specific section (``/robot1/robot_sim:``: only ``/**`` is read, by every node
    and by the offline tools alike, so that they can never disagree), a key that no node and no
    scenario section knows (with the nearest known name), or a value no ROS parameter can hold
    (a list of lists, a list mixing strings and numbers).
    """
    path = Path(path)
    try:
        if path.exists() and not path.is_file():
            raise ParameterError('CONFIG', str(path), 'is not a regular file')
        if path.stat().st_size > MAX_CONFIG_BYTES:
            raise ParameterError('CONFIG', str(path), f'is larger than {MAX_CONFIG_BYTES >> 10}'
                                 ' KiB: not a params file')
        text = path.read_text()
    except FileNotFoundError as exc:
        raise ParameterError('CONFIG', str(path), 'not found') from exc
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, 'strerror', None) or str(exc)
        raise ParameterError('CONFIG', str(path), f'cannot be read ({reason})') from exc
    return read_params_text(text, str(path))


def read_params_text(text: str, source: str, allow_null: bool = False) -> Dict[str, Any]:
    """Flat parameters of a params file's text (``source`` names it in errors); the rules of
    :func:`read_params_file`. A key with no value (``key:``, ``~``, ``null``) is refused, as an
    empty ``-p NAME:=`` is: leave the key out for its default. ``allow_null`` takes it as left
    out (the configs older recorders stored with a bag)."""
    path = source
    if len(text) > MAX_CONFIG_BYTES:
        raise ParameterError('CONFIG', str(path), f'is larger than {MAX_CONFIG_BYTES >> 10} KiB:'
                             ' not a params file')
    try:
        document = strict_yaml.load(text)
    except strict_yaml.YamlRefused as exc:
        raise ParameterError('CONFIG', str(path), f'is refused: {exc}') from None
    if not isinstance(document, Mapping) or not document:
        raise ParameterError('CONFIG', str(path), 'must be a ROS 2 params file '
                             '(/**: ros__parameters: ...)')
    flat: Dict[str, Any] = {}
    for node_name, entry in document.items():
        if not isinstance(entry, Mapping) or 'ros__parameters' not in entry:
            raise ParameterError('CONFIG', str(path),
                                 f'entry {node_name!r} has no ros__parameters mapping')
        if node_name != '/**':
            raise ParameterError('CONFIG', str(path),
                                 f'has a node-specific section {node_name!r}: only /** is '
                                 'read (by every node and the offline tools alike); give '
                                 'node options with -p NAME:=VALUE')
        params = entry['ros__parameters']
        if not isinstance(params, Mapping):
            raise ParameterError('CONFIG', str(path), 'ros__parameters must be a mapping')
        flat.update(flatten(params))
    for name, value in list(flat.items()):
        if not isinstance(name, str) or not known_option(name):
            raise unknown_key_error(str(name), value)
        if value is None:
            if not allow_null:
                raise ParameterError(name, value, 'has no value: give one, or leave the key '
                                     'out for its default')
            del flat[name]
            continue
        value = flat[name] = as_rcl_reads(value)
        check_ros_value(name, value)
    return flat


#: A float as rcl's params-file parser reads one (strtod) but PyYAML's YAML 1.1 does not:
#: ``1e-5``, ``9.0e6`` (no dot or no exponent sign).
_FLOAT_TEXT = re.compile(r'^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)[eE][-+]?[0-9]+$')


def as_rcl_reads(value: Any) -> Any:
    """``value`` with the number strings rcl reads as doubles turned into floats."""
    if isinstance(value, str) and _FLOAT_TEXT.match(value.strip()):
        return float(value)
    if isinstance(value, list):
        return [as_rcl_reads(v) for v in value]
    return value


def check_ros_value(name: str, value: Any) -> None:
    """``value`` is one a ROS parameter can hold: a scalar, or a non-empty flat list of scalars
    of one kind (integers and floats mix: they are read as floats)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return
    if not isinstance(value, (list, tuple)) or not value:
        raise ParameterError(name, value, 'must be a number, a string, a bool or a non-empty '
                             'flat list of them')
    kinds = set()
    for item in value:
        if isinstance(item, bool):
            kinds.add('bools')
        elif isinstance(item, (int, float)):
            kinds.add('numbers')
        elif isinstance(item, str):
            kinds.add('strings')
        else:
            raise ParameterError(name, list(value), 'must be a flat list (no nested lists or '
                                 'maps)')
    if len(kinds) > 1:
        raise ParameterError(name, list(value), 'must not mix ' + ' and '.join(sorted(kinds)))


def ros_params_document(flat: Mapping[str, Any]) -> Dict[str, Any]:
    """A params-file document (``/**: ros__parameters:``) of flat parameters that rcl's own
    parser reads exactly as :func:`read_params_file` does: the numbers of a double-array
    parameter, or of a list mixing integers and floats, all written as floats (rcl refuses
    ``[0, 0.5]`` outright), a double parameter given as an integer as a float."""
    tree: Dict[str, Any] = {}
    for name, value in flat.items():
        if value is None:
            continue                                # not given: the default
        spec = SCHEMA_BY_NAME.get(name)
        numeric_list = isinstance(value, (list, tuple)) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        if numeric_list and ((spec is not None and spec.kind == 'double_array')
                             or any(isinstance(v, float) for v in value)):
            value = [float(v) for v in value]
        elif (spec is not None and spec.kind == 'double' and isinstance(value, int)
              and not isinstance(value, bool)):
            value = float(value)
        node = tree
        parts = name.split('.')
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = list(value) if isinstance(value, tuple) else value
    return {'/**': {'ros__parameters': tree}}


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
