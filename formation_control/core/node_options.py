"""Every node option, stated once: one declarative table per node.

An :class:`Option` gives the name, type, default, unit, range (or the values allowed) and the
description of one ``-p NAME:=VALUE`` option. Everything else is made from the tables: the
nodes declare them with descriptors and validate every value with :func:`checked`
(``formation_control.nodes.parameters``), ``--help`` prints :func:`help_text`, the option
table of docs/reference.md is :func:`markdown_table` (a test keeps the two equal), and the
argument check
knows the names (:data:`NODE_OPTIONS`). The scenario's own parameters (``robot.*``,
``formation.*``, ...) are the schema of :mod:`formation_control.core.config`.

Pure: no ROS import.
"""
from __future__ import annotations

import math
import re
import textwrap
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

from formation_control.core.time_mode import TIME_MODES
from formation_control.core.errors import ParameterError

#: The value types an option may have (ROS parameter types).
KINDS = ('bool', 'int', 'double', 'string', 'string_array', 'double_array')


@dataclass(frozen=True)
class Option:
    """One node option.

    ``default`` None means not set (an option the node does without unless it is given);
    ``shown_default`` replaces the default in ``--help`` and docs/reference.md where the node
    computes it at start-up (``robot_name``: the namespace). ``minimum``/``maximum`` bound a
    number (in ``unit``), ``choices`` a string, ``length`` an array. ``regex`` says a string is
    a regular expression; ``required`` (a hint) that an empty string is refused. ``dynamic``
    options may be set at run time, every other one is read-only once the node runs.
    """

    name: str
    kind: str
    default: Any
    description: str
    unit: str = ''
    minimum: Optional[float] = None
    maximum: Optional[float] = None
    choices: Tuple[str, ...] = ()
    length: Optional[int] = None
    regex: bool = False
    required: str = ''
    shown_default: str = ''
    dynamic: bool = False

    def __post_init__(self) -> None:
        assert self.kind in KINDS, self.kind
        if self.default is not None and not self.shown_default:
            checked(self, self.default)       # a table's own default must pass its rules


def _numbers(option: Option, value: Any) -> List[float]:
    items = list(value) if isinstance(value, (list, tuple)) else None
    if items is None or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                for v in items):
        raise ParameterError(option.name, value, 'must be a list of numbers')
    return [float(v) for v in items]


def _range_rule(option: Option) -> str:
    unit = f' {option.unit}' if option.unit else ''
    low, high = (_number(v, option.unit) for v in (option.minimum, option.maximum))
    return f'[{low}, {high}]{unit}'


def checked(option: Option, value: Any) -> Any:
    """``value`` of ``option`` in its Python type (an int given for a double is a float), or
    :class:`ParameterError` naming the option, the value and the rule it breaks. None (not
    set) is the option's default when that is None or [] (rclpy declares no empty list), and
    refused otherwise."""
    if value is None and option.default in (None, []):
        return None if option.default is None else []
    kind = option.kind
    if kind == 'bool':
        if not isinstance(value, bool):
            raise ParameterError(option.name, value, 'must be true or false')
        return value
    if kind in ('int', 'double'):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                kind == 'int' and not isinstance(value, int)):
            raise ParameterError(option.name, value, 'must be an integer' if kind == 'int'
                                 else 'must be a number')
        number = float(value)
        low = -math.inf if option.minimum is None else option.minimum
        high = math.inf if option.maximum is None else option.maximum
        if not math.isfinite(number) or not low <= number <= high:
            rule = (f'must be in {_range_rule(option)}' if option.minimum is not None
                    else 'must be a finite number')
            raise ParameterError(option.name, value, rule)
        return int(value) if kind == 'int' else number
    if kind == 'string':
        if not isinstance(value, str):
            raise ParameterError(option.name, value, 'must be a string')
        if option.choices and value not in option.choices:
            raise ParameterError(option.name, value,
                                 f'must be one of {", ".join(option.choices)}')
        if option.required and not value:
            raise ParameterError(option.name, value, option.required)
        if option.regex:
            try:
                re.compile(value)
            except re.error as exc:
                raise ParameterError(option.name, value, f'not a regular expression: {exc}')
        return value
    if kind == 'string_array':
        items = list(value) if isinstance(value, (list, tuple)) else None
        if items is None or not all(isinstance(v, str) for v in items):
            raise ParameterError(option.name, value, 'must be a list of strings')
        return [v for v in items if v]
    numbers = _numbers(option, value)
    if option.length is not None and len(numbers) != option.length:
        raise ParameterError(option.name, numbers,
                             f'must be {option.length} numbers{_unit_words(option)}')
    if not all(math.isfinite(v) for v in numbers):
        raise ParameterError(option.name, numbers, 'must be finite numbers')
    return numbers


