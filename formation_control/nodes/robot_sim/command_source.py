"""Which ``cmd_vel`` messages ``robot_sim`` follows: a command with a bad field is refused (the
robot stops until a valid one); with ``cmd_vel_source:=answer`` a stamped command must answer
one of the robot's own odometry stamps (what follower_controller sends), anything else is
another publisher's, dropped and reported; other nodes and other message types on the topic
are named once."""
from __future__ import annotations

from typing import Set

from rclpy.node import Node

from formation_control.core.inputs.received import (command_problem, CommandOrigin, stamp_problem,
                                                    StateEcho)
from formation_control.core.config.scenario import RobotParams
from formation_control.core.inputs.stamps import NS_PER_S
from formation_control.nodes.plumbing.graph import node_of, UNKNOWN_NODE
from formation_control.nodes.plumbing.logs import OnceLogger


class CommandFilter:
    """The commands of robot ``name`` on ``node``'s ``cmd_vel`` (stamped or not); ``follow_any``
    takes every stamped command (``cmd_vel_source:=any`` in realtime)."""

    def __init__(self, node: Node, name: str, robot: RobotParams, echo: StateEcho,
                 warn: OnceLogger, stamped: bool, follow_any: bool) -> None:
        self.node = node
        self.name = name
        self.robot = robot
        self.echo = echo
        self.warn = warn
        self.stamped, self.follow_any = stamped, follow_any
        self.topic = node.resolve_topic_name('cmd_vel')
        self.dropped = {'refused': 0, 'foreign': 0}     # commands not applied, by reason
        self.foreign_nodes: Set[str] = set()
        self.publisher_count = -1          # at the last look at the publishers' infos
        self.unnamed = False               # a publisher of that look had no name yet

    def valid(self, v: float, omega: float) -> bool:
        """A command within the wheel limits' reach and finite; else refused and counted."""
        problem = command_problem(v, omega, self.robot.wheel_limit_linear_speed,
                                  self.robot.wheel_limit_angular_speed)
        if problem is not None:
            self.dropped['refused'] += 1
            self.warn.start('bad_cmd', f'{self.name}: refused cmd_vel v = {v}, omega = {omega} '
                            f'({problem}); the robot stops until a valid command')
            return False
        self.warn.clear('bad_cmd', f'{self.name}: valid cmd_vel again',
                        self.node.get_logger().info)
        return True

    def from_own_controller(self, stamp: int) -> bool:
        """A stamped command answers one of this robot's odometry stamps (``cmd_vel_source``
        answer): anything else is another publisher's, dropped and reported."""
        if stamp_problem(stamp) is not None:
            verdict = CommandOrigin.FOREIGN
        elif self.follow_any:
            return True
        else:
            verdict = self.echo.classify(stamp)
        if verdict is CommandOrigin.OWN:
            return True
        if verdict is CommandOrigin.REPEAT:
            return False        # answered already (a lockstep resend): the first one counts
        self.dropped['foreign'] += 1
        self.warn.start('foreign_cmd', f'{self.name}: dropped a cmd_vel that answers none of '
                        f'this robot\'s odometry (stamp {stamp / NS_PER_S:.9f} s): another '
                        f'publisher on {self.topic}; this robot follows its own controller '
                        'only (cmd_vel_source:=any to follow every publisher)')
        return False

    def check_publishers(self) -> None:
        """Name every other node publishing on the topic once, and a publisher of the other
        message type (its messages are never delivered here)."""
        # the count first: the publishers' infos (a Python object each, QoS and all) only when
        # it changed or a publisher was still unnamed (with 50 robots the infos every second
        # cost 6 % of the robot process)
        count = self.node.count_publishers(self.topic)
        if count == self.publisher_count and not self.unnamed:
            return
        self.publisher_count = count
        expected = 'geometry_msgs/msg/TwistStamped' if self.stamped else 'geometry_msgs/msg/Twist'
        infos = self.node.get_publishers_info_by_topic(self.topic)
        self.unnamed = any(info.node_name == UNKNOWN_NODE for info in infos)
        others = {info.topic_type for info in infos if info.topic_type != expected}
        nodes = {node_of(info) for info in infos
                 if info.node_name != UNKNOWN_NODE}     # not yet named: look again later
        own = f'{self.node.get_namespace().rstrip("/")}/follower_controller'
        answers_only = self.stamped and not self.follow_any
        for node in sorted(nodes - {own} - self.foreign_nodes):
            self.foreign_nodes.add(node)
            self.node.get_logger().warning(
                f'{self.name}: {node} publishes on {self.topic} too; this robot follows only '
                'commands that answer its odometry' if answers_only else
                f'{self.name}: {node} publishes on {self.topic} too; every publisher is followed')
        if others:
            self.warn.start('cmd_type', f'{self.name}: a publisher on {self.topic} sends '
                            f'{", ".join(sorted(others))}, but this robot expects {expected} '
                            f'(cmd_vel_stamped:={str(not self.stamped).lower()} to switch); '
                            'those messages are ignored')
        else:
            self.warn.clear('cmd_type')
