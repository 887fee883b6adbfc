"""What every node shares: scenario parameters with descriptors, the Jazzy main(), time modes,
message helpers. No maths here: that lives in :mod:`formation_control.core`."""
from __future__ import annotations

import ctypes
import faulthandler
import math
import signal
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Set, Tuple

import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Quaternion
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.executors import (Executor, ExternalShutdownException, MultiThreadedExecutor,
                             SingleThreadedExecutor)
from rclpy.task import Future
from rclpy.signals import SignalHandlerOptions
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from formation_control.core.stamps import NS_PER_S, from_ns, to_ns, yaw_of, yaw_quaternion
from formation_control.core.config import SCHEMA, scenario_from_parameters
from formation_control.core.errors import ParameterError
from formation_control.core.inputs import Episodes
from formation_control.core.params import Scenario
from formation_control.nodes.arguments import ArgumentError, checked_ros_args

TIME_MODES = ('realtime', 'lockstep')

#: State and commands: reliable, keep last 50 (at 100 Hz this is 0.5 s of slack for a slow
#: subscriber), in both time modes (see :func:`state_qos`).
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
#: Paths and configuration: reliable + transient local, late joiners get the last one.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /clock as the lockstep nodes listen to it: reliable, every tick.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)

#: realtime: how a control loop subscribes to the state it acts on (sensor-data style): best
#: effort, keep the last 5. Only the newest sample matters; a reliable reader would hold every
#: later sample back until a lost one is repaired, which on a lossy link took more than
#: leader_timeout (the followers stopped). It matches the reliable publishers; the checker and
#: the recorder stay reliable and see every message. Lockstep needs every sample: STATE_QOS.
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                         reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE)

#: How long the main loop lets the executor spin before it checks for a stop request [s].
SPIN_SLICE = 0.05

#: realtime defaults of qos_deadline and qos_liveliness_lease [s] (lockstep: 0 = none)
REALTIME_DEADLINE = 0.5
REALTIME_LEASE = 1.0

LEADER_POSE_TOPIC = '/formation/leader_pose'
LEADER_ODOM_TOPIC = '/formation/leader/odom'
LEADER_CMD_TOPIC = '/formation/leader/cmd_vel'
REFERENCE_PATH_TOPIC = '/formation/reference_path'
WORLD_FRAME = 'world'
#: The name the graph gives an endpoint discovered before the name of its node.
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


def formation_topics(followers: Sequence[str]) -> List[str]:
    """Every topic the formation of ``followers`` publishes (what the recorder records by
    default): the leader's, the markers, each follower's odom, cmd_vel, joint_states,
    wheel_commands, path and formation_error,
    /diagnostics, /clock, /tf and /tf_static."""
    return ([LEADER_POSE_TOPIC, LEADER_ODOM_TOPIC, LEADER_CMD_TOPIC, REFERENCE_PATH_TOPIC,
             '/formation/markers', '/diagnostics', '/clock', '/tf', '/tf_static']
            + [f'/{f}/{t}' for f in followers
               for t in ('odom', 'cmd_vel', 'joint_states', 'wheel_commands', 'path',
                         'formation_error')])


def missing_subscriptions(node: Node, followers: Sequence[str],
                          listeners: Sequence[str]) -> List[str]:
    """What is not yet wired up in the formation graph, as seen from ``node``.

    Every follower's controller must subscribe to the leader pose and its own ``odom``, its
    robot_sim to its ``cmd_vel``; every node in ``listeners`` (e.g. ``checker``, ``recorder``)
    to the state topics (leader odom and command, every follower's odom and cmd_vel; a
    recorder also to the leader pose and the joint states). Returns ``node <- topic`` items.
    """
    def subscribers(topic: str) -> Set[str]:
        names = set()
        for info in node.get_subscriptions_info_by_topic(topic):
            ns = info.node_namespace.rstrip('/')
            names.update({info.node_name, f'{ns}/{info.node_name}'})
        return names

    need: List[Tuple[str, str]] = []
    for f in followers:
        need += [(f'/{f}/follower_controller', LEADER_POSE_TOPIC),
                 (f'/{f}/follower_controller', f'/{f}/odom'),
                 (f'/{f}/robot_sim', f'/{f}/cmd_vel')]
    state = [LEADER_ODOM_TOPIC, LEADER_CMD_TOPIC] + [
        f'/{f}/{t}' for f in followers for t in ('odom', 'cmd_vel')]
    recorded = state + [LEADER_POSE_TOPIC] + [f'/{f}/joint_states' for f in followers]
    for listener in listeners:
        need += [(listener, t) for t in (recorded if 'recorder' in listener else state)]
    cache: Dict[str, Set[str]] = {}
    missing = []
    for who, topic in need:
        if topic not in cache:
            cache[topic] = subscribers(topic)
        if who not in cache[topic]:
            missing.append(f'{who} <- {topic}')
    return missing