def _unit_words(option: Option) -> str:
    return f' ({option.unit})' if option.unit else ''


# --- the options shared by several nodes ------------------------------------------------------
TIME_MODE = Option(
    'time_mode', 'string', 'realtime',
    'realtime: wall clock, timers at 1/tau; lockstep: /clock advanced by lockstep_clock when '
    'every robot reported (sets use_sim_time)', choices=tuple(TIME_MODES))
RATE_LIMIT = Option(
    'theta_d_rate_limit', 'string', 'auto',
    'keep |theta_d_hat| of (7) within Omega_max, so |omega_cmd| <= w_max by construction; '
    "auto: on in realtime, off in lockstep (the paper's controller exactly)",
    choices=('auto', 'on', 'off'))
SERIALIZED_PUBLISH = Option(
    'serialized_publish', 'bool', True,
    'publish the per-step messages (odometry, TF, joint states, commands, the leader pose) as '
    'CDR bytes packed by the package (3-5x cheaper a message); false: rclpy message objects, '
    'the same content')
QOS_DEADLINE = Option(
    'qos_deadline', 'double', -1.0,
    'state topics: DDS deadline offered by publishers and requested by the checker (-1: '
    '0.5 s in realtime, none in lockstep; 0: none, needed for a checker watching publishers '
    'that offer none)', unit='s', minimum=-1.0, maximum=3600.0)
QOS_LIVELINESS_LEASE = Option(
    'qos_liveliness_lease', 'double', -1.0,
    'state topics: DDS automatic liveliness lease (-1: 1 s in realtime, none in lockstep; 0: '
    'none)', unit='s', minimum=-1.0, maximum=3600.0)
QOS_MONITORING = (QOS_DEADLINE, QOS_LIVELINESS_LEASE)
ROBOT_NAME = Option(
    'robot_name', 'string', '', 'follower name in formation.followers',
    shown_default='the namespace')
CMD_VEL_STAMPED = Option(
    'cmd_vel_stamped', 'bool', True,
    'cmd_vel is geometry_msgs/TwistStamped (false: Twist; the other type on the topic gives '
    'one warning; lockstep needs stamped commands)')
WAIT_FOR_NODES = Option(
    'wait_for_nodes', 'string_array', [],
    'nodes (e.g. checker, recorder) that must subscribe to every robot state topic before '
    't = 0 (a recorder also to the leader pose, the wheel topics, the reference path and the '
    "checker's outputs)")
EXECUTOR = Option(
    'executor', 'string', 'events',
    "rclpy executor of the node's process: events (rclpy's C++ events executor, several "
    "times less CPU per callback), single (rclpy's single-threaded executor), multi (a thread "
    'pool)', choices=('events', 'single', 'multi'))

#: Options of a node's process rather than of one node (declared by the process's main()).
PROCESS = (EXECUTOR,)

# --- one table per node -------------------------------------------------------------------------
VIRTUAL_LEADER = (
    TIME_MODE,
    Option('path_points', 'int', 400, 'poses in the published /formation/reference_path',
           minimum=2, maximum=100000),
    RATE_LIMIT,
    Option('wait_for_graph', 'bool', False,
           "realtime: start (t = 0) only when every follower's controller and robot_sim and "
           'every node of wait_for_nodes are subscribed'),
    WAIT_FOR_NODES,
    Option('start_delay', 'double', 2.0,
           'realtime, with wait_for_graph: wall time between the graph being complete and '
           't = 0 (DDS matching lags behind the graph)', unit='s', minimum=0.0, maximum=60.0),
    Option('ready_file', 'string', '',
           'a file written at t = 0: JSON with t0_stamp_ns, wall_time, time_mode; what '
           'run_formation.sh and netns_formation.sh wait for ("": none)'),
    *QOS_MONITORING, SERIALIZED_PUBLISH)

