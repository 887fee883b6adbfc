"""``check_formation CONFIG [--json] [--simulate [S]] [-p NAME:=VALUE ...]``: the feasibility
planner.

Prints every condition of the paper with its numbers and PASS/FAIL ((9), (13), (14), and for a
formation (38), (39)), the ultimate bounds (21), (22), (27), (28) per robot, and the per-slot
check (speed against v_max, direction rate against w_max - Omega_max) naming where each slot
breaches, and the slot spacing against the robots' bodies: two slots closer than 2 r
(``safety.robot_radius``) put the robots on each other; with ``safety.enabled`` the filter keeps
their look-ahead points 2 (r + l) apart, so slots closer than that cannot be held. Exit code 0
when everything holds, 1 when anything fails (slots closer than 2 r only with safety on), 2 on a
bad config.

The conditions are asymptotic: a follower that starts on its slot or reaches it from the side
can still breach w_max for a few steps while the estimator (7) sees D near 0. ``--simulate [S]``
also runs the offline simulator from the configured initial poses (S seconds, default the
config's duration) and reports every robot's largest |omega_cmd| and w_max violations; this is
information and does not change the exit code.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any, Dict, List, NamedTuple, Optional, Tuple, TYPE_CHECKING

from formation_control.cli.common import OVERRIDE_HELP, fail, load_or_exit
from formation_control.core.config.errors import ParameterError
from formation_control.core.config.json_ready import json_ready
from formation_control.core.reference.feasibility import FeasibilityReport, check_scenario
from formation_control.core.config.scenario import Scenario
from formation_control.core.control.separation import pairwise_left_out, slot_spacing
from formation_control.core.topics import GOAL_POSE_TOPIC

if TYPE_CHECKING:
    from formation_control.core.reference.goals import GoalPath


def _verdict(ok: bool) -> str:
    return 'PASS' if ok else 'FAIL'


def _fmt(value: float) -> str:
    return 'inf' if math.isinf(value) else f'{value:.4g}'


def render(scenario: Scenario, report: FeasibilityReport, source: str,
           spacing: SlotSpacing) -> str:
    """The human-readable report."""
    ctrl, feas = scenario.controller, scenario.feasibility
    lines = [f'check_formation: {source}',
             f'  robot: v_max = {report.v_max:.6g} m/s, omega_max = {report.omega_max:.6g} rad/s'
             f' (wheel limit {scenario.robot.max_wheel_speed:g} rad/s)',
             f'  controller: eta_v = {ctrl.eta_v:g}, eta_omega = {ctrl.eta_omega:g}, '
             f'tau = {ctrl.sample_time:g} s, epsilon = {ctrl.epsilon:g} rad/s, '
             f'Omega_max = {ctrl.omega_margin:g} rad/s',
             '  law: ' + law_line(scenario),
             _reference_line(scenario, report)]
    if report.formation_size is not None:
        lines.append(f'  formation: {len(scenario.follower_names)} followers, '
                     f'R_f = {report.formation_size:.6g} m')
    lines.append('Conditions')
    for c in report.conditions:
        rhs = c.rhs_text if c.rhs_text == _fmt(c.rhs) else f'{c.rhs_text} = {_fmt(c.rhs)}'
        lines.append(f'  {_verdict(c.holds)} {c.equation:<5} {c.lhs_text} = {_fmt(c.lhs)} '
                     f'{c.relation} {rhs}   ({c.description})')
    lines.append(f'Ultimate bounds (zeta = {feas.zeta:g}, delta_theta = {feas.delta_theta:g})')
    lines.append(f'  {"robot":<10} {"|v_sup|":>8} {"mu_D":>8} {"b_D":>8} {"T_D":>10} '
                 f'{"mu_e":>9} {"b_e_theta":>9} {"T_e_theta":>10}')
    for name, b in report.bounds.items():
        lines.append(f'  {name:<10} {b.v_traj_sup:8.4f} {_fmt(b.mu_D):>8} {_fmt(b.b_D):>8} '
                     f'{_fmt(b.T_D):>10} {_fmt(b.mu_e_theta):>9} {_fmt(b.b_e_theta):>9} '
                     f'{_fmt(b.T_e_theta):>10}')
    lines.append('  (b_D [m], b_e_theta [rad], T [s]; T_D, T_e_theta are the conservative '
                 'settle times of (22), (28))')
    lines += assumption_lines(report)
    lines += _slot_lines(scenario, report)
    if report.curvature_crossings:
        lines.append(f'  radius of curvature of x_d equals R_f = {report.formation_size:g} m at '
                     f'{len(report.curvature_crossings)} places a lap:')
        for crossing in report.curvature_crossings:
            lines.append(f'      t = {crossing.t:.2f} s at ({crossing.leader_x:.2f}, '
                         f'{crossing.leader_y:.2f})')
    spacing_lines, spacing_failed = render_spacing(spacing)
    lines += spacing_lines
    lines += render_start_spacing(start_spacing_of(scenario))
    failed = [c.equation for c in report.conditions if not c.holds]
    failed += [f'slot {s.name}' for s in report.slots if not s.ok]
    failed += spacing_failed
    lines.append('Result: ' + ('PASS (every condition holds)' if not failed
                               else 'FAIL: ' + ', '.join(failed)))
    return '\n'.join(lines)


def law_line(scenario: Scenario) -> str:
    """Which law the promises below are stated for (``controller.theta_d_rate_limit``)."""
    value = scenario.controller.theta_d_rate_limit
    if value == 'on':
        return ('theta_d_hat clipped to [-Omega_max, Omega_max] before (12) '
                '(controller.theta_d_rate_limit on): |omega_cmd| <= w_max by construction, '
                'offline, lockstep and realtime')
    if value == 'off':
        return ("the paper's (12), theta_d_hat unclipped (controller.theta_d_rate_limit off): "
                '(13) bounds theta_d_hat only asymptotically; near D = 0 a command can exceed '
                'w_max (--simulate shows it)')
    return ("the paper's (12) offline and in lockstep, theta_d_hat clipped to Omega_max in "
            'realtime (controller.theta_d_rate_limit auto): w_max holds by construction only '
            'where it is clipped; set on for every mode')


def assumption_lines(report: FeasibilityReport) -> List[str]:
    """Assumption 1 (5) at t = 0 per robot, and the settle time the theorem then promises."""
    lines = ['Assumption 1 (5) at t = 0: cos e_theta(0) >= delta_theta, the start the theorem '
             'covers']
    for name, b in report.bounds.items():
        inside = b.inside_assumption_1
        promise = (f'D <= b_D from T(D0) = {_fmt(b.T_D_from_D0)} s on' if inside else
                   'it turns first; D <= b_D from t_x + T(D(t_x)) on, t_x its last instant '
                   'outside (5)')
        lines.append(f'  {_verdict(inside)} {name:<10} cos e_theta(0) = '
                     f'{b.cos_e_theta0:+.4f} (e_theta(0) = {b.e_theta0:+.4f} rad): {promise}')
    lines.append('  (T(D) is the settle time of the comparison system of (19): the time D '
                 'takes to b_D while (5) holds; (5) is not in the Result)')
    return lines


def _slot_lines(scenario: Scenario, report: FeasibilityReport) -> List[str]:
    """The per-slot check, a line per slot and one per breach."""
    lines: List[str] = []
    external = scenario.trajectory.external
    lines.append('Per-slot check (' + (
        "slot point on the leader's tightest steady turn at its top speed, turning away"
        if external else 'slot point with the leader on x_d, heading along the path') + ')')
    for index, s in enumerate(report.slots):
        label = ('leader' if external else 'virtual leader') if index == 0 else (
            f'follower {index}')
        lines.append(f'  {_verdict(s.ok)} {s.name} ({label}, R = {s.radius:.4g} m, '
                     f'alpha = {s.angle:.4f} rad): max speed {s.max_speed:.4f} m/s '
                     f'(limit {s.speed_limit:.4g}), max direction rate {s.max_rate:.4g} rad/s '
                     f'(limit {s.rate_limit:.4g})')
        for br in s.breaches:
            what = 'speed' if br.kind == 'speed' else 'direction rate'
            unit = 'm/s' if br.kind == 'speed' else 'rad/s'
            if external:
                lines.append(f'      breach: {what} {br.value:.4g} > {br.limit:.4g} {unit} on a '
                             f'turn of {report.r_min:g} m at {report.v_traj_sup:g} m/s')
                continue
            lines.append(f'      breach: {what} {br.value:.4g} > {br.limit:.4g} {unit} at '
                         f't = {br.t_peak:.2f} s (of a {scenario_period(report, s):.6g} s lap), '
                         f'slot at ({br.slot_x:.2f}, {br.slot_y:.2f}), leader at '
                         f'({br.leader_x:.2f}, {br.leader_y:.2f})')
    return lines


def _reference_line(scenario: Scenario, report: FeasibilityReport) -> str:
    """What the checks took of the reference: x_d's extremes, or the leader's envelope."""
    if scenario.trajectory.external:
        return (f'  leader envelope (external: the leader is a robot): |v_traj^sup| = '
                f'max_speed = {report.v_traj_sup:.6g} m/s, R_des^min = min_turn_radius = '
                f'{report.r_min:.6g} m')
    line = (f'  reference ({scenario.trajectory.type}): |v_traj^sup| = {report.v_traj_sup:.6g} '
            f'm/s (t = {report.t_v_traj_sup:.4g} s), R_des^min = {report.r_min:.6g} m '
            f'(t = {report.t_r_min:.4g} s)')
    if scenario.trajectory.type == 'goals':
        line += '\n' + '\n'.join(plan_lines(scenario))
    return line


def goal_plan(scenario: Scenario) -> 'GoalPath':
    """The plan of a goal list (made once: make_trajectory keeps it)."""
    from formation_control.core.reference.goals import GoalPath
    from formation_control.core.reference.factory import make_trajectory
    plan = make_trajectory(scenario.trajectory)
    assert isinstance(plan, GoalPath)
    return plan


def plan_lines(scenario: Scenario) -> List[str]:
    """What the planner made of a goal list: its length, its time, what it changed."""
    plan = goal_plan(scenario)
    goals = len(scenario.trajectory.goals)
    if not goals:
        return ['  plan: no goal: the leader holds its start pose (send one on '
                f'{GOAL_POSE_TOPIC})']
    lines = [f'  plan: {goals} goal(s), {plan.length:.4g} m in {plan.period:.4g} s, at rest at '
             'the last goal']
    lines += [f'  plan: {note}' for note in plan.notes]
    if plan.problem:
        lines.append(f'  plan: cannot be followed: {plan.problem}')
    return lines


class SlotSpacing(NamedTuple):
    """The closest slot pair and every pair closer than the distance the bodies need (or,
    with safety on, the barrier: 2 (r + l)) [m], closest first, with that distance; whether a
    pair closer than it fails the check."""

    pairs: List[Tuple[str, str, float]]
    need: float
    fails: bool

    @property
    def close(self) -> List[Tuple[str, str, float]]:
        """The pairs closer than :attr:`need`."""
        return [p for p in self.pairs if p[2] < self.need]


def slot_spacing_of(scenario: Scenario) -> SlotSpacing:
    """The slot spacing of ``scenario`` against its bodies (no pairs without two slots)."""
    formation, barrier = scenario.formation, scenario.barrier
    need = barrier.safe_distance if barrier.enabled else barrier.separation
    if formation is None or len(formation.slots) < 2:
        return SlotSpacing([], need, barrier.enabled)
    return SlotSpacing(slot_spacing([slot.offset for slot in formation.slots],
                                    formation.followers, need), need, barrier.enabled)


def render_spacing(spacing: SlotSpacing) -> Tuple[List[str], List[str]]:
    """The slot-spacing lines and the failed items (with safety on)."""
    if not spacing.pairs:
        return [], []
    close, need, fails = spacing.close, spacing.need, spacing.fails
    what = (f'2 (r + l) = {need:.4g} m, the look-ahead separation the collision-avoidance '
            'filter keeps (safety.enabled)' if fails else
            f'2 r = {need:.4g} m (safety.robot_radius; collision avoidance off)')
    lines = [f'Slot spacing (against {what})']
    if not close:
        a, b, d = spacing.pairs[0]
        lines.append(f'  PASS closest slots {a} and {b}: {d:.4g} m')
        return lines, []
    verdict = 'FAIL' if fails else 'WARN'
    for a, b, d in close[:SHOWN_PAIRS]:
        lines.append(f'  {verdict} slots of {a} and {b} are {d:.4g} m apart, closer than '
                     f'{need:.4g} m' + (': the filter keeps the robots from reaching them'
                                        if fails else ': the robots would touch'))
    if len(close) > SHOWN_PAIRS:
        lines.append(f'  {verdict} ... and {len(close) - SHOWN_PAIRS} more pairs closer than '
                     f'{need:.4g} m (--json lists the first {JSON_PAIRS})')
    return lines, ([f'slot spacing ({len(close)} pair(s))'] if fails else [])


def start_spacing_of(scenario: Scenario) -> SlotSpacing:
    """The followers' initial positions (formation.initial_poses) against 2 r, the distance
    their bodies need (safety.robot_radius, centre to centre): the closest pair and every pair
    closer. Never a failure: the conditions are about the slots, not the start."""
    formation = scenario.formation
    need = scenario.barrier.separation
    if formation is None or len(formation.initial_poses) < 2:
        return SlotSpacing([], need, False)
    starts = [(pose[0], pose[1]) for pose in formation.initial_poses]
    return SlotSpacing(slot_spacing(starts, formation.followers, need), need, False)


def render_start_spacing(spacing: SlotSpacing) -> List[str]:
    """The initial-spacing lines: PASS for the closest pair, or WARN for each pair that
    starts closer than 2 r (the bodies would overlap at t = 0)."""
    if not spacing.pairs:
        return []
    lines = [f'Initial spacing (against 2 r = {spacing.need:.4g} m, safety.robot_radius)']
    close = spacing.close
    if not close:
        a, b, d = spacing.pairs[0]
        return lines + [f'  PASS closest starts {a} and {b}: {d:.4g} m']
    for a, b, d in close[:SHOWN_PAIRS]:
        lines.append(f'  WARN {a} and {b} start {d:.4g} m apart, closer than {spacing.need:.4g}'
                     ' m: their bodies would overlap at t = 0 (formation.initial_poses)')
    if len(close) > SHOWN_PAIRS:
        lines.append(f'  WARN ... and {len(close) - SHOWN_PAIRS} more pairs closer than '
                     f'{spacing.need:.4g} m')
    return lines


#: Close slot pairs named in the text (the closest first) and in --json.
SHOWN_PAIRS = 20
JSON_PAIRS = 1000


def scenario_period(report: FeasibilityReport, _slot: object) -> float:
    """Lap length [s] the breach times refer to (the breach times lie within one lap)."""
    return report.lap_period


def json_report(scenario: Scenario, report: FeasibilityReport,
                spacing: SlotSpacing) -> Dict[str, Any]:
    """The ``--json`` report: the conditions and bounds, a goal list's plan, the initial and
    the slot spacing."""
    out: Dict[str, Any] = json_ready(report.to_dict())
    if scenario.trajectory.type == 'goals':
        plan = goal_plan(scenario)
        out['plan'] = {'goals': [list(g) for g in scenario.trajectory.goals],
                       'length': plan.length, 'duration': plan.period,
                       'notes': list(plan.notes), 'problem': plan.problem}
    starts = start_spacing_of(scenario)
    out['initial_spacing'] = {'required': starts.need, 'too_close_count': len(starts.close),
                              'too_close': _pairs_json(starts.close)}
    out['slot_spacing'] = {'required': spacing.need,
                           'safety_enabled': scenario.barrier.enabled,
                           'fails': bool(spacing.close) and spacing.fails,
                           'too_close_count': len(spacing.close),
                           'too_close': _pairs_json(spacing.close)}
    return out


def _pairs_json(pairs: List[Tuple[str, str, float]]) -> List[Dict[str, Any]]:
    """The first JSON_PAIRS of ``pairs`` (a, b, distance [m]) for --json."""
    return [{'pair': [a, b], 'distance': d} for a, b, d in pairs[:JSON_PAIRS]]


#: ``--simulate`` without a value: the config's duration (no number a user can type).
CONFIG_DURATION = object()


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='check_formation',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('config', help='ROS 2 params file (config/*.yaml)')
    parser.add_argument('--json', action='store_true', help='print the report as JSON')
    parser.add_argument('--simulate', nargs='?', type=float, const=CONFIG_DURATION, metavar='S',
                        help='also simulate the start from the initial poses for S seconds '
                        '(default: the config duration) and report |omega_cmd| against w_max '
                        '(information only: the exit code stays that of the conditions)')
    parser.add_argument('-p', dest='overrides', action='append', default=[],
                        metavar='NAME:=VALUE', help=OVERRIDE_HELP)
    args = parser.parse_args(argv)
    if args.simulate is not None and args.simulate is not CONFIG_DURATION and not (
            math.isfinite(args.simulate) and args.simulate > 0):
        parser.error(f'--simulate {args.simulate}: seconds > 0')
    scenario = load_or_exit('check_formation', args.config, args.overrides)
    report = check_scenario(scenario)
    spacing = slot_spacing_of(scenario)
    transient = None
    separation = ''
    if args.simulate is not None:
        from formation_control.core.simulation.simulator import simulate
        seconds = scenario.duration if args.simulate is CONFIG_DURATION else args.simulate
        try:
            result = simulate(scenario, duration=seconds)
        except ParameterError as exc:
            fail('check_formation', str(exc))
        transient = result.summary()
        followers = len(result.names) - 1
        separation = (pairwise_left_out(followers) or result.separation().line()
                      if followers >= 2 else '')
    if args.json:
        out = json_report(scenario, report, spacing)
        if transient is not None:
            out['simulated'] = json_ready(transient)
            if separation:
                out['simulated_separation'] = separation
        print(json.dumps(out, indent=2))
    else:
        print(render(scenario, report, args.config, spacing))
        if transient is not None:
            print(render_transient(transient, seconds))
            if separation:
                print(f'  {separation}')
        elif report.ok:
            print('Note: the conditions are asymptotic; --simulate checks the start from the '
                  'configured initial poses too')
    return 0 if report.ok and not (spacing.close and spacing.fails) else 1


def _rearmed_text(r: Dict[str, Any]) -> str:
    """The re-armed promise of one simulated robot, in words."""
    settle, held = r.get('T_D_rearmed'), r.get('D_rearmed_held')
    if settle is None:
        return '; D <= b_D re-armed: never (b_D not above the equilibrium, or (9) fails)'
    if held is None:
        return f'; D <= b_D from T_D_rearmed = {settle:.2f} s, after the run: not decided'
    out = r.get('last_outside_5')
    since = f'outside (5) last at t = {out:.2f} s, ' if out is not None else ''
    return (f'; {since}D <= b_D from T_D_rearmed = {settle:.2f} s: '
            + ('held' if held == 'yes' else 'BROKEN'))


def render_transient(summary: Dict[str, Any], seconds: float) -> str:
    """The ``--simulate`` lines: per robot, largest |omega_cmd| and w_max violations."""
    lines = [f'Simulated from the initial poses ({seconds:g} s, offline simulator)']
    bad = []
    for name, r in summary.items():
        first = r['first_omega_violation_time']
        verdict = 'ok  ' if not r['omega_violation_steps'] else 'WARN'
        lines.append(f'  {verdict} {name}: max |omega_cmd| = {r["max_abs_omega_cmd"]:.4g} rad/s '
                     f'(w_max {r["omega_max"]:g}), {r["omega_violation_steps"]} violation steps'
                     + (f', first at t = {first:.2f} s' if first is not None else '')
                     + _rearmed_text(r))
        if r['omega_violation_steps']:
            bad.append(name)
    lines.append('  w_max exceeded by ' + ', '.join(bad) if bad
                 else '  no w_max violation in the simulated run')
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