def declare_serialized_publish(node: Node) -> bool:
    """The ``serialized_publish`` option: publish the per-step messages (odometry, TF, joint
    states, commands, the leader pose) as CDR bytes packed by :mod:`formation_control.nodes.cdr`
    (true, 3-5x cheaper a message) or as rclpy message objects (false: the earlier path, kept
    for comparison; the content is the same)."""
    return bool(declare(node, 'serialized_publish', True, 'publish the per-step messages as '
                        'CDR bytes packed here (false: rclpy message objects, the same '
                        'content, 3-5x the CPU per message)'))


class StartupError(Exception):
    """A node cannot start: the message names the parameter and why."""


#: Every node option declared through :func:`declare` in this process, for ``--help``.
DECLARED: List[Dict[str, Any]] = []


def declare(node: Node, name: str, default: Any, description: str,
            minimum: Optional[float] = None, maximum: Optional[float] = None,
            read_only: bool = False) -> Any:
    """Declare a node option with a descriptor (and range); return its checked value.

    A float option also accepts an integer value (``-p run_duration:=5``), as a user expects;
    a value of the wrong type or out of range raises :class:`StartupError` naming the option.
    """
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    is_float = isinstance(default, float)
    numeric = isinstance(default, (int, float)) and not isinstance(default, bool)
    if numeric and minimum is not None and maximum is not None:
        if is_float:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(minimum), to_value=float(maximum), step=0.0)]
        else:
            descriptor.integer_range = [IntegerRange(from_value=int(minimum),
                                                     to_value=int(maximum), step=1)]
    DECLARED.append({'name': name, 'default': default, 'description': description,
                     'minimum': minimum, 'maximum': maximum})
    if not is_float:
        return node.declare_parameter(name, default, descriptor).value
    descriptor.dynamic_typing = True
    value = node.declare_parameter(name, default, descriptor).value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise StartupError(f'{name} = {value!r}: must be a number')
    value = float(value)
    if not math.isfinite(value) or (minimum is not None and value < minimum) or (
            maximum is not None and value > maximum):
        raise StartupError(f'{name} = {value!r}: must be a finite number in '
                           f'[{minimum}, {maximum}]')
    return value


def declare_scenario(node: Node) -> None:
    """Declare every scenario parameter of :data:`SCHEMA` (unset ones stay NOT_SET)."""
    for spec in SCHEMA:
        descriptor = ParameterDescriptor(description=spec.description, dynamic_typing=True,
                                         read_only=True)
        if spec.kind == 'double' and spec.minimum is not None and spec.maximum is not None:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=spec.minimum, to_value=spec.maximum, step=0.0)]
        node.declare_parameter(spec.name, None, descriptor)


def scenario_of(node: Node) -> Scenario:
    """The node's scenario parameters, validated by the one core parser."""
    values: Dict[str, Any] = {}
    for spec in SCHEMA:
        param = node.get_parameter(spec.name)
        value = None if param.type_ == Parameter.Type.NOT_SET else param.value
        if value is not None and not isinstance(value, (str, bool, int, float)):
            value = list(value)
        values[spec.name] = value
    return scenario_from_parameters(values)


def time_mode_of(node: Node) -> str:
    """Declare and check ``time_mode``; lockstep switches ``use_sim_time`` on."""
    mode = declare(node, 'time_mode', 'realtime', 'realtime (wall clock, timers at 1/tau) or '
                   'lockstep (/clock advanced by lockstep_clock when every robot reported)')
    if mode not in TIME_MODES:
        raise StartupError(f'time_mode = {mode!r}: must be one of {", ".join(TIME_MODES)}')
    if mode == 'lockstep' and not node.get_parameter('use_sim_time').value:
        node.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
    return str(mode)


