"""The process runtime of every node: the Jazzy main(), executors, signals, ``--help``, the
teardown alarm."""
from __future__ import annotations

import ctypes
import faulthandler
import gc
import math
import signal
import sys
import textwrap
import threading
import time
from typing import Any, Callable, Dict, List, Optional

import rclpy
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.executors import (Executor, ExternalShutdownException, MultiThreadedExecutor,
                             SingleThreadedExecutor)
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from formation_control.core.hot_path.compiled import compile_after, wait_loaded
from formation_control.core.config.parser import SCHEMA
from formation_control.core.config.errors import ParameterError
from formation_control.nodes.plumbing.arguments import ArgumentError, checked_ros_args
from formation_control.core.config.schema import help_text, table_of
from formation_control.nodes.plumbing.declared_options import NodeOptions, StartupError
from formation_control.core.options.shared_options import PROCESS, ProcessOptions


#: How long the main loop lets the executor spin before it checks for a stop request [s].
SPIN_SLICE = 0.05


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


def print_help(node_class: Any, exe: str) -> None:
    """Usage, the node's docstring and its options (its typed options class
    ``node_class.OPTIONS``)."""
    doc = (sys.modules[node_class.__module__].__doc__ or '').strip()
    print(f'usage: ros2 run formation_control {exe} --ros-args --params-file CONFIG '
          '[-p NAME:=VALUE ...] [-r __ns:=/NAME]\n')
    print(doc + '\n')
    options = table_of(node_class.OPTIONS)
    if not any(option.name == 'executor' for option in options):
        options += PROCESS                  # what run() declares for a node of its own
    print('options (-p NAME:=VALUE):')
    print(help_text(options))
    print('  use_sim_time (bool, default false)\n      follow /clock (set by time_mode:=lockstep)')
    names = ', '.join(spec.name for spec in SCHEMA)
    print('\nscenario parameters (from the params file; read-only):')
    print(textwrap.fill(names, width=96, initial_indent='  ', subsequent_indent='  '))


def make_executor(kind: str, threads: int = 0) -> Any:
    """The executor ``kind`` names (the values of the ``executor`` option): rclpy's
    SingleThreadedExecutor, MultiThreadedExecutor, or its C++ EventsExecutor
    (rclpy.experimental; several times less CPU per callback)."""
    if kind == 'multi':
        return MultiThreadedExecutor(num_threads=threads or None)
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def declare_executor(node: Node) -> str:
    """Declare and check the process's ``executor`` option (default events)."""
    return NodeOptions(node, ProcessOptions).now.executor


def node_executor(node: Node) -> Any:
    """The executor a node's own process spins it with (its ``executor`` option)."""
    return make_executor(declare_executor(node))


def _spin_events(executor: Any, done: Future, failure: List[BaseException],
                 context: Any = None) -> None:
    """Spin the C++ events executor until ``done`` (or rclpy's shutdown); an exception goes
    into ``failure``, to be re-raised in the main thread, and ends ``done``."""
    try:
        while rclpy.ok(context=context) and not done.done():
            executor.spin_until_future_complete(done, timeout_sec=10 * SPIN_SLICE)
    except BaseException as exc:
        failure.append(exc)
        if not done.done():
            done.set_result(False)


def _remove_from(executor: Any, node: Any) -> None:
    """``node`` out of ``executor`` before it is destroyed: Jazzy's destroy_node of a node
    still added to an (events) executor can wait forever for its handle."""
    try:
        executor.remove_node(node)
    except Exception:  # noqa: BLE001 - already removed, or the executor gone
        pass


def _spin_in_thread(executor: Any, done: Future, check: Callable[[], None]) -> None:
    """The C++ events executor spins in a thread of its own until ``done``; this (main) thread
    runs ``check`` every SPIN_SLICE and so sees a signal at once. Spun from the main thread it
    sometimes never returned after a SIGINT while idle (3 of 20 robot_sim starts), as no
    Python code ran there to take the signal."""
    failure: List[BaseException] = []
    thread = threading.Thread(target=_spin_events, args=(executor, done, failure),
                              name='events_executor', daemon=True)
    thread.start()
    while thread.is_alive() and rclpy.ok() and not done.done():
        time.sleep(SPIN_SLICE)
        check()
    executor.wake()
    thread.join(timeout=5.0)
    if failure:
        raise failure[0]


