"""formation: every node of a formation in one process (an alternative to one process per node).

Builds the virtual leader, the checker, one robot_sim and one follower_controller per follower
(namespace /<name>), in lockstep the lockstep_clock and, when ``output`` is set, the recorder,
all from the same params file and ``-p`` options (they apply to every node that declares them:
``time_mode``, ``output``, ``summary_path``, ``run_duration``, ...), and spins them with one
executor (``executor:=events``, the default, ``single`` or ``multi``). With many followers on
few cores this avoids one Python interpreter and one DDS participant per node. Exits after the
last lockstep step, or on Ctrl-C / SIGTERM, with the checker's and recorder's status.

Hosts apart: ``host_followers``, ``host_leader`` and ``host_checker`` pick the part of the
formation this process runs, so that each machine (or network namespace, see
``scripts/netns_formation.sh``) runs its own share in one process: e.g. a ground station with
``host_followers:=none`` (leader, checker, recorder) and one process per robot computer with
``host_leader:=false -p host_checker:=false -p host_followers:=robot1,robot2``.
"""
from __future__ import annotations

import time
from typing import Any, List, Optional, Sequence

from rclpy.executors import Executor
from rclpy.node import Node

from formation_control.core.time_mode import time_mode
from formation_control.core.options.one_process_options import OneProcessOptions
from formation_control.core.options.shared_options import ProcessOptions
from formation_control.nodes.checker.checker import Checker
from formation_control.nodes.follower.follower_controller import FollowerController
from formation_control.nodes.lockstep_clock.lockstep_clock import LockstepClock
from formation_control.nodes.plumbing.declared_options import (NodeOptions, scenario_and_options,
                                                               scenario_of, StartupError)
from formation_control.nodes.recording.recorder import Recorder
from formation_control.nodes.robot_sim.robot_sim import RobotSim
from formation_control.nodes.plumbing.runtime import make_executor, run_nodes
from formation_control.nodes.one_process.shared_subscriptions import (recorder_tap,
                                                                      share_leader_pose,
                                                                      share_time_source)
from formation_control.nodes.leader.virtual_leader import VirtualLeader


class FormationOptions(Node):
    """The process's own options (the nodes it builds read theirs from the same overrides)."""

    OPTIONS = OneProcessOptions

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('formation', **kwargs)
        self.options = scenario_and_options(self, self.OPTIONS)
        self.executor_kind = NodeOptions(self, ProcessOptions).now.executor
        self.threads = self.options.now.threads
        self.output = self.options.now.output
        self.mode = time_mode(self.options.now.time_mode)
        hosted = self.options.now.host_followers
        self.host_leader = self.options.now.host_leader
        self.host_checker = self.options.now.host_checker
        self.scenario = scenario_of(self)
        self.followers = hosted_followers(hosted, self.scenario.follower_names)
        self.clock: Optional[LockstepClock] = None     # set by build() when it runs here
        #: followers beyond the first that take the leader pose through its subscription
        self.shared_leader_pose = 0


def hosted_followers(spec: str, followers: Sequence[str]) -> List[str]:
    """The followers named by ``host_followers`` (all, none, or a comma list), config order.

    Raises :class:`StartupError` for a name that is not a follower of the scenario.
    """
    spec = spec.strip()
    if spec == 'all':
        return list(followers)
    if spec in ('none', ''):
        return []
    names = [n.strip() for n in spec.split(',') if n.strip()]
    unknown = [n for n in names if n not in followers]
    if unknown:
        raise StartupError(f'host_followers = {spec!r}: {", ".join(unknown)} not a follower of '
                           f'the scenario ({", ".join(followers) or "none"})')
    return [n for n in followers if n in names]