#: lockstep: what state publishers offer, for now the realtime profile. A reliable writer drops
#: what a slow reader has not acknowledged once its history is full (two lockstep runs at once
#: on 2 cores once lost 31 commands of one robot in the bag); a depth of 1000 made realtime runs
#: drift and lockstep nodes hang at shutdown on a loaded machine.
LOCKSTEP_STATE_QOS = STATE_QOS


def state_qos(mode: str) -> QoSProfile:
    """What state publishers offer (and lockstep readers ask for) in time mode ``mode``."""
    return LOCKSTEP_STATE_QOS if mode == 'lockstep' else STATE_QOS


def control_qos(mode: str) -> QoSProfile:
    """What a control loop subscribes to state with: CONTROL_QOS in realtime, else the lockstep
    state profile."""
    return CONTROL_QOS if mode == 'realtime' else LOCKSTEP_STATE_QOS


def declare_qos_monitoring(node: Node, mode: str) -> Tuple[float, float]:
    """Declare ``qos_deadline`` and ``qos_liveliness_lease`` [s]: (deadline, lease), 0 = none.

    -1 (the default) means 0.5 s and 1.0 s in realtime and none in lockstep (a lockstep run may
    pause for a slow node; wall-clock deadlines mean nothing there).
    """
    deadline = declare(node, 'qos_deadline', -1.0,
                       'state topics: DDS deadline offered by publishers and requested by the '
                       f'checker [s] (-1: {REALTIME_DEADLINE} s in realtime, none in lockstep; '
                       '0: none)', -1.0, 3600.0)
    lease = declare(node, 'qos_liveliness_lease', -1.0,
                    'state topics: DDS liveliness lease (automatic) [s] (-1: '
                    f'{REALTIME_LEASE} s in realtime, none in lockstep; 0: none)', -1.0, 3600.0)
    realtime = mode == 'realtime'
    if deadline < 0:
        deadline = REALTIME_DEADLINE if realtime else 0.0
    if lease < 0:
        lease = REALTIME_LEASE if realtime else 0.0
    return float(deadline), float(lease)


def with_monitoring(profile: QoSProfile, deadline: float, lease: float) -> QoSProfile:
    """``profile`` with a DDS deadline and an automatic liveliness lease [s] (0 = none).

    A publisher offering them matches every subscriber (offered <= requested); a subscriber
    requesting them matches only publishers that offer at least as much.
    """
    out = QoSProfile(history=profile.history, depth=profile.depth,
                     reliability=profile.reliability, durability=profile.durability)
    if deadline > 0:
        out.deadline = Duration(nanoseconds=int(deadline * NS_PER_S))
    if lease > 0:
        out.liveliness = LivelinessPolicy.AUTOMATIC
        out.liveliness_lease_duration = Duration(nanoseconds=int(lease * NS_PER_S))
    return out


def ns_to_step(stamp_ns: int, tau_ns: int) -> int:
    """Step index k of a stamp t_k = k tau [ns]."""
    return int(round(stamp_ns / tau_ns))


def stamp_ns(stamp: TimeMsg) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return to_ns(stamp.sec, stamp.nanosec)


def time_msg(ns: int) -> TimeMsg:
    """Integer nanoseconds -> builtin_interfaces/Time."""
    sec, nanosec = from_ns(ns)
    return TimeMsg(sec=sec, nanosec=nanosec)