ROBOT_SIM = (
    TIME_MODE, ROBOT_NAME, CMD_VEL_STAMPED,
    Option('cmd_vel_source', 'string', 'answer',
           'which stamped commands the robot follows: answer = only a command stamped with '
           'one of its own odometry stamps (what follower_controller sends: one command '
           "source, any other publisher's commands are dropped and reported), any = every "
           'publisher (a teleop, a controller stamping with its own clock; realtime only)',
           choices=('answer', 'any')),
    Option('cmd_vel_timeout', 'double', 0.5,
           'realtime: stop when the last command is older', unit='s', minimum=0.0,
           maximum=3600.0),
    Option('tf_every', 'int', 1,
           'publish the TF <robot>/odom -> <robot>/base_link every this many steps (1: at '
           'every odometry stamp)', minimum=1, maximum=100000),
    Option('joint_states_every', 'int', 0,
           'publish joint_states and wheel_commands every this many steps; 0: every step up '
           'to 10 followers, every 10th beyond', minimum=0, maximum=100000),
    *QOS_MONITORING, SERIALIZED_PUBLISH)

FOLLOWER_CONTROLLER = (
    TIME_MODE, ROBOT_NAME, CMD_VEL_STAMPED,
    Option('enable_stamped_cmd_vel', 'bool', None,
           "nav2's name for cmd_vel_stamped (wins when given)", shown_default='unset'),
    Option('odom_origin', 'double_array', [0.0, 0.0, 0.0],
           "pose [x, y, yaw] of the robot's odom frame in the formation's world frame: its "
           'odometry is in that frame (a robot the formation did not start; robot_sim: '
           '[0, 0, 0])', unit='m, m, rad', length=3),
    Option('leader_timeout', 'double', 0.5,
           'realtime: command zero when the leader pose is older', unit='s', minimum=0.0,
           maximum=3600.0),
    RATE_LIMIT,
    Option('slot_radius', 'double', None, 'slot distance R_f from the leader (35)', unit='m',
           minimum=0.0, maximum=1e6, shown_default='from the config', dynamic=True),
    Option('slot_angle', 'double', None, 'slot angle alpha_i (35)', unit='rad',
           minimum=-4.0 * math.pi, maximum=4.0 * math.pi, shown_default='from the config',
           dynamic=True),
    Option('slot_offset', 'double_array', None,
           'slot as [x, y] in the leader frame; overrides slot_radius and slot_angle',
           unit='m', length=2, shown_default='unset', dynamic=True),
    *QOS_MONITORING, SERIALIZED_PUBLISH)

CHECKER = (
    TIME_MODE,
    Option('summary_path', 'string', '', 'JSON summary written at shutdown ("": none)'),
    Option('fail_on_violation', 'bool', False,
           'exit status 1 when any w_max violation was seen'),
    Option('diagnostics_period', 'double', 1.0,
           'period of /diagnostics (one status "checker: <robot>" per robot, OK/WARN/ERROR)',
           unit='s', minimum=0.01, maximum=3600.0),
    Option('markers_every', 'int', 10,
           'publish /formation/markers every this many leader states (0: never)',
           minimum=0, maximum=100000),
    Option('errors_every', 'int', 10,
           'publish /<robot>/formation_error every this many states of the robot (0: never)',
           minimum=0, maximum=100000),
    CMD_VEL_STAMPED, *QOS_MONITORING)

