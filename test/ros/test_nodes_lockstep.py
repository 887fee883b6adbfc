"""In-process: leader, robot_sims, controllers, checker and the lockstep clock of Example 2 on
one private Context; every pose equals the offline simulator within 1e-9 at every step."""
import math

import pytest
import rclpy
from nav_msgs.msg import Odometry
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from formation_control.core.config.parser import load_scenario
from formation_control.core.simulation.simulator import simulate
from formation_control.nodes.checker.checker import Checker
from formation_control.nodes.plumbing.messages import quaternion_to_yaw
from formation_control.nodes.follower.follower_controller import FollowerController
from formation_control.nodes.lockstep_clock.lockstep_clock import LockstepClock
from formation_control.nodes.robot_sim.robot_sim import RobotSim
from formation_control.nodes.leader.virtual_leader import VirtualLeader
from ros_helpers import destroy, new_context, overrides, spin_until

pytestmark = pytest.mark.untimed   # lockstep, refusals, CLIs: may share the machine

DURATION = 5.0


def build(ctx, config, duration, **extra):
    params = overrides(config, time_mode='lockstep', **extra)
    scenario = load_scenario(config)
    nodes = [VirtualLeader(context=ctx, parameter_overrides=params),
             Checker(context=ctx, parameter_overrides=params),
             LockstepClock(context=ctx, parameter_overrides=params + [
                 Parameter('run_duration', value=duration)])]
    for name in scenario.follower_names:
        nodes.append(RobotSim(context=ctx, namespace=f'/{name}', parameter_overrides=params))
        nodes.append(FollowerController(context=ctx, namespace=f'/{name}',
                                        parameter_overrides=params))
    return scenario, nodes


def run_lockstep(ctx, config, duration):
    scenario, nodes = build(ctx, config, duration)
    probe = rclpy.create_node('probe', context=ctx)
    poses = {}
    probe.create_subscription(
        PoseStamped, '/formation/leader_pose',
        lambda m: poses.setdefault(('leader', stamp_step(m)), pose_of(m.pose)), 50)
    for name in scenario.follower_names:
        probe.create_subscription(Odometry, f'/{name}/odom',
                                  lambda m, n=name: poses.setdefault((n, stamp_step(m)),
                                                                     pose_of(m.pose.pose)), 50)
    executor = SingleThreadedExecutor(context=ctx)
    for node in nodes + [probe]:
        executor.add_node(node)
    clock = nodes[2]
    finished = spin_until(executor, lambda: clock.done, timeout=120.0)
    spin_until(executor, lambda: False, timeout=0.3)       # let the last messages land
    summary = nodes[1].summary()
    destroy(executor, nodes + [probe])
    assert finished, f'lockstep stalled at step {clock.step}'
    return scenario, poses, summary


def stamp_step(msg):
    return round((msg.header.stamp.sec * 1e9 + msg.header.stamp.nanosec) / 1e7)


def pose_of(pose):
    return (pose.position.x, pose.position.y, quaternion_to_yaw(pose.orientation))


def worst_pose_error(poses, offline, steps):
    """Largest |x|, |y| [m] or |heading| [rad] difference between the lockstep poses by
    (robot, step) and the offline simulator's, over steps 0..steps; every pose must be there."""
    worst = 0.0
    for i, name in enumerate(offline.names):
        for k in range(steps + 1):
            assert (name, k) in poses, f'no pose of {name} at step {k}'
            x, y, yaw = poses[(name, k)]
            ex, ey, eth = offline.history[k, i, :3]
            worst = max(worst, abs(x - ex), abs(y - ey),
                        abs(math.remainder(yaw - eth, 2 * math.pi)))
    return worst


def test_example2_lockstep_equals_offline_simulator(ctx, root):
    config = root / 'config/example2_pentagon.yaml'
    scenario, poses, summary = run_lockstep(ctx, config, DURATION)
    offline = simulate(scenario, duration=DURATION)
    steps = int(round(DURATION / scenario.controller.sample_time))
    worst = worst_pose_error(poses, offline, steps)
    print(f'worst pose error over {steps + 1} steps x {len(offline.names)} robots: {worst:.3g}')
    assert worst < 1e-9, worst
    assert summary['violating_robots'] == []
    assert summary['robots']['robot1']['commands'] == steps + 1


def _lockstep_messages(ctx, config, duration, serialized):
    """Every message of robot1 and the leader of a lockstep run, decoded, by (topic, stamp)."""
    from geometry_msgs.msg import TwistStamped
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from tf2_msgs.msg import TFMessage
    _, nodes = build(ctx, config, duration, serialized_publish=serialized)
    topics = {'/robot1/odom': Odometry, '/robot1/cmd_vel': TwistStamped,
              '/robot1/joint_states': JointState, '/robot1/wheel_commands': JointState,
              '/formation/leader_pose': PoseStamped, '/formation/leader/odom': Odometry,
              '/formation/leader/cmd_vel': TwistStamped, '/tf': TFMessage}
    probe = rclpy.create_node('probe', context=ctx)
    seen = {}
    for topic, kind in topics.items():
        probe.create_subscription(kind, topic, lambda data, t=topic: seen.setdefault(
            t, []).append(data), 1000, raw=True)
    executor = SingleThreadedExecutor(context=ctx)
    for node in nodes + [probe]:
        executor.add_node(node)
    assert spin_until(executor, lambda: nodes[2].done, timeout=120.0)
    spin_until(executor, lambda: False, timeout=0.3)
    destroy(executor, nodes + [probe])
    out = {}
    for topic, items in seen.items():
        for data in items:
            msg = deserialize_message(data, topics[topic])
            stamp = msg.transforms[0].header.stamp if topic == '/tf' else msg.header.stamp
            key = (topic, stamp.sec, stamp.nanosec,
                   msg.transforms[0].child_frame_id if topic == '/tf' else '')
            out.setdefault(key, msg)
    return out


