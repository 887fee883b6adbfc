"""virtual_leader: the unicycle at the centre of the formation, tracking x_d(t) with (11), (12).

Publishes its pose (/formation/leader_pose), odometry (/formation/leader/odom), its command
(/formation/leader/cmd_vel, for the checker) and the reference path (/formation/reference_path,
transient local). realtime: a timer at 1/tau; lockstep: one step per /clock tick.
"""
from __future__ import annotations

import os
import time
from typing import Any, List, Optional, Tuple

from rclpy.node import Node
from rclpy.time import Time
from rosgraph_msgs.msg import Clock

from formation_control.core.time_mode import time_mode
from formation_control.core.control.controller import TrackingController, theta_d_rate_bound
from formation_control.core.config.json_ready import write_json
from formation_control.core.control.kinematics import clamp_wheels, DiffDriveState, unicycle_step
from formation_control.core.options.leader_options import LeaderOptions
from formation_control.core.simulation.simulator import leader_initial_pose
from formation_control.core.inputs.stamps import NS_PER_S
from formation_control.core.reference.feasibility import plan_failures
from formation_control.core.reference.goals import GoalPath
from formation_control.core.reference.replanned import Replanned
from formation_control.core.reference.factory import make_trajectory
from formation_control.core.reference.path import Trajectory
from formation_control.nodes.leader.live_goals import LiveGoals
from formation_control.nodes.plumbing.cdr_readers import header_stamp
from formation_control.nodes.plumbing.graph import missing_subscriptions
from formation_control.nodes.leader.leader_outputs import LeaderOutputs, ReferencePath
from formation_control.nodes.plumbing.logs import OnceLogger
from formation_control.nodes.plumbing.messages import ns_to_step
from formation_control.nodes.plumbing.declared_options import (scenario_and_options, scenario_of,
                                                               StartupError)
from formation_control.nodes.plumbing.qos import (CLOCK_QOS, STATE_QOS, qos_monitoring,
                                                  with_monitoring)
from formation_control.nodes.plumbing.runtime import run
from formation_control.core.topics import CLOCK_TOPIC

#: realtime: the longest interval [in tau] a late tick integrates over (a stalled process
#: does not teleport the robot).
MAX_REALTIME_STEP = 10.0


