"""formation: every node of a formation in one process (an alternative to one process per node).

Builds the virtual leader, the checker, one robot_sim and one follower_controller per follower
(namespace /<name>), in lockstep the lockstep_clock and, when ``output`` is set, the recorder,
all from the same params file and ``-p`` options (they apply to every node that declares them:
``time_mode``, ``output``, ``summary_path``, ``run_duration``, ...), and spins them with one
executor (``executor:=single`` or ``multi``). With many followers on few cores this avoids one
Python interpreter and one DDS participant per node. Exits after the last lockstep step, or on
Ctrl-C / SIGTERM, with the checker's and recorder's status.
"""
from __future__ import annotations

import signal
import sys
from typing import Any, List, Optional

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, \
    SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from formation_control.core.errors import ParameterError
from formation_control.nodes.checker import Checker
from formation_control.nodes.common import (StartupError, declare, declare_scenario,
                                            print_help, scenario_of, StopRequest,
                                            wants_help)
from formation_control.nodes.follower_controller import FollowerController
from formation_control.nodes.lockstep_clock import LockstepClock
from formation_control.nodes.recorder import Recorder
from formation_control.nodes.robot_sim import RobotSim
from formation_control.nodes.virtual_leader import VirtualLeader


class FormationOptions(Node):
    """The process's own options (the nodes it builds read theirs from the same overrides)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('formation', **kwargs)
        declare_scenario(self)
        self.executor_kind = declare(self, 'executor', 'single',
                                     'single (one thread) or multi (a thread pool)')
        self.threads = declare(self, 'threads', 0,
                               'threads of the multi-threaded executor (0: one per core)', 0, 256)
        self.output = declare(self, 'output', '', 'record a bag here ("" = no recorder)')
        self.mode = declare(self, 'time_mode', 'realtime', 'realtime or lockstep')
        if self.executor_kind not in ('single', 'multi'):
            raise StartupError(f'executor = {self.executor_kind!r}: must be single or multi')
        self.scenario = scenario_of(self)


def build() -> List[Node]:
    """Every node of the formation, options node first."""
    options = FormationOptions()
    nodes: List[Node] = [options, Checker()]
    if options.output:
        nodes.append(Recorder())
    for name in options.scenario.follower_names:
        nodes.append(RobotSim(namespace=f'/{name}'))
        nodes.append(FollowerController(namespace=f'/{name}'))
    if options.mode == 'lockstep':
        nodes.append(LockstepClock())
    nodes.append(VirtualLeader())
    return nodes


def main(args: Optional[list] = None) -> None:
    argv = list(sys.argv if args is None else args)
    if wants_help(argv):
        print_help(FormationOptions, 'formation')
        return
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopRequest()
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    nodes: List[Node] = []
    code = 0
    try:
        nodes = build()
        options = nodes[0]
        assert isinstance(options, FormationOptions)
        executor = (MultiThreadedExecutor(num_threads=options.threads or None)
                    if options.executor_kind == 'multi' else SingleThreadedExecutor())
        for node in nodes:
            executor.add_node(node)
        clock = next((n for n in nodes if isinstance(n, LockstepClock)), None)
        options.get_logger().info(f'{len(nodes) - 1} nodes in one process, '
                                  f'{options.executor_kind}-threaded executor')
        while rclpy.ok() and stop.signal is None and not (clock is not None and clock.done):
            executor.spin_once(timeout_sec=0.1)
        executor.shutdown(timeout_sec=1.0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (StartupError, ParameterError) as exc:
        print(f'formation: invalid parameter: {exc}', file=sys.stderr)
        code = 2
    finally:
        try:
            for node in nodes:
                if isinstance(node, (Checker, Recorder)):
                    code = node.finish() or code
                node.destroy_node()
        finally:
            rclpy.try_shutdown()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    if code:
        sys.exit(code)


if __name__ == '__main__':
    main()