def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Rotation about z by ``yaw`` [rad]."""
    qz, qw = yaw_quaternion(yaw)
    return Quaternion(x=0.0, y=0.0, z=qz, w=qw)


def quaternion_to_yaw(q: Quaternion) -> float:
    """Yaw [rad] in (-pi, pi] of a quaternion (any roll/pitch ignored)."""
    return yaw_of(q.x, q.y, q.z, q.w)


def finite(*values: float) -> bool:
    """True when every value is a finite float."""
    return all(math.isfinite(v) for v in values)


def plausible_quaternion_values(qx: float, qy: float, qz: float, qw: float) -> bool:
    """Finite and of unit norm within 1e-3."""
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    return finite(qx, qy, qz, qw) and abs(norm - 1.0) < 1e-3


def emit(log: Callable[[str], Any], message: str) -> None:
    """Call a logger method (``logger.info`` ...) from a line of its own per severity.

    rclpy keys its log-call context by the calling line and refuses a second severity from
    the same line (``ValueError: Logger severity cannot be changed between calls``).
    """
    kind = getattr(log, '__name__', '')
    if kind == 'debug':
        log(message)
    elif kind == 'info':
        log(message)
    elif kind in ('warning', 'warn'):
        log(message)
    elif kind == 'error':
        log(message)
    elif kind == 'fatal':
        log(message)
    else:
        log(message)


class OnceLogger:
    """Log a condition once when it starts; log again only after it has been clear for
    ``quiet`` seconds (:class:`formation_control.core.inputs.Episodes`): good and bad input
    interleaved (a foreign publisher beside a good one) give one line per episode, not one per
    message. The closing line says how often the condition was seen."""

    def __init__(self, log: Callable[[str], Any], quiet: float = 1.0) -> None:
        self._log = log
        self.episodes = Episodes(quiet=quiet)

    def start(self, key: str, message: str) -> bool:
        """The condition ``key`` holds: log ``message`` if this starts an episode."""
        if not self.episodes.seen(key):
            return False
        emit(self._log, message)
        return True

    def clear(self, key: str, message: Optional[str] = None,
              log: Optional[Callable[[str], Any]] = None) -> None:
        """The condition ``key`` does not hold: log ``message`` (with ``log`` or the default)
        if this ends its episode."""
        episode = self.episodes.clear(key)
        if episode is not None and message:
            seen = (f' (seen {episode.count} times over {episode.last - episode.start:.1f} s)'
                    if episode.count > 1 else '')
            emit(log or self._log, message + seen)

    def count(self, key: str) -> int:
        """How often ``key`` was seen in all."""
        return self.episodes.total.get(key, 0)


class StopRequest:
    """SIGINT/SIGTERM set a flag that the spin loop checks: no exception is thrown into
    whatever C++ call the signal interrupts (a KeyboardInterrupt inside rclpy's take becomes
    a RuntimeError), and the node ends within one spin timeout."""

    def __init__(self) -> None:
        self.signal: Optional[int] = None

    def __call__(self, signum: int, frame: Any) -> None:
        self.signal = signum


def wants_help(argv: List[str]) -> bool:
    """``-h``/``--help`` among the non-ROS arguments."""
    plain = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    return any(a in ('-h', '--help') for a in plain[1:])


def _example_config() -> Optional[str]:
    """The installed Example 2 params file (what --help instantiates the node with)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        share = Path(get_package_share_directory('formation_control'))
    except Exception:  # not installed: the source tree
        share = Path(__file__).resolve().parents[2]
    path = share / 'config' / 'example2_pentagon.yaml'
    return str(path) if path.is_file() else None


def print_help(node_factory: Callable[..., Any], exe: str) -> None:
    """Usage, the node's docstring and every option it declares, with default and range."""
    doc = (sys.modules[node_factory.__module__].__doc__ or '').strip()
    print(f'usage: ros2 run formation_control {exe} --ros-args --params-file CONFIG '
          '[-p NAME:=VALUE ...] [-r __ns:=/NAME]\n')
    print(doc + '\n')
    DECLARED.clear()
    config = _example_config()
    context = rclpy.Context()
    with tempfile.TemporaryDirectory() as tmp:
        ros_args = ['--ros-args', '--log-level', 'fatal', '-p', f'output:={tmp}/bag',
                    '-r', '__ns:=/robot1']
        if config:
            ros_args += ['--params-file', config]
        rclpy.init(args=[exe] + ros_args, context=context)
        try:
            node = node_factory(context=context)
            if not node.has_parameter('executor'):
                declare_executor(node)        # what run() declares for a node of its own
            node.destroy_node()
        except Exception:  # the options declared before the failure are still listed
            pass
        finally:
            rclpy.try_shutdown(context=context)
    print('options (-p NAME:=VALUE):')
    for opt in DECLARED:
        limits = ''
        if opt['minimum'] is not None and opt['maximum'] is not None:
            limits = f", range [{opt['minimum']:g}, {opt['maximum']:g}]"
        print(f"  {opt['name']} (default {opt['default']!r}{limits})\n      "
              f"{opt['description']}")
    print('  use_sim_time (default False): follow /clock (set by time_mode:=lockstep)')
    names = ', '.join(spec.name for spec in SCHEMA)
    print('\nscenario parameters (from the params file; read-only):')
    print(textwrap.fill(names, width=96, initial_indent='  ', subsequent_indent='  '))