class SpunApart:
    """Nodes on a C++ events executor of their own, in a thread of their own: a realtime
    control loop hosted beside monitoring nodes (the leader beside the checker and the
    recorder of 50 robots) is then not queued behind their backlog. Between them only the GIL
    is shared, which Python hands over every few milliseconds."""

    def __init__(self, nodes: List[Any], context: Any = None) -> None:
        from rclpy.experimental import EventsExecutor
        self.nodes = nodes
        self.executor = EventsExecutor(context=context)
        for node in nodes:
            self.executor.add_node(node)
        self.done = Future()
        self.failure: List[BaseException] = []
        self.thread = threading.Thread(
            target=_spin_events, args=(self.executor, self.done, self.failure, context),
            name='events_executor_apart', daemon=True)

    def close(self) -> None:
        """Stop spinning and take the nodes off the executor (they are destroyed with the
        others)."""
        if not self.done.done():
            self.done.set_result(True)
        self.executor.wake()
        if self.thread.is_alive():
            self.thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
        for node in self.nodes:
            _remove_from(self.executor, node)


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
              help_factory: Optional[Any] = None,
              executor_factory: Optional[Callable[[List[Any]], Executor]] = None,
              apart: Optional[Callable[[List[Any]], List[Any]]] = None) -> None:
    """The Jazzy ``main()`` for the nodes ``build()`` returns: init, spin them with one
    executor (``executor_factory(nodes)``, default single-threaded), clean shutdown on Ctrl-C,
    SIGTERM or external shutdown.

    ``--help`` prints the usage and the options of the node class ``help_factory``. A bad
    parameter at start-up ends the process with one line naming it and exit code 2.
    ``until(nodes)`` ends spinning when true; ``exit_code(node)`` (after spinning, per node)
    gives the process status, default 0. ``apart(nodes)``: those of them to spin on an events
    executor of their own (:class:`SpunApart`).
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
    side: Optional[SpunApart] = None
    code = 0
    try:
        nodes = build()
        # what start-up built (messages, tables, compiled kernels) lives as long as the
        # process: out of the collector's sight, a collection no longer walks it
        gc.freeze()
        if compile_after() == 0:
            # FORMATION_CONTROL_COMPILE_AFTER=0: the compiled hot paths loaded before spinning
            wait_loaded(120.0)
        executor = (executor_factory(nodes) if executor_factory is not None
                    else node_executor(nodes[0]))
        picked = apart(nodes) if apart is not None else []
        side = SpunApart(picked) if picked else None
        _spin(executor, nodes, stop, until, side)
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
        if side is not None:
            side.close()
        code = _teardown(executor, nodes, exit_code, code, previous)
    if code:
        sys.exit(code)


def _spin(executor: Any, nodes: List[Any], stop: StopRequest,
          until: Optional[Callable[[List[Any]], bool]], side: Optional[SpunApart] = None
          ) -> None:
    """Spin ``nodes`` on ``executor`` (those of ``side`` on its own) until a stop signal or
    ``until(nodes)``."""
    for node in nodes:
        if side is None or node not in side.nodes:
            executor.add_node(node)
    done = Future()
    if side is not None:
        side.thread.start()

    def check() -> None:
        if not done.done() and (stop.signal is not None or (side is not None and side.failure)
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
    if side is not None and side.failure:
        raise side.failure[0]


def _teardown(executor: Any, nodes: List[Any], exit_code: Optional[Callable[[Any], int]],
              code: int, previous: Dict[Any, Any]) -> int:
    """Shut the executor down, collect the nodes' exit status, destroy them, shut rclpy down
    and restore the signal handlers; the process's exit status."""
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
                _remove_from(executor, node)
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
        if armed:
            signal.alarm(0)           # the teardown returned: no alarm
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code


def run(node_factory: Callable[..., Any], args: Optional[List[str]] = None,
        exit_code: Optional[Callable[[Any], int]] = None,
        until: Optional[Callable[[Any], bool]] = None) -> None:
    """:func:`run_nodes` for one node: ``until(node)``, ``exit_code(node)``."""
    run_nodes(lambda: [node_factory()], args, exit_code,
              None if until is None else (lambda nodes: until(nodes[0])), node_factory)