def build() -> List[Node]:
    """Every node of the formation, options node first."""
    options = FormationOptions()
    if not (options.followers or options.host_leader or options.host_checker or options.output):
        raise StartupError('nothing to run here: host_followers = none, host_leader and '
                           'host_checker false, and no output')
    nodes: List[Node] = [options]
    checker = Checker() if options.host_checker else None
    if checker is not None:
        nodes.append(checker)
    if options.output:
        nodes.append(Recorder(tap=recorder_tap(checker)))
    for name in options.followers:
        nodes.append(RobotSim(namespace=f'/{name}'))
        nodes.append(FollowerController(namespace=f'/{name}'))
    if options.host_leader:
        if options.mode.stepped:
            options.clock = LockstepClock()
            nodes.append(options.clock)
        nodes.append(VirtualLeader())
    share_time_source(nodes)
    options.shared_leader_pose = share_leader_pose(nodes)
    return nodes


def _executor(nodes: List[Node]) -> Executor:
    options = nodes[0]
    assert isinstance(options, FormationOptions)
    names = ', '.join(n.get_fully_qualified_name() for n in nodes[1:])
    apart = _apart(nodes)
    options.get_logger().info(f'{len(nodes) - 1} nodes in one process ({names}), '
                              f'{options.executor_kind} executor'
                              + (f'; {options.shared_leader_pose + 1} followers take the '
                                 'leader pose through one subscription'
                                 if options.shared_leader_pose else '')
                              + (f'; {", ".join(n.get_fully_qualified_name() for n in apart)} '
                                 'on one of its own' if apart else ''))
    executor: Executor = make_executor(options.executor_kind, options.threads)
    return executor


def _apart(nodes: List[Node]) -> List[Node]:
    """realtime on the events executor, a ground station (no followers here): the virtual
    leader on an executor of its own when the checker or the recorder share the process.
    With 50 robots their queue is full, and behind it the leader's 100 Hz timer ran 13-21
    times a second: the followers' formation error doubled. Not with followers in the process
    (--single-process): there everything slows down together, and a leader apart cost the
    robots 9-30 % of their rate for the same formation error (measured)."""
    options = nodes[0]
    assert isinstance(options, FormationOptions)
    leaders: List[Node] = [n for n in nodes if isinstance(n, VirtualLeader)]
    if (options.mode.stepped or options.executor_kind != 'events' or options.followers
            or len(nodes) <= 2):
        return []
    return leaders


#: lockstep: after the last step, the process ends once its recorder has taken nothing for this
#: long [s] of wall time: the messages of the last step still on their way (the checker's last
#: formation_error, the last commands) are in the bag on every run. One process per node gets
#: the same from run_formation.sh, which stops the checker and the recorder 1 s after the rest.
DRAIN_QUIET = 0.3
#: ... and at most this long after the last step [s].
DRAIN_LIMIT = 3.0


class LockstepEnd:
    """``until`` of a lockstep run in one process: the clock's last step, then the recorder
    quiet for DRAIN_QUIET (at most DRAIN_LIMIT). Without a clock here, never."""

    def __init__(self) -> None:
        self.done_at: Optional[float] = None
        self.received = -1
        self.quiet_since = 0.0

    def __call__(self, nodes: List[Node]) -> bool:
        clock = nodes[0].clock if isinstance(nodes[0], FormationOptions) else None
        if clock is None or not clock.done:
            return False
        now = time.monotonic()
        if self.done_at is None:
            self.done_at = now
        received = sum(sum(n.received.values()) for n in nodes if isinstance(n, Recorder))
        if received != self.received:
            self.received, self.quiet_since = received, now
        return now - self.quiet_since >= DRAIN_QUIET or now - self.done_at >= DRAIN_LIMIT


def _finish(node: Node) -> int:
    """The checker's and the recorder's exit status (summary written, bag closed); 1 when the
    lockstep clock gave up waiting for the graph."""
    if isinstance(node, LockstepClock):
        return 1 if node.failed else 0
    return node.finish() if isinstance(node, (Checker, Recorder)) else 0


def main(args: Optional[List[str]] = None) -> None:
    run_nodes(build, args, exit_code=_finish, until=LockstepEnd(),
              help_factory=FormationOptions, executor_factory=_executor, apart=_apart)


if __name__ == '__main__':
    main()