#: What ``executor`` may name: rclpy's SingleThreadedExecutor, MultiThreadedExecutor, or its C++
#: EventsExecutor (rclpy.experimental; several times less CPU per callback).
EXECUTORS = ('events', 'single', 'multi')


def make_executor(kind: str, threads: int = 0) -> Any:
    """The executor ``kind`` names (see :data:`EXECUTORS`)."""
    if kind == 'multi':
        return MultiThreadedExecutor(num_threads=threads or None)
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def declare_executor(node: Node) -> str:
    """Declare and check the ``executor`` option (default events)."""
    kind = declare(node, 'executor', 'events',
                   "events (rclpy's C++ events executor, the cheapest), single (rclpy's "
                   'single-threaded executor) or multi (a thread pool)')
    if kind not in EXECUTORS:
        raise StartupError(f'executor = {kind!r}: must be one of {", ".join(EXECUTORS)}')
    return str(kind)


def node_executor(node: Node) -> Any:
    """The executor a node's own process spins it with (its ``executor`` option)."""
    return make_executor(declare_executor(node))


def _spin_in_thread(executor: Any, done: Future, check: Callable[[], None]) -> None:
    """The C++ events executor spins in a thread of its own until ``done``; this (main) thread
    runs ``check`` every SPIN_SLICE and so sees a signal at once. Spun from the main thread it
    sometimes never returned after a SIGINT while idle (3 of 20 robot_sim starts), as no
    Python code ran there to take the signal."""
    failure: List[BaseException] = []

    def spin() -> None:
        try:
            while rclpy.ok() and not done.done():
                executor.spin_until_future_complete(done, timeout_sec=10 * SPIN_SLICE)
        except BaseException as exc:     # re-raised in the main thread
            failure.append(exc)
            if not done.done():
                done.set_result(False)
    thread = threading.Thread(target=spin, name='events_executor', daemon=True)
    thread.start()
    while thread.is_alive() and rclpy.ok() and not done.done():
        time.sleep(SPIN_SLICE)
        check()
    executor.wake()
    thread.join(timeout=5.0)
    if failure:
        raise failure[0]


#: Seconds the teardown (destroy_node, rclpy shutdown) may take once everything is saved.
SHUTDOWN_GRACE = 5.0


#: The exit status of a process its teardown alarm ended (SIGALRM's number: the alarm calls
#: ``_exit(signal number)``).
TEARDOWN_ALARM_STATUS = int(signal.SIGALRM)


def arm_teardown_alarm(seconds: float) -> bool:
    """End the process with exit status :data:`TEARDOWN_ALARM_STATUS` if the teardown still
    runs after ``seconds``. Everything is saved before the teardown; what can hang there is
    rclpy's ``destroy_node``, waiting in C++ with the GIL held for a handle the events executor
    still holds, so nothing in Python (a timer thread, a Python signal handler) could end it.
    libc's ``_exit`` itself is installed as the C handler of SIGALRM: it needs no GIL, and the
    process exits normally (a death by the signal would make bash print "Alarm clock" with
    the command line). Only in the main thread; returns whether it was armed."""
    if threading.current_thread() is not threading.main_thread():
        return False
    libc = ctypes.CDLL(None)
    libc.signal.argtypes = [ctypes.c_int, ctypes.c_void_p]
    libc.signal.restype = ctypes.c_void_p
    libc.signal(int(signal.SIGALRM), ctypes.cast(libc._exit, ctypes.c_void_p).value)
    libc.alarm(max(1, int(math.ceil(seconds))))
    return True