def test_bytes_and_message_objects_publish_the_same_messages(root):
    """serialized_publish (CDR packed by nodes.plumbing.cdr_writers, the default) and rclpy message
    objects (serialized_publish:=false) give the same content on every per-step topic."""
    config = root / 'config/example2_pentagon.yaml'
    runs = []
    for serialized in (False, True):
        ctx = new_context()
        try:
            runs.append(_lockstep_messages(ctx, config, 1.0, serialized))
        finally:
            rclpy.try_shutdown(context=ctx)
    objects, packed = runs
    # reliable topics: every message in both; /tf is best effort (a slow reader may miss some)
    reliable = {k for k in packed if k[0] != '/tf'}
    assert reliable == {k for k in objects if k[0] != '/tf'}
    assert len([k for k in packed if k[0] == '/robot1/odom']) == 101
    tf_both = {k for k in packed if k[0] == '/tf'} & set(objects)
    assert len(tf_both) > 200 and len({k[0] for k in packed}) == 8
    for key in reliable | tf_both:
        assert packed[key] == objects[key], key


#: Example 2's followers started near their slots with headings that make the paper's law
#: exceed w_max 10 times within 3 s (the first at t = 0.84 s).
NEAR_SLOT_STARTS = [9.939, 2.287, 0.933, 8.032, 0.861, -3.132, 8.735, -1.335, -1.169,
                    10.931, -1.763, -0.18, 12.162, 0.667, 1.3]


def test_lockstep_with_the_clip_equals_simulate_with_it_and_keeps_w_max(ctx, root, tmp_path):
    """controller.theta_d_rate_limit on: the lockstep nodes run the clipped law exactly as
    simulate does (1e-9), and no command exceeds w_max where the paper's law does."""
    import yaml
    from formation_control.core.config.parser import read_params_file, scenario_from_parameters
    document = yaml.safe_load((root / 'config/example2_pentagon.yaml').read_text())
    params = document['/**']['ros__parameters']
    params['formation']['initial_poses'] = NEAR_SLOT_STARTS
    params['controller']['theta_d_rate_limit'] = 'on'
    config = tmp_path / 'clipped.yaml'
    config.write_text(yaml.safe_dump(document))
    duration = 3.0
    scenario, poses, summary = run_lockstep(ctx, config, duration)
    assert scenario.controller.clips_theta_d_hat()
    offline = simulate(scenario, duration=duration)
    steps = int(round(duration / scenario.controller.sample_time))
    assert worst_pose_error(poses, offline, steps) < 1e-9
    assert summary['violating_robots'] == []
    flat = read_params_file(config)
    flat['controller.theta_d_rate_limit'] = 'off'
    paper = simulate(scenario_from_parameters(flat), duration=duration)
    assert paper.applied_count('omega_violation_steps') == 10
    assert offline.applied_count('omega_violation_steps') == 0
    for i, name in enumerate(offline.names):             # the live promise is the offline one
        live = summary['robots'][name]['promise']
        settle, _ = offline.rearmed(i)
        assert live['T_D_rearmed'] == pytest.approx(settle, abs=1e-6), name
        last = offline.stats_of(i)['last_step_outside_5']
        assert live['last_outside_5'] == (None if last < 0 else pytest.approx(last * 0.01))
    # and as an implementation of the clipped law written apart from the package's
    import numpy as np
    from independent_sim import Batch, run
    sc = scenario
    starts = [list(p) for p in sc.formation.initial_poses]
    poses0 = np.array([[list(sc.leader_initial_pose)] + starts])
    slots = np.array([[(0.0, 0.0)] + [(s.radius, s.angle) for s in sc.formation.slots]])

    def one(value):
        return np.array([value], dtype=float)
    batch = Batch(poses0, slots[:, :, 0], slots[:, :, 1], np.array([sc.trajectory.center]),
                  np.array([[sc.trajectory.radius] * 2]), one(sc.trajectory.period),
                  one(sc.robot.wheel_radius), one(sc.robot.wheel_base),
                  one(sc.robot.max_wheel_speed), one(sc.robot.v_max), one(sc.robot.omega_max),
                  one(sc.controller.eta_v), one(sc.controller.eta_omega),
                  one(sc.controller.omega_margin))
    other = run(batch, 0.01, steps, clip=True)
    lx, ly, lth = poses[('leader', steps)]
    for i, (name, slot) in enumerate(zip(sc.follower_names, sc.formation.slots), start=1):
        x, y, _ = poses[(name, steps)]
        gx = lx + slot.radius * math.cos(lth + slot.angle)
        gy = ly + slot.radius * math.sin(lth + slot.angle)
        assert math.hypot(gx - x, gy - y) == pytest.approx(other['final_D'][0, i], abs=1e-6)
    assert other['violations'][0] == 0
