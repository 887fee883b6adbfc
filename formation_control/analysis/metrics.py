"""Per-robot metrics of a recorded run: limits, violations, bounds, and the offline reference.

:func:`analyze_bag` takes a :class:`~formation_control.bag.reader.Bag` (and optionally the
scenario it ran) and returns an :class:`Analysis` (a result object; plotting is separate, in
:mod:`formation_control.analysis.plots`). With the scenario it also recomputes D and e_theta from
the recorded poses exactly as the controllers did (the leader's goal is x_d(t_k), a follower's
its slot (36) around the recorded leader pose at t_k), takes the ultimate bounds b_D, b_e_theta
(21), (27) of Theorem 1, and runs the offline simulator of the same scenario to compare with.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from formation_control.analysis.recorded_limits import own_commands
from formation_control.bag.reader import LEADER, Bag, RobotTrack
from formation_control.core.control.controller import TrackingController
from formation_control.core.inputs.episodes import Episode, EpisodeTracker, LimitSummary
from formation_control.core.control.slots import slot_goal
from formation_control.core.config.json_ready import json_ready
from formation_control.core.control.kinematics import clamp_wheels
from formation_control.core.config.scenario import Scenario
from formation_control.core.control.separation import (MAX_PAIRWISE_FOLLOWERS, SeparationReport,
                                                       separation_report)
from formation_control.core.simulation.simulator import SimResult, simulate
from formation_control.core.reference.factory import make_trajectory
from formation_control.analysis.recorded_limits import median_sample_time, omega_max_known


@dataclass
class RobotMetrics:
    """What :func:`analyze_bag` reports per robot (units: m, s, rad, m/s, rad/s)."""

    name: str
    samples: int
    commands: int
    duration: float
    max_abs_v: float
    max_abs_v_cmd: float
    max_abs_omega_cmd: float
    omega_max: Optional[float]
    omega_violation_steps: int
    violation_step_indices: List[int]
    violations: List[Episode]          # |omega_cmd| > w_max (the checker's episodes)
    wheel_saturation_steps: int
    #: False: no config and no wheel topic, so the wheel clamp (1) cannot be judged (the
    #: summary then writes wheel_saturation_steps as null)
    wheel_saturation_judged: bool = True
    b_D: Optional[float] = None
    b_e_theta: Optional[float] = None
    time_within_b_D: Optional[float] = None          # enters and stays within b_D from here
    time_within_b_e_theta: Optional[float] = None
    final_D: Optional[float] = None                   # formation error at the end [m]
    max_pose_deviation_from_offline: Optional[float] = None   # max of the two below [m, rad]
    max_position_deviation_from_offline: Optional[float] = None   # [m]
    max_heading_deviation_from_offline: Optional[float] = None    # [rad]
    max_D_deviation_from_offline: Optional[float] = None
    #: stamped commands that answer none of the robot's recorded states, when its other
    #: commands do (``own_commands``): another node's on its cmd_vel, which robot_sim does not
    #: follow, or commands whose state the bag lacks. Not judged against w_max above; how many,
    #: their largest finite |omega| [rad/s], and how many of them exceed w_max.
    unanswered_commands: int = 0
    unanswered_max_abs_omega: float = 0.0
    unanswered_over_omega_max: int = 0
    # arrays for the plots (not in the JSON summary)
    D: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    e_theta: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    D_t: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    #: e_x = x_goal - x, e_y = y_goal - y [m] at D_t (the error terms of Fig. 6)
    e_x: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    e_y: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)

    def limits(self) -> LimitSummary:
        """The block every summary shares (the checker's, the simulator's)."""
        return LimitSummary(self.omega_max, self.max_abs_omega_cmd, self.omega_violation_steps,
                            self.violations, self.wheel_saturation_steps)

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready summary (arrays left out)."""
        out = {k: v for k, v in asdict(self).items()
               if k not in ('D', 'e_theta', 'D_t', 'e_x', 'e_y')}
        out.update(self.limits().to_dict())
        if not self.wheel_saturation_judged:
            out['wheel_saturation_steps'] = None
        ready: Dict[str, Any] = json_ready(out)
        return ready


