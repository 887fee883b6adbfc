"""The scenario schema: every key of a params file's scenario sections (robot, controller,
trajectory, leader, formation, feasibility, safety) with its kind, unit, range and default, the
node options it shares the file with, and the limits every config is held to.
"""
from __future__ import annotations

import difflib
from typing import Any, Dict, FrozenSet, Optional, Tuple


from formation_control.core.config.errors import ParameterError
from formation_control.core.config.schema import allowed, cell, Option, shown_default
from formation_control.core.config.scenario import DEFAULT_LEADER_HEADING, EXTERNAL_DURATION
from formation_control.core.options.option_tables import NODE_OPTIONS


def parameter(name: str, kind: str, description: str, minimum: Optional[float] = None,
              maximum: Optional[float] = None, default: Any = None) -> Option:
    """One scenario parameter of the params file (an :class:`Option`, as a node option is):
    its dotted name, kind, description with unit, range and default (what docs/reference.md
    shows as its default: :data:`SHOWN_DEFAULTS`, else the value)."""
    return Option(name, kind, default, description, minimum=minimum, maximum=maximum,
                  shown_default=SHOWN_DEFAULTS.get(name, ''))


#: The default of a key the parser fills in from others, or that one kind of reference needs,
#: as the config table of docs/reference.md says it.
SHOWN_DEFAULTS = {
    'robot.wheel_radius': 'required', 'robot.wheel_base': 'required',
    'robot.max_wheel_speed': 'required', 'robot.max_linear_speed': 'R w_wheel / 2',
    'robot.max_angular_speed': 'R w_wheel / L', 'controller.eta_v': 'required',
    'controller.eta_omega': 'required', 'controller.sample_time': 'required',
    'controller.epsilon': 'required', 'controller.omega_margin': 'required',
    'trajectory.type': 'required', 'trajectory.semi_axes': '(ellipse, lemniscate)',
    'trajectory.radius': '(circle)', 'trajectory.period': '(ellipse, circle, lemniscate)',
    'trajectory.waypoints': '(waypoints)', 'trajectory.speed': '(waypoints, goals)',
    'trajectory.goals': '(goals) none', 'trajectory.max_speed': '(external)',
    'trajectory.min_turn_radius': '(external)',
    'leader.initial_pose': '[x_d(0), y_d(0), 1.57] (goals, external: [center, 1.57])',
    'formation.radius': '(with angles)', 'formation.angles': '(with radius)',
    'formation.offsets': '(instead of radius + angles)',
    'formation.followers': 'robot1..robotN', 'formation.initial_poses': 'the slots at t = 0',
    'duration': 'one period of x_d (goals: the arrival + 10 s; external: 60 s)',
    'safety.robot_radius': '0.75 robot.wheel_base',
    'safety.lookahead': '0.25 safety.robot_radius', 'safety.gamma': '5',
    'safety.sensing_range': '10 (r + l), at least the minimum',
}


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


def config_table() -> str:
    """The config table of docs/reference.md (``scripts/option_table.py`` puts it there, a test
    keeps the two equal): every key of :data:`SCHEMA`, its default, its values and meaning."""
    lines = ['| parameter | default | values | meaning |', '|---|---|---|---|']
    for option in SCHEMA:
        lines.append(f'| `{option.name}` | {cell(shown_default(option))} | '
                     f'{cell(allowed(option))} | {cell(option.description)} |')
    return '\n'.join(lines) + '\n'


SECTIONS = ('robot', 'controller', 'trajectory', 'leader', 'formation', 'feasibility',
            'safety')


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