def run_nodes(build: Callable[[], List[Any]], args: Optional[List[str]] = None,
              exit_code: Optional[Callable[[Any], int]] = None,
              until: Optional[Callable[[List[Any]], bool]] = None,
              help_factory: Optional[Callable[..., Any]] = None,
              executor_factory: Optional[Callable[[List[Any]], Executor]] = None) -> None:
    """The Jazzy ``main()`` for the nodes ``build()`` returns: init, spin them with one
    executor (``executor_factory(nodes)``, default single-threaded), clean shutdown on Ctrl-C,
    SIGTERM or external shutdown.

    ``--help`` prints the usage and the options of ``help_factory``. A bad parameter at
    start-up ends the process with one line naming it and exit code 2. ``until(nodes)`` ends
    spinning when true; ``exit_code(node)`` (after spinning, per node) gives the process
    status, default 0.
    """
    argv = list(sys.argv if args is None else args)
    exe = (argv[0] if argv else 'node').rsplit('/', 1)[-1]
    if wants_help(argv) and help_factory is not None:
        print_help(help_factory, exe)
        return
    # Our own SIGINT/SIGTERM handling (rclpy's would shut the context down first): the nodes
    # can still log their summaries to /rosout and publish a last message while they stop. A
    # shell starts background jobs with SIGINT ignored; a node must still stop on Ctrl-C.
    try:
        argv = checked_ros_args(argv)
    except ArgumentError as exc:
        print(f'{exe}: invalid argument: {exc}', file=sys.stderr)
        sys.exit(2)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    # SIGUSR1 dumps every thread's Python stack to stderr (what a hung node is doing).
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    stop = StopRequest()
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    nodes: List[Any] = []
    executor: Optional[Executor] = None
    code = 0
    try:
        nodes = build()
        executor = (executor_factory(nodes) if executor_factory is not None
                    else node_executor(nodes[0]))
        for node in nodes:
            executor.add_node(node)
        done = Future()

        def check() -> None:
            if not done.done() and (stop.signal is not None
                                    or (until is not None and until(nodes))):
                done.set_result(True)
        if isinstance(executor, Executor):
            # rclpy's Python executors: one callback per spin_once, then the checks (their
            # spin_until_future_complete costs more per callback)
            while rclpy.ok() and not done.done():
                executor.spin_once(timeout_sec=SPIN_SLICE)
                check()
        else:
            _spin_in_thread(executor, done, check)
        if stop.signal is not None:
            nodes[0].get_logger().info(f'{signal.Signals(stop.signal).name}: shutting down')
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (StartupError, ParameterError, ParameterException, InvalidParameterValueException,
            InvalidParameterTypeException) as exc:
        print(f'{exe}: invalid parameter: {exc}', file=sys.stderr)
        code = 2
    except Exception:
        if rclpy.ok():
            raise
        # Ctrl-C arrived while the node was being built: the context is gone, nothing to do.
    finally:
        armed = False
        try:
            if executor is not None:
                executor.shutdown(timeout_sec=1.0)
            for node in nodes:
                if exit_code is not None:
                    code = exit_code(node) or code
            # every summary is written and every bag closed: from here on nothing is lost, so
            # a teardown that hangs ends the process (status 14, which run_formation.sh
            # reports as a warning) instead of waiting for a SIGKILL. Only for a clean exit:
            # a failing one must not turn into a warning.
            armed = code == 0 and arm_teardown_alarm(SHUTDOWN_GRACE)
            for node in nodes:
                if executor is not None:
                    # out of the executor first: Jazzy's destroy_node of a node still added
                    # to an (events) executor can wait forever for its handle
                    try:
                        executor.remove_node(node)
                    except Exception:  # noqa: BLE001 - already removed, or the executor gone
                        pass
                node.destroy_node()
        finally:
            rclpy.try_shutdown()
            if armed:
                signal.alarm(0)           # the teardown returned: no alarm
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    if code:
        sys.exit(code)


def run(node_factory: Callable[..., Any], args: Optional[List[str]] = None,
        exit_code: Optional[Callable[[Any], int]] = None,
        until: Optional[Callable[[Any], bool]] = None) -> None:
    """:func:`run_nodes` for one node: ``until(node)``, ``exit_code(node)``."""
    run_nodes(lambda: [node_factory()], args, exit_code,
              None if until is None else (lambda nodes: until(nodes[0])), node_factory)