@dataclass
class Analysis:
    """The analysis of one bag."""

    bag: Bag
    scenario: Optional[Scenario]
    tau: float
    t0: float                # the leader's t = 0 [s] (reference path stamp; 0 in lockstep)
    robots: Dict[str, RobotMetrics]
    offline: Optional[SimResult] = None
    #: closest approach of every follower pair (two or more followers), times from t0
    separation: Optional[SeparationReport] = None
    #: (t [s from t0], x [m], y [m], names): the samples the separation was taken at, shape
    #: (rows,) and (rows, followers)
    separation_samples: Optional[Any] = None
    #: w_max [rad/s] the commands were judged against (None: not judged), and where it came
    #: from or why it could not be known
    omega_max: Optional[float] = None
    w_max_source: str = ''

    @property
    def followers(self) -> List[str]:
        """The followers in config order (the bag's sorted order without a scenario), then
        any other robot the bag holds."""
        named = list(self.scenario.follower_names) if self.scenario is not None else []
        return [n for n in named if n in self.robots] + sorted(
            n for n in self.robots if n != LEADER and n not in named)

    @property
    def violating_robots(self) -> List[str]:
        """Robots with at least one |omega_cmd| > w_max, leader first."""
        return [n for n, r in self.robots.items() if r.omega_violation_steps]

    @property
    def unanswered(self) -> List[str]:
        """The phrase of the verdict lines on the commands that answer none of their robot's
        states (see ``own_commands``); [] when there are none."""
        robots = {n: r for n, r in self.robots.items() if r.unanswered_commands}
        if not robots:
            return []
        total = sum(r.unanswered_commands for r in robots.values())
        over = sum(r.unanswered_over_omega_max for r in robots.values())
        whose = (f"{next(iter(robots))}'s cmd_vel answer none of its" if len(robots) == 1
                 else f"{len(robots)} robots' cmd_vel answer none of their")
        name, worst = max(robots.items(), key=lambda item: item[1].unanswered_max_abs_omega)
        return [f'{total} commands on {whose} recorded states (another publisher, or states '
                'the bag lacks): not judged, ' + (
                    f'{over} of them above w_max (|omega| up to '
                    f'{worst.unanswered_max_abs_omega:.3g} rad/s, {name})' if over
                    else 'none above w_max')]

    def to_dict(self) -> Dict[str, Any]:
        """What ``analyze`` writes to summary.json."""
        ready: Dict[str, Any] = json_ready({
            'bag': str(self.bag.path),
            'truncated': self.bag.truncated,
            'truncation_reason': self.bag.truncation_reason,
            'skipped_topics': self.bag.skipped,
            'ignored_messages': self.bag.refused,
            'repeated_stamps': self.bag.repeated,
            'topics': {t.name: {'type': t.msgtype, 'count': t.count}
                       for t in self.bag.topics.values()},
            'sample_time': self.tau,
            'violating_robots': self.violating_robots,
            'w_max_judged': self.omega_max is not None,
            'w_max_source': self.w_max_source,
            'robots': {n: r.to_dict() for n, r in self.robots.items()},
            **({'safety_enabled': bool(self.scenario is not None
                                       and self.scenario.barrier.enabled),
                'separation': self.separation.to_dict()}
               if self.separation is not None else {}),
        })
        return ready


def _step(t: float, t0: float, tau: float) -> int:
    """The step of a stamp t [s] (-1 when the sample time is not known: two messages)."""
    return int(round((t - t0) / tau)) if math.isfinite(tau) and tau > 0 else -1