class VirtualLeader(Node):
    """The virtual leader (robot 0 of the paper's formation)."""

    OPTIONS = LeaderOptions

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('virtual_leader', **kwargs)
        self.options = scenario_and_options(self, self.OPTIONS)
        self.mode = time_mode(self.options.now.time_mode)
        self.scenario = scenario_of(self)
        robot, ctrl = self.scenario.robot, self.scenario.controller
        self.tau = ctrl.sample_time
        self.tau_ns = int(round(self.tau * NS_PER_S))
        if self.scenario.trajectory.external:
            raise StartupError('trajectory.type is external: the leader is a robot, relayed '
                               'by leader_relay (-p source:=/<robot>/odom); there is no x_d '
                               'for a virtual leader to follow')
        first = make_trajectory(self.scenario.trajectory)
        # a goal list is replanned while it runs (goals received live); any other x_d is fixed
        self.trajectory: Trajectory = (Replanned(first) if isinstance(first, GoalPath)
                                       else first)
        limited = self.mode.rate_limited(self.options.now.theta_d_rate_limit,
                                         ctrl.theta_d_rate_limit)
        self.controller = TrackingController(robot.v_max, robot.omega_max, ctrl.eta_v,
                                             ctrl.eta_omega, ctrl.omega_margin, self.tau,
                                             rate_limit=theta_d_rate_bound(limited,
                                                                           ctrl.omega_margin))
        self.state = DiffDriveState(*leader_initial_pose(self.scenario))
        self.step = 0                     # the pose held is the pose at t_step
        self.start_time: Optional[Time] = None     # realtime: t = 0 (first tick)
        self.last_time: Optional[Time] = None
        offered = with_monitoring(STATE_QOS, *qos_monitoring(
            self.options.now.qos_deadline, self.options.now.qos_liveliness_lease, self.mode))
        self.outputs = LeaderOutputs(self, self.state, offered,
                                     self.options.now.serialized_publish,
                                     self.options.now.world_frame)
        self.ready_file = self.options.now.ready_file
        if self.ready_file and not os.path.isdir(os.path.dirname(os.path.abspath(
                self.ready_file))):
            raise StartupError(f'ready_file = {self.ready_file!r}: its directory does not exist')
        self.ready_since: Optional[Time] = None
        self.wrote_ready = False
        self.waiting = OnceLogger(self.get_logger().info)
        self.warn = OnceLogger(self.get_logger().warning)
        self.live = LiveGoals(self, self.options.now.world_frame, self.options.now.goal_range,
                              lambda: (self.state.x, self.state.y), self.mode.stepped,
                              self.tau_ns)
        # realtime: the first reference path built now, published at t = 0 (see _start)
        self.first_path: Optional[ReferencePath] = None
        if self.mode.stepped:
            self._publish_path(0)                    # t = 0 is simulated time 0
            self.create_subscription(Clock, CLOCK_TOPIC, self._on_clock, CLOCK_QOS, raw=True)
        else:
            self.first_path = self.outputs.path_message(self._plan(),
                                                        self.options.now.path_points)
            self.create_timer(self.tau, self._on_timer)
        s = self.state
        self.get_logger().info(
            f'virtual leader on {self.scenario.trajectory.type} (period '
            f'{self.trajectory.period:g} s) from ({s.x:.3f}, {s.y:.3f}, {s.theta:.3f}), '
            f'tau = {self.tau} s, {self.mode}')

    @property
    def pose(self) -> Tuple[float, float, float]:
        """The pose held (x [m], y [m], theta [rad])."""
        return self.state.x, self.state.y, self.state.theta

    def _plan(self) -> Trajectory:
        """The plan in force (a goal list's current one)."""
        return (self.trajectory.current if isinstance(self.trajectory, Replanned)
                else self.trajectory)

    def _publish_path(self, start_ns: int) -> None:
        self.outputs.path(self._plan(), self.options.now.path_points, start_ns)

    def _replan(self, t: float, start_ns: int) -> None:
        """Goals due at this step boundary (reference time ``t`` [s], stamp ``start_ns``): a
        new plan from the reference's state now, checked as check_formation checks, else
        refused and the plan in force kept."""
        pending = self.live.take(self.step)
        if pending is None:
            return
        if not isinstance(self.trajectory, Replanned):
            self.live.refuse(f'{pending.source}: the reference is a fixed '
                             f'{self.scenario.trajectory.type}; goals are followed with '
                             'trajectory.type goals')
            return
        params = self.scenario.trajectory
        assert params.plan is not None
        x, y, heading, speed, kappa = self.trajectory.state_at(t)
        plan = GoalPath((x, y, heading), pending.goals, params.speed, params.plan, speed, kappa)
        why = plan.problem or plan_failures(self.scenario, plan)
        last = pending.goals[-1]
        if why:
            self.live.refuse(f'{pending.source}: the formation cannot follow a plan to '
                             f'({last[0]:.3f}, {last[1]:.3f}): {why}')
            return
        self.trajectory.replace_from(t, plan)
        t0_ns = 0 if self.start_time is None else self.start_time.nanoseconds
        self.outputs.path(plan, self.options.now.path_points, t0_ns, start_ns)
        notes = ''.join(f'; {note}' for note in plan.notes)
        self.live.accepted_plan(
            f'new plan at t = {t:.2f} s from ({x:.3f}, {y:.3f}) at {speed:.3f} m/s: '
            f'{len(pending.goals)} goal(s) from {pending.source}, to ({last[0]:.3f}, '
            f'{last[1]:.3f}), {plan.length:.4g} m in {plan.period:.4g} s{notes}')

    def _clamped(self, v_cmd: float, omega_cmd: float) -> None:
        """Hold the command through the wheel clamp (1)."""
        robot = self.scenario.robot
        self.state.v, self.state.omega, *_ = clamp_wheels(
            v_cmd, omega_cmd, robot.wheel_radius, robot.wheel_base, robot.max_wheel_speed)

    # --- one step of the discrete-time contract (README: Time modes) ----------------------
    def _advance(self) -> Tuple[float, float]:
        """Command at t_step from x_d(t_step), clamp, exact step to t_step+1; returns the
        command (v [m/s], omega [rad/s]) before the clamp."""
        s = self.state
        self._replan(self.step * self.tau, self.step * self.tau_ns)
        gx, gy = (float(v) for v in self.trajectory.position(self.step * self.tau))
        cmd = self.controller.command(gx, gy, s.x, s.y, s.theta)
        robot = self.scenario.robot
        s.step(cmd.v, cmd.omega, self.tau, robot.wheel_radius, robot.wheel_base,
               robot.max_wheel_speed)
        self.step += 1
        return cmd.v, cmd.omega

    def _on_timer(self) -> None:
        """realtime: the leader lives on the wall clock. Its pose is integrated (exactly, (34))
        with the held command over the time that really passed since the last tick, and its
        command is computed from x_d(t) at the real time t, so a late or missed timer tick
        does not put the formation behind the reference."""
        now = self.get_clock().now()
        starting = self.start_time is None
        if starting and not self._start(now):
            return
        assert self.start_time is not None
        s = self.state
        dt = None
        if self.step > 0:
            assert self.last_time is not None
            dt = (now - self.last_time).nanoseconds / NS_PER_S
            dt = min(max(dt, 0.0), MAX_REALTIME_STEP * self.tau)
            s.x, s.y, s.theta = unicycle_step(s.x, s.y, s.theta, s.v, s.omega, dt)
            self.last_time = now
        t = (now - self.start_time).nanoseconds / NS_PER_S
        stamp = now.nanoseconds
        self.outputs.publish(stamp)
        self._replan(t, stamp)
        gx, gy = (float(v) for v in self.trajectory.position(t))
        # (7) over the interval that really passed (at least tau / 2)
        cmd = self.controller.command(gx, gy, s.x, s.y, s.theta,
                                      None if dt is None else max(dt, 0.5 * self.tau))
        self._clamped(cmd.v, cmd.omega)
        self.outputs.command.send(cmd.v, cmd.omega, stamp)
        self.step += 1
        if starting:                # after the first state: file I/O would hold it back
            self.get_logger().info('realtime start: t = 0')
            self._started(stamp)

    def _start(self, now: Time) -> bool:
        """realtime: t = 0 once the graph is complete (``wait_for_graph``: every follower's
        nodes and ``wait_for_nodes`` subscribed) and ``start_delay`` has passed since."""
        wait_for_graph = self.options.now.wait_for_graph
        if self.ready_since is None:
            missing = (missing_subscriptions(self, self.scenario.follower_names,
                                             self.options.now.wait_for_nodes)
                       if wait_for_graph else [])
            if missing:
                more = f' and {len(missing) - 3} more' if len(missing) > 3 else ''
                self.waiting.start('wait', f'waiting before t = 0 for {", ".join(missing[:3])}'
                                   f'{more}')
                return False
            self.ready_since = now
        if wait_for_graph and (now - self.ready_since).nanoseconds < (
                self.options.now.start_delay * NS_PER_S):
            return False
        self.waiting.clear('wait')
        self.start_time = self.last_time = now
        assert self.first_path is not None          # built before t = 0, stamped now
        self.outputs.publish_path(self.first_path, now.nanoseconds)
        self.first_path = None
        return True

    def _started(self, stamp_ns: int) -> None:
        """t = 0: write ``ready_file`` (once, atomically: a reader never sees half of it)."""
        if not self.ready_file or self.wrote_ready:
            return
        self.wrote_ready = True
        error = write_json(self.ready_file, {'t0_stamp_ns': stamp_ns, 'wall_time': time.time(),
                                             'time_mode': self.mode.name}, indent=None)
        if error is not None:
            self.get_logger().error(f'cannot write ready_file {self.ready_file}: {error}')

    def _on_clock(self, data: bytes) -> None:
        """A /clock tick as CDR bytes (only its time is read, see nodes.plumbing.cdr_readers)."""
        stamp = header_stamp(data)
        if stamp < 0:
            return
        tick = ns_to_step(stamp, self.tau_ns)
        if tick < self.step:
            return                                   # an old tick
        if tick > self.step + 1:
            # the lockstep clock advances one step at a time: a leap is not its tick (and
            # following it would compute every step in between in this callback)
            self.warn.start('bad_clock', f'refused a /clock tick at step {tick} (the leader is '
                            f'at step {self.step}): not from the lockstep clock')
            return
        self.warn.clear('bad_clock')
        if tick == 0 and self.step == 0:
            self._started(0)
        while self.step < tick:                      # exactly one step
            v, omega = self._advance()
            self.outputs.command.send(v, omega, (self.step - 1) * self.tau_ns)
        self.outputs.publish(self.step * self.tau_ns)  # (re)publish pose at t_tick


def main(args: Optional[List[str]] = None) -> None:
    run(VirtualLeader, args)


if __name__ == '__main__':
    main()