LOCKSTEP_CLOCK = (
    Option('run_duration', 'double', 0.0,
           "simulated time to run (0: the config's duration)", unit='s', minimum=0.0,
           maximum=1e9),
    WAIT_FOR_NODES,
    Option('nudge_period', 'double', 0.25,
           'wall time without progress before the tick is sent again', unit='s',
           minimum=0.01, maximum=60.0),
    Option('start_delay', 'double', 2.0,
           'wall time between every node being up and t = 0, for the middleware to match '
           'publishers with subscribers', unit='s', minimum=0.0, maximum=60.0),
    Option('start_timeout', 'double', 120.0,
           'wall time to wait for every node and subscription before giving up with one line '
           'naming what is missing, exit status 1 (0: wait forever)', unit='s', minimum=0.0,
           maximum=86400.0))

RECORDER = (
    Option('output', 'string', '', 'bag directory to create (refused if it exists)',
           required='name the bag directory to create', shown_default='required'),
    Option('topics', 'string_array', [],
           'exact topic names to record (overrides regex); default with a params file: '
           'exactly what the formation publishes', shown_default='the formation\'s topics'),
    Option('regex', 'string', '',
           'record the topics matching this regex; default without a params file: '
           '/formation/*, /robot*/*, /diagnostics, /clock', regex=True),
    Option('compression', 'string', 'zstd', 'chunk compression',
           choices=('zstd', 'lz4', 'none')),
    Option('chunk_size', 'int', 1 << 20, 'uncompressed chunk size', unit='bytes', minimum=64,
           maximum=1 << 30),
    Option('max_bag_size', 'int', 0, 'split beyond this size (0: never)', unit='bytes',
           minimum=0, maximum=1 << 40),
    Option('max_bag_duration', 'double', 0.0, 'split after this long (0: never)', unit='s',
           minimum=0.0, maximum=1e9),
    Option('log_time', 'string', 'auto',
           'the log time of a message: when it was received or its header stamp; auto: the '
           'header stamp under sim time (identical lockstep bags), else receive',
           choices=('auto', 'receive', 'header')),
    Option('run_info', 'string', '',
           'free text stored with the bag as its custom data formation_control.run '
           '(run_formation.sh puts its run.json there); the recorder also stores the scenario '
           'parameters it was started with'))

REPLAY = (
    Option('bag', 'string', '', 'bag directory or .mcap file to replay',
           required='name the bag to replay', shown_default='required'),
    Option('rate', 'double', 1.0, 'playback speed factor', minimum=0.001, maximum=1e6),
    Option('publish_clock', 'bool', False, "also publish /clock at the messages' log times"),
    Option('topics_regex', 'string', '.*', 'replay only the topics matching this regex',
           regex=True),
    Option('start_delay', 'double', 1.0,
           'wall time to wait for subscribers before the first message', unit='s',
           minimum=0.0, maximum=3600.0),
    Option('wait_for_subscribers', 'bool', False,
           'also wait until every replayed topic has a subscriber before the first message'),
    *QOS_MONITORING)

FORMATION = (
    TIME_MODE,
    Option('host_followers', 'string', 'all',
           'followers whose robot_sim and follower_controller run in this process: all, '
           'none, or comma-separated names (robot1,robot3)'),
    Option('host_leader', 'bool', True,
           'run the virtual leader here (and in lockstep the clock)'),
    Option('host_checker', 'bool', True, 'run the checker here'),
    Option('output', 'string', '', 'record a bag here: the recorder runs in this process '
           '("": no recorder)'),
    Option('threads', 'int', 0, 'threads of the multi-threaded executor (0: one per core)',
           minimum=0, maximum=256))

FOXGLOVE_BRIDGE = (
    Option('port', 'int', 8765, 'WebSocket port (0: any free port)', minimum=0,
           maximum=65535),
    Option('address', 'string', '127.0.0.1',
           'address to listen on (0.0.0.0: every interface)'),
    Option('topics_regex', 'string', '.*', 'forward only the topics matching this regex',
           regex=True),
    Option('discovery_period', 'double', 1.0, 'look for new topics this often', unit='s',
           minimum=0.05, maximum=60.0),
    Option('latched_depth', 'int', 64,
           'messages kept per transient-local topic (for late clients)', minimum=1,
           maximum=100000),
    Option('message_backlog', 'int', 1024,
           'messages queued per slow client before the oldest are dropped', minimum=1,
           maximum=1000000))

