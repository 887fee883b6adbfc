"""The lockstep follower's command in one call (core.hot_path.follower_path.lockstep_command)
is FollowerLaw.command over tau: the same v, omega, heading and memory of (7), bit for bit,
compiled by numba and as plain Python, with the command's CDR bytes written where the writer
puts them."""
import math
import random
import struct

import numpy as np
import pytest

from formation_control.core.control.controller import TrackingController, theta_d_rate_bound
from formation_control.core.control.follower_law import FollowerLaw
from formation_control.core.hot_path.compiled import compiled
from formation_control.core.hot_path.follower_path import (lockstep_command,
                                                           lockstep_command_warm_up)
from formation_control.nodes.plumbing.cdr_writers import TwistStampedWriter

TAU_NS = 10_000_000


def _law(scenario, limited):
    robot, ctrl = scenario.robot, scenario.controller
    controller = TrackingController(robot.v_max, robot.omega_max, ctrl.eta_v, ctrl.eta_omega,
                                    ctrl.omega_margin, ctrl.sample_time,
                                    rate_limit=theta_d_rate_bound(limited, ctrl.omega_margin))
    return FollowerLaw(controller, scenario.formation.slots[1], robot, scenario.barrier, None)


def _steps(seed, n=400):
    """Leader and own poses of a robot that spins through +-pi (the heading unwraps) on both
    sides of its goal (theta_d swings)."""
    rng = random.Random(seed)
    out = []
    for k in range(n):
        leader = (0.02 * k, 0.5 * math.sin(0.01 * k), 0.3 * math.sin(0.02 * k))
        yaw = math.remainder(0.09 * k + rng.uniform(-0.05, 0.05), math.tau)
        own = (leader[0] + rng.uniform(-0.3, 2.5), leader[1] + rng.uniform(-2.5, 0.3), yaw)
        out.append((leader, own))
    return out


@pytest.mark.parametrize('limited', (False, True))
@pytest.mark.parametrize('how', ('compiled', 'python'))
def test_the_lockstep_command_is_the_laws_command_bit_for_bit(example2, limited, how):
    law, mirror = _law(example2, limited), _law(example2, limited)
    ctrl = mirror.controller
    robot = example2.robot
    gains = (float(ctrl.eta_v), float(ctrl.eta_omega), float(ctrl.omega_margin))
    limits = (float(robot.v_max), float(robot.omega_max))
    writer = TwistStampedWriter('robot2/base_link')
    template = np.frombuffer(writer.encode(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), np.uint8).copy()
    call = compiled(lockstep_command) if how == 'compiled' else lockstep_command
    heading = math.nan                                   # none yet, as the law's None
    seed = 7 if limited else 3
    for k, (leader, own) in enumerate(_steps(seed)):
        if k == 200:                         # an estimator restart: theta_d forgotten
            law.restart_estimator()
            ctrl.reset()
        v, omega = law.command(leader, own, None, None)
        heading, theta_d, cv, comega = call(
            leader, own, heading, ctrl.theta_d_prev, float(mirror.slot.radius),
            float(mirror.slot.angle), limits, gains, float(ctrl.tau), float(ctrl.rate_limit),
            template, writer.marks[0], writer.marks[1], k * TAU_NS)
        ctrl.theta_d_prev = theta_d
        assert (cv, comega) == (v, omega), f'step {k} (seed {seed})'
        assert heading == law.heading and struct.pack('<d', theta_d) == struct.pack(
            '<d', law.controller.theta_d_prev)            # NaN included
        assert template.tobytes() == writer.encode(k * TAU_NS, v, 0.0, 0.0, 0.0, 0.0, omega)
    assert abs(law.heading) > 4 * math.pi                # the heading unwrapped, turns and all
    if how == 'compiled':
        assert len(call.signatures) == 1                 # the node's types: one compile


def test_the_warm_up_has_the_types_of_the_nodes_calls():
    function, arguments = lockstep_command_warm_up()
    assert function is lockstep_command
    heading, theta_d, v, omega = compiled(function)(*arguments)
    assert all(isinstance(x, float) for x in (heading, theta_d, v, omega))