def violation_episodes(track: RobotTrack, omega_max: float, tau: float, t0: float
                       ) -> List[Episode]:
    """Episodes of consecutive commands with |omega_cmd| > omega_max [rad/s]; a non-finite
    command (NaN, inf) is a violation too, of peak inf."""
    tracker = EpisodeTracker()
    for t, w in zip(track.cmd_t, track.omega_cmd):
        holds = _violates(w, omega_max)
        peak = abs(float(w)) if math.isfinite(w) else math.inf
        x, y = _position_at(track, t) if holds and not tracker.active else (math.nan, math.nan)
        tracker.sample(holds, float(t), _step(t, t0, tau), peak, x, y)
    return tracker.episodes


def _violates(omega: float, omega_max: float) -> bool:
    """|omega| > omega_max, or omega is not a finite number [rad/s]."""
    return not abs(omega) <= omega_max


def _position_at(track: RobotTrack, t: float) -> Tuple[float, float]:
    if track.t.size == 0:
        return (math.nan, math.nan)
    i = int(np.clip(np.searchsorted(track.t, t), 0, track.t.size - 1))
    return (float(track.x[i]), float(track.y[i]))


def entry_time(t: np.ndarray, value: np.ndarray, bound: float) -> Optional[float]:
    """First time after which ``value`` stays <= ``bound`` to the end (None if never)."""
    if t.size == 0 or not math.isfinite(bound):
        return None
    above = np.nonzero(np.abs(value) > bound)[0]
    if above.size == 0:
        return float(t[0])
    last = int(above[-1])
    return float(t[last + 1]) if last + 1 < t.size else None


