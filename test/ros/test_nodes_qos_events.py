"""DDS deadline and liveliness events reach the checker's log, /diagnostics and summary: a robot
whose publisher is there but silent (deadline missed), a robot_sim process that hangs (SIGSTOP:
its liveliness lease runs out) and comes back, a publisher offering no deadline (an
incompatible QoS, named in an error), and commands that come late after their state."""
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from formation_control.nodes.checker.checker import Checker
from formation_control.nodes.plumbing.qos import STATE_QOS, with_monitoring
from bag_helpers import command_cdr
from formation_control.presentation.checker_line import checker_line
from messages import odometry_cdr
from ros_helpers import destroy, new_context, overrides, spin_for, spin_until

EX2 = Path(__file__).resolve().parents[2] / 'config' / 'example2_pentagon.yaml'


class Diagnostics(Node):
    def __init__(self, **kwargs):
        super().__init__('diag_listener', **kwargs)
        self.last = {}
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on, 10)

    def _on(self, msg):
        for status in msg.status:
            self.last[status.hardware_id] = status


def _checker(ctx, config=EX2, **extra):
    params = dict(time_mode='realtime', qos_deadline=0.2, qos_liveliness_lease=0.5,
                  diagnostics_period=0.1)
    params.update(extra)
    return Checker(context=ctx, parameter_overrides=overrides(config, **params))


def test_silent_publisher_misses_the_deadline_and_turns_diagnostics_warn():
    ctx = new_context()
    checker = _checker(ctx)
    source = Node('robot_sim', namespace='/robot1', context=ctx)   # stands in for robot1's sim
    pub = source.create_publisher(Odometry, '/robot1/odom', with_monitoring(STATE_QOS, 0.2, 0.5))
    diag = Diagnostics(context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    for node in (checker, source, diag):
        executor.add_node(node)
    timer = source.create_timer(0.02, lambda: pub.publish(Odometry()))
    watch = checker.robots['robot1']
    try:
        assert spin_until(executor, lambda: '/robot1/odom' in watch.heard, 10.0)
        spin_for(executor, 0.5)
        assert watch.deadline_misses == 0 and not watch.silent
        timer.cancel()                              # the node stalls; its publisher stays
        assert spin_until(executor, lambda: watch.silent == {'/robot1/odom'}, 3.0)
        assert watch.deadline_misses == 1            # one episode, not one per period
        assert spin_until(executor, lambda: diag.last.get('robot1') is not None and
                          diag.last['robot1'].level == DiagnosticStatus.WARN, 3.0)
        assert 'deadline' in diag.last['robot1'].message
        timer.reset()                               # it comes back
        assert spin_until(executor, lambda: not watch.silent, 3.0)
        assert spin_until(executor, lambda: diag.last['robot1'].level == DiagnosticStatus.OK,
                          3.0)
        assert checker.summary()['robots']['robot1']['deadline_misses'] == 1
        # a publisher that goes away (node stopped) is not a deadline fault
        timer.cancel()
        source.destroy_publisher(pub)
        spin_for(executor, 1.0)
        assert watch.deadline_misses == 1
    finally:
        destroy(executor, (checker, source, diag))
        rclpy.shutdown(context=ctx)


def test_hung_robot_sim_process_loses_liveliness_and_regains_it(ros_env):
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    checker = _checker(ctx, EX2)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(checker)
    proc = subprocess.Popen(
        ['ros2', 'run', 'formation_control', 'robot_sim', '--ros-args', '--params-file',
         str(EX2), '-r', '__ns:=/robot1', '-p', 'qos_deadline:=0.2',
         '-p', 'qos_liveliness_lease:=0.5'],
        env=ros_env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    watch = checker.robots['robot1']
    try:
        assert spin_until(executor, lambda: '/robot1/odom' in watch.heard, 30.0)
        spin_for(executor, 0.5)
        assert watch.liveliness_lost == 0
        os.kill(proc.pid, signal.SIGSTOP)           # hangs: no DDS thread runs either
        assert spin_until(executor, lambda: watch.liveliness_lost == 1, 5.0)
        assert watch.not_alive['/robot1/odom'] == 1
        assert checker.summary()['robots']['robot1']['liveliness_lost'] == 1
        os.kill(proc.pid, signal.SIGCONT)
        assert spin_until(executor, lambda: watch.not_alive['/robot1/odom'] == 0
                          and not watch.silent, 5.0)
    finally:
        os.kill(proc.pid, signal.SIGCONT)
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
        destroy(executor, (checker,))
        rclpy.shutdown(context=ctx)


@pytest.mark.parametrize('mode, matched', [('realtime', False), ('lockstep', True)])
def test_publisher_without_deadline(mode, matched):
    """realtime: incompatible with the monitoring subscription, named in a warning, and still
    heard through the permissive one; lockstep requests no deadline: matched."""
    ctx = new_context()
    checker = _checker(ctx, time_mode=mode, qos_deadline=-1.0, qos_liveliness_lease=-1.0)
    source = Node('robot_sim', namespace='/robot1', context=ctx)
    pub = source.create_publisher(Odometry, '/robot1/odom', STATE_QOS)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(checker)
    executor.add_node(source)
    timer = source.create_timer(0.02, lambda: pub.publish(Odometry()))
    try:
        if matched:
            assert spin_until(executor, lambda: '/robot1/odom' in
                              checker.robots['robot1'].heard, 5.0)
            assert not checker.incompatible
        else:
            assert spin_until(executor, lambda: '/robot1/odom' in checker.incompatible, 5.0)
            assert spin_until(executor, lambda: '/robot1/odom' in
                              checker.robots['robot1'].heard, 5.0)
    finally:
        timer.cancel()
        destroy(executor, (checker, source))
        rclpy.shutdown(context=ctx)


@pytest.mark.parametrize('mode', ['realtime', 'lockstep'])
def test_commands_that_come_late_after_their_state_are_counted_and_said(mode):
    """realtime: the checker times each command against the arrival of the state it answers;
    those more than one tau after it (a busy machine keeps its rates while its commands lag,
    and the robot steps on with the command before) are counted and said in its last line.
    lockstep waits for every command: nothing is timed."""
    ctx = new_context()
    checker = _checker(ctx, time_mode=mode)
    try:
        for k in range(1, 9):
            checker._on_odom('robot1', odometry_cdr(k * 10_000_000))
            if k > 4:
                time.sleep(0.03)          # three tau after its state
            checker._on_cmd_stamped('robot1', command_cdr(k * 10_000_000, 0.5))
        checker._on_cmd_stamped('robot1', command_cdr(8 * 10_000_000, 0.5))   # a repeat
        robot = checker.summary()['robots']['robot1']
        assert robot['commands'] == 8
        if mode == 'lockstep':
            assert (robot['timed_commands'], robot['late_commands']) == (0, 0)
            assert robot['max_command_delay'] is None
            assert 'tau' not in checker_line(checker.summary())
            return
        assert robot['timed_commands'] == 8
        assert 4 <= robot['late_commands'] <= 8     # the first four too, only on a stalled host
        assert 0.03 <= robot['max_command_delay'] < 5.0
        assert (f"{robot['late_commands']} of 8 commands came more than one tau after their "
                'state (up to ') in checker_line(checker.summary())
    finally:
        checker.destroy_node()
        rclpy.shutdown(context=ctx)
