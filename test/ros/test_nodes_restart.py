"""Node restarts, in-process on private contexts: a robot_sim or follower_controller destroyed
and created again rejoins without a w_max violation caused by the restart, and the checker says
which node restarted; in lockstep a restarted controller joins the run at the current step."""
import math

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from formation_control.core.control.kinematics import implausible_motion
from formation_control.nodes.checker.checker import Checker
from formation_control.nodes.follower.follower_controller import FollowerController
from formation_control.nodes.lockstep_clock.lockstep_clock import LockstepClock
from formation_control.nodes.robot_sim.robot_sim import RobotSim
from formation_control.nodes.leader.virtual_leader import VirtualLeader
from ros_helpers import destroy, overrides, spin_for, spin_until

SINGLE = {'formation.followers': ['robot1'], 'formation.angles': [1.5707963],
          'formation.initial_poses': [10.0, 2.0, 1.57]}


def _params(root, mode, **extra):
    params = overrides(root / 'config/example2_pentagon.yaml', time_mode=mode)
    params = [p for p in params if p.name not in SINGLE]
    return params + [Parameter(k, value=v) for k, v in SINGLE.items()] + [
        Parameter(k, value=v) for k, v in extra.items()]


@pytest.mark.parametrize('restarted', ['robot_sim', 'follower_controller'])
def test_realtime_restart_no_violation_and_checker_names_the_node(ctx, root, restarted):
    params = _params(root, 'realtime')
    make = {'robot_sim': lambda: RobotSim(context=ctx, namespace='/robot1',
                                          parameter_overrides=params),
            'follower_controller': lambda: FollowerController(
                context=ctx, namespace='/robot1', parameter_overrides=params)}
    nodes = {'leader': VirtualLeader(context=ctx, parameter_overrides=params),
             'checker': Checker(context=ctx, parameter_overrides=params),
             'robot_sim': make['robot_sim'](),
             'follower_controller': make['follower_controller']()}
    executor = SingleThreadedExecutor(context=ctx)
    for node in nodes.values():
        executor.add_node(node)
    try:
        spin_for(executor, 4.0)                        # the follower turns onto its slot
        executor.remove_node(nodes[restarted])
        nodes[restarted].destroy_node()
        spin_for(executor, 0.3)
        nodes[restarted] = make[restarted]()            # a robot_sim restarts at its start pose
        executor.add_node(nodes[restarted])
        spin_for(executor, 3.0)
        summary = nodes['checker'].summary()['robots']['robot1']
    finally:
        destroy(executor, nodes.values())
    assert [r['node'] for r in summary['restarts']] == [restarted]
    assert summary['omega_violation_steps'] == 0, summary['max_abs_omega_cmd']
    assert summary['commands'] > 200


@pytest.mark.untimed
def test_lockstep_controller_restart_joins_at_the_current_step(ctx, root):
    params = _params(root, 'lockstep')
    nodes = [VirtualLeader(context=ctx, parameter_overrides=params),
             Checker(context=ctx, parameter_overrides=params),
             LockstepClock(context=ctx, parameter_overrides=params + [
                 Parameter('run_duration', value=3.0)]),
             RobotSim(context=ctx, namespace='/robot1', parameter_overrides=params)]
    controller = FollowerController(context=ctx, namespace='/robot1', parameter_overrides=params)
    executor = SingleThreadedExecutor(context=ctx)
    for node in nodes + [controller]:
        executor.add_node(node)
    clock = nodes[2]
    try:
        assert spin_until(executor, lambda: clock.step >= 100, 60.0)
        executor.remove_node(controller)
        controller.destroy_node()
        stalled_at = clock.step
        spin_for(executor, 0.5)
        assert clock.step == stalled_at                  # time waits for the missing node
        controller = FollowerController(context=ctx, namespace='/robot1',
                                        parameter_overrides=params)
        executor.add_node(controller)
        assert spin_until(executor, lambda: clock.done, 60.0), f'stalled at {clock.step}'
        spin_for(executor, 0.3)                         # let the last messages land
        summary = nodes[1].summary()['robots']['robot1']
    finally:
        destroy(executor, nodes + [controller])
    assert summary['omega_violation_steps'] == 0
    assert [r['node'] for r in summary['restarts']] == ['follower_controller']
    assert summary['commands'] == 301                    # every step 0..300 exactly once


def test_implausible_motion():
    assert not implausible_motion((0.0, 0.0, 0.0), (0.005, 0.0, 0.1), 0.01, 0.52, 11.5)
    assert implausible_motion((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.01, 0.52, 11.5)
    assert implausible_motion((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.01, 0.52, 11.5)
    assert not implausible_motion((0.0, 0.0, 0.0), (0.5, 0.0, 0.0), 1.0, 0.52, 11.5)
    # a heading crossing +-pi (yaw from a quaternion) is a small turn, not a jump; seen in a
    # realtime run: every follower restarted its estimator when the leader passed (0, 10)
    assert not implausible_motion((0.002, 9.999, math.pi - 0.001),
                                  (-0.001, 9.999, -math.pi + 0.001), 0.01, 0.52, 11.5)
    assert implausible_motion((0.0, 0.0, math.pi - 0.001), (0.0, 0.0, 0.5), 0.01, 0.52, 11.5)