def planned_reference(plans: List[np.ndarray], t: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """x_d(t) [m] of a replanned reference (goals) from its recorded plans (rows t [s], x, y):
    at each time the newest plan made by then, interpolated between its poses."""
    starts = np.array([plan[0, 0] for plan in plans])
    which = np.clip(np.searchsorted(starts, t, side='right') - 1, 0, len(plans) - 1)
    gx, gy = np.empty(t.shape), np.empty(t.shape)
    for k, plan in enumerate(plans):
        mask = which == k
        gx[mask] = np.interp(t[mask], plan[:, 0], plan[:, 1])
        gy[mask] = np.interp(t[mask], plan[:, 0], plan[:, 2])
    return gx, gy


def _errors(scenario: Scenario, name: str, track: RobotTrack, leader: Optional[RobotTrack],
            t0: float, tau: float, plans: Optional[List[np.ndarray]] = None) -> Tuple[
                Any, Any, Any, Any, Any]:
    """(t, D, e_theta, e_x, e_y) recomputed from the recorded poses, as the controller
    computed them."""
    robot, ctrl = scenario.robot, scenario.controller
    controller = TrackingController(robot.v_max, robot.omega_max, ctrl.eta_v, ctrl.eta_omega,
                                    ctrl.omega_margin, ctrl.sample_time)
    theta = np.unwrap(track.theta)
    if name == LEADER and plans and scenario.trajectory.type == 'goals':
        gx, gy = planned_reference(plans, track.t)      # goals received live: as recorded
        ts = track.t
        rows = range(track.t.size)
        idx = np.arange(track.t.size)
    elif name == LEADER:
        goal = make_trajectory(scenario.trajectory).position(track.t - t0)
        gx, gy = np.asarray(goal[0], dtype=float), np.asarray(goal[1], dtype=float)
        ts = track.t
        rows = range(track.t.size)
        idx = np.arange(track.t.size)
    else:
        if leader is None or leader.t.size == 0 or name not in scenario.follower_names:
            return np.empty(0), np.empty(0), np.empty(0), np.empty(0), np.empty(0)
        assert scenario.formation is not None               # name is a follower
        slot = scenario.formation.slots[scenario.follower_names.index(name)]
        # pair each follower sample with the leader sample of the same step
        j = np.clip(np.searchsorted(leader.t, track.t - tau / 2), 0, leader.t.size - 1)
        ok = np.abs(leader.t[j] - track.t) < tau / 2
        idx = np.nonzero(ok)[0]
        j = j[ok]
        gx = np.empty(idx.size)
        gy = np.empty(idx.size)
        for n, jj in enumerate(j):
            gx[n], gy[n] = slot_goal(float(leader.x[jj]), float(leader.y[jj]),
                                     float(leader.theta[jj]), slot.radius, slot.angle)
        ts = track.t[idx]
        rows = range(idx.size)
    D = np.empty(len(rows))
    e = np.empty(len(rows))
    for n in rows:
        i = int(idx[n])
        cmd = controller.command(float(gx[n]), float(gy[n]), float(track.x[i]),
                                 float(track.y[i]), float(theta[i]))
        D[n], e[n] = cmd.distance, cmd.e_theta
    pos = idx.astype(int)
    return ts, D, e, gx - track.x[pos], gy - track.y[pos]


def analyze_bag(bag: Bag, scenario: Optional[Scenario] = None,
                compare_offline: bool = True) -> Analysis:
    """Metrics of every robot in ``bag`` (see :class:`RobotMetrics`)."""
    tau = scenario.controller.sample_time if scenario is not None else median_sample_time(bag)
    omega_max, w_max_source = ((scenario.robot.omega_max, 'the config')
                               if scenario is not None else omega_max_known(bag))
    leader = bag.robots.get(LEADER)
    if bag.reference_start is not None:
        t0 = bag.reference_start           # the leader's t = 0, even if recording began later
    else:
        t0 = float(leader.t[0]) if leader is not None and leader.t.size else 0.0
    offline = None
    replanned = len(bag.reference_plans) > 1       # goals received live: not the config's
    if (scenario is not None and compare_offline and leader is not None and leader.t.size
            and not scenario.trajectory.external and not replanned):
        offline = simulate(scenario, duration=max(tau, float(leader.t[-1] - t0)))
    robots: Dict[str, RobotMetrics] = {}
    for name, recorded in bag.robots.items():
        track, unanswered = own_commands(recorded)
        episodes = (violation_episodes(track, omega_max, tau, t0)
                    if omega_max is not None else [])
        steps = ([_step(t, t0, tau) for t, w in zip(track.cmd_t, track.omega_cmd)
                  if _violates(w, omega_max)] if omega_max is not None else [])
        metrics = RobotMetrics(
            name=name, samples=int(track.t.size), commands=int(track.cmd_t.size),
            duration=float(track.t[-1] - track.t[0]) if track.t.size else 0.0,
            max_abs_v=_max_abs(track.v), max_abs_v_cmd=_max_abs(track.v_cmd),
            max_abs_omega_cmd=_max_abs(track.omega_cmd), omega_max=omega_max,
            omega_violation_steps=len(steps), violation_step_indices=steps,
            violations=episodes, wheel_saturation_steps=_saturated(track, scenario),
            wheel_saturation_judged=scenario is not None or track.wheel_t.size > 0,
            unanswered_commands=int(unanswered.size), unanswered_max_abs_omega=_max_abs(
                unanswered), unanswered_over_omega_max=0 if omega_max is None else sum(
                _violates(w, omega_max) for w in unanswered))
        if scenario is not None and not (name == LEADER and scenario.trajectory.external):
            ts, D, e, ex, ey = _errors(scenario, name, track, leader, t0, tau,
                                       bag.reference_plans)
            metrics.D_t, metrics.D, metrics.e_theta = ts, D, e
            metrics.e_x, metrics.e_y = ex, ey
            if offline is not None and name in offline.names:
                i = offline.names.index(name)
                metrics.b_D = float(offline.bound_D[i])
                metrics.b_e_theta = float(offline.bound_e[i])
                metrics.time_within_b_D = _shift(entry_time(ts, D, metrics.b_D), t0)
                metrics.time_within_b_e_theta = _shift(
                    entry_time(ts, e, metrics.b_e_theta), t0)
                _compare(metrics, track, offline, i, t0)
            metrics.final_D = float(D[-1]) if D.size else None
        robots[name] = metrics
    analysis = Analysis(bag, scenario, tau, t0, robots, offline, omega_max=omega_max,
                        w_max_source=w_max_source)
    analysis.robots = {n: robots[n] for n in [LEADER] + analysis.followers if n in robots}
    contact = scenario.barrier.separation if scenario is not None else math.nan
    if len(analysis.followers) > MAX_PAIRWISE_FOLLOWERS:
        return analysis                   # pairwise separation: said by analyze
    samples = follower_positions(bag, analysis.followers, tau)
    if samples is not None:
        t, x, y, names = samples
        analysis.separation = separation_report(t - t0, x, y, names, contact)
        analysis.separation_samples = (t - t0, x, y, names)
    return analysis


def follower_positions(bag: Bag, names: List[str], tau: float) -> Optional[Any]:
    """(t [s], x [m], y [m], names): every follower's position at common sample times, the
    first follower's odometry stamps where every follower has odometry, the others
    interpolated there (lockstep stamps coincide: the recorded values themselves). None with
    fewer than two followers with odometry."""
    used = [n for n in names if n in bag.robots and bag.robots[n].t.size]
    tracks = [bag.robots[n] for n in used]
    if len(tracks) < 2:
        return None
    start = max(float(tr.t[0]) for tr in tracks)
    stop = min(float(tr.t[-1]) for tr in tracks)
    grid = tracks[0].t[(tracks[0].t >= start - tau / 2) & (tracks[0].t <= stop + tau / 2)]
    if grid.size == 0:
        return None
    x = np.column_stack([np.interp(grid, tr.t, tr.x) for tr in tracks])
    y = np.column_stack([np.interp(grid, tr.t, tr.y) for tr in tracks])
    return grid, x, y, used


def _shift(value: Optional[float], t0: float) -> Optional[float]:
    return None if value is None else value - t0


def _max_abs(values: np.ndarray) -> float:
    """Largest finite |value| (non-finite ones are counted as violations, not maxima)."""
    finite = values[np.isfinite(values)] if values.size else values
    return float(np.max(np.abs(finite))) if finite.size else 0.0


def _saturated(track: RobotTrack, scenario: Optional[Scenario]) -> int:
    """Steps whose command needed the wheel clamp (1)."""
    if scenario is not None:
        r = scenario.robot
        return sum(1 for v, w in zip(track.v_cmd, track.omega_cmd) if clamp_wheels(
            float(v), float(w), r.wheel_radius, r.wheel_base, r.max_wheel_speed)[4])
    if track.wheel_t.size == 0:
        return 0
    return int(np.sum((np.abs(track.wheel_right_cmd) > np.abs(track.wheel_right) + 1e-9)
                      | (np.abs(track.wheel_left_cmd) > np.abs(track.wheel_left) + 1e-9)))


def _compare(metrics: RobotMetrics, track: RobotTrack, offline: SimResult, i: int,
             t0: float) -> None:
    """Largest deviation of the recorded pose and D from the offline run at the same times."""
    if track.t.size == 0:
        return
    t_rel = track.t - t0
    inside = t_rel <= offline.t[-1] + 1e-9
    if not np.any(inside):
        return
    t_rel = t_rel[inside]
    x = np.interp(t_rel, offline.t, offline.history[:, i, 0])
    y = np.interp(t_rel, offline.t, offline.history[:, i, 1])
    theta = np.interp(t_rel, offline.t, np.unwrap(offline.history[:, i, 2]))
    dpos = np.hypot(track.x[inside] - x, track.y[inside] - y)
    dtheta = np.abs(np.angle(np.exp(1j * (track.theta[inside] - theta))))
    metrics.max_position_deviation_from_offline = float(np.max(dpos))
    metrics.max_heading_deviation_from_offline = float(np.max(dtheta))
    metrics.max_pose_deviation_from_offline = float(max(np.max(dpos), np.max(dtheta)))
    if metrics.D.size:
        d_off = np.interp(metrics.D_t - t0, offline.t, offline.history[:, i, 7])
        metrics.max_D_deviation_from_offline = float(np.max(np.abs(metrics.D - d_off)))