#: Every node's table, by node name (the order of docs/reference.md).
TABLES: Dict[str, Tuple[Option, ...]] = {
    'virtual_leader': VIRTUAL_LEADER, 'robot_sim': ROBOT_SIM,
    'follower_controller': FOLLOWER_CONTROLLER, 'checker': CHECKER,
    'lockstep_clock': LOCKSTEP_CLOCK, 'recorder': RECORDER, 'replay': REPLAY,
    'formation': FORMATION, 'foxglove_bridge': FOXGLOVE_BRIDGE}

#: Every node option name (what ``-p NAME:=VALUE`` and a params file's ``/**`` may hold).
NODE_OPTIONS = frozenset(o.name for table in TABLES.values() for o in table + PROCESS)


# --- rendering ----------------------------------------------------------------------------------
def _number(value: Optional[float], unit: str = '') -> str:
    if value is None:
        return ''
    if abs(value) == 4.0 * math.pi:
        return f'{"-" if value < 0 else ""}4 pi'
    if unit == 'bytes' and value >= 1 << 20:
        for prefix, power in (('TiB', 40), ('GiB', 30), ('MiB', 20)):
            if int(value) % (1 << power) == 0:
                return f'{int(value) >> power} {prefix}'
    return f'{value:g}'.replace('e+0', 'e').replace('e+', 'e')


def shown_default(option: Option) -> str:
    """The default as ``--help`` and docs/reference.md show it."""
    if option.shown_default:
        return option.shown_default
    value = option.default
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return f'"{value}"' if not value else value
    if isinstance(value, list):
        return '[' + ', '.join(f'{v:g}' for v in value) + ']'
    unit = f' {option.unit}' if option.unit == 's' else ''
    return f'{_number(value, option.unit)}{unit}'


def allowed(option: Option) -> str:
    """The values allowed, in words: a range with its unit, the choices, or ''."""
    if option.choices:
        return ', '.join(option.choices)
    if option.minimum is not None:
        return _range_rule(option)
    if option.length is not None:
        return f'{option.length} numbers{_unit_words(option)}'
    return ''


def _nodes_of(option: Option) -> List[str]:
    return [name for name, options in TABLES.items() if any(o is option for o in options)]


def rows() -> List[Tuple[str, Option]]:
    """(the nodes that declare it, option) per distinct option, in table order; an option
    shared by several nodes (the same :class:`Option`) is one row."""
    out: List[Tuple[str, Option]] = []
    seen: List[Option] = []
    for options in list(TABLES.values()) + [PROCESS]:
        for option in options:
            if any(option is s for s in seen):
                continue
            seen.append(option)
            nodes = _nodes_of(option)
            out.append(('every node process' if not nodes else ', '.join(nodes), option))
    return out


def _run_time(option: Option) -> str:
    return '; settable at run time' if option.dynamic else ''


def _cell(text: str) -> str:
    """``text`` as Markdown shows it literally in a table cell: ``|`` would end the cell, ``*``
    start emphasis, ``<robot>`` be taken for an HTML tag."""
    for char, escaped in (('|', '\\|'), ('*', '\\*'), ('<', '&lt;'), ('>', '&gt;')):
        text = text.replace(char, escaped)
    return text


def markdown_table() -> str:
    """The node option table of docs/reference.md (``scripts/option_table.py`` puts it
    there)."""
    lines = ['| node | option | default | values | meaning |', '|---|---|---|---|---|']
    for nodes, option in rows():
        meaning = option.description + _run_time(option)
        lines.append(f'| {nodes} | `{option.name}` | {_cell(shown_default(option))} | '
                     f'{_cell(allowed(option))} | {_cell(meaning)} |')
    return '\n'.join(lines) + '\n'


def help_text(options: Sequence[Option], width: int = 96) -> str:
    """The options part of a node's ``--help``: name, default, values and description."""
    out = []
    for option in options:
        values = allowed(option)
        head = f'  {option.name} ({option.kind}, default {shown_default(option)}' + (
            f'; {values}' if values else '') + _run_time(option) + ')'
        out.append(head)
        out.append(textwrap.fill(option.description, width=width, initial_indent='      ',
                                 subsequent_indent='      '))
    return '\n'.join(out)
