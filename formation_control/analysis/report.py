"""``report.md`` of an :class:`~formation_control.analysis.metrics.Analysis`: the run in a page.

What was run (config, time mode, layout, duration, commit, date), the verdict, the paper's
conditions with their verdicts and the ultimate bounds, the virtual leader apart from the
followers, every violation, the checker's warnings, the comparison with a baseline run, the
figures. Every column says its unit.
"""
from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from formation_control.core.reference.envelope import EnvelopeWatch
from formation_control.presentation.checker_line import counted, separation_part
from formation_control.analysis.compare import Comparison
from formation_control.analysis.metrics import Analysis, RobotMetrics
from formation_control.bag.reader import LEADER
from formation_control.core.reference.feasibility import FeasibilityReport
from formation_control.core.topics import CLOCK_TOPIC

#: What each figure of :mod:`formation_control.analysis.plots` shows.
FIGURE_CAPTIONS = {
    'trajectories.png': 'Trajectories and the formation at the times written (cf. Figs. 5, 10, '
                        '11)',
    'errors.png': 'Error terms e_x, e_y, D, e_theta (cf. Fig. 6)',
    'bounds.png': 'D and |e_theta| against the ultimate bounds b_D, b_e_theta (cf. Fig. 8)',
    'velocities.png': 'Inputs v, omega, commanded and applied, against v_max, w_max (cf. Figs. '
                      '7, 12)',
    'wheels.png': 'Wheel speeds, applied and commanded, against the motor limit',
    'scene.png': 'The markers of /formation/markers at a few instants',
    'separation.png': 'Distance of each follower to its nearest other follower, against the '
                      'contact distance 2 r',
}


@dataclass
class ReportContext:
    """What the report says besides the analysis: where the config came from, the run's
    recorded description, the feasibility check of the config, the checker's summary, the
    warnings ``analyze`` printed."""

    config: str = ''
    run: Dict[str, Any] = field(default_factory=dict)
    feasibility: Optional[FeasibilityReport] = None
    checker: Optional[Dict[str, Any]] = None
    warnings: List[str] = field(default_factory=list)
    #: a realtime run slower than tau, in words (a finding, not a mismatch); '' otherwise
    slow: str = ''


def _f(value: Optional[float], fmt: str = '.4g') -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '-'
    return f'{value:{fmt}}'


def _cell(text: str) -> str:
    """A table cell: every '|' in it escaped (once), no line break."""
    return ' '.join(str(text).replace('\\|', '|').replace('|', '\\|').split())


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> List[str]:
    return ['| ' + ' | '.join(_cell(h) for h in header) + ' |', '|' + '---|' * len(header)] + [
        '| ' + ' | '.join(_cell(c) for c in row) + ' |' for row in rows]


def _what_was_run(analysis: Analysis, context: ReportContext) -> List[str]:
    bag, run = analysis.bag, context.run
    total = sum(t.count for t in bag.topics.values())
    leader = bag.robots.get(LEADER)
    recorded = (float(leader.t[-1] - analysis.t0) if leader is not None and leader.t.size
                else None)
    duration = run.get('duration')
    rows: List[Tuple[str, str]] = [
        ('config', f'`{run["config"]}`' if run.get('config') else '-'),
        ('config used by this report', context.config or 'none (D, bounds and the offline '
         'comparison left out)'),
        ('time mode', str(run.get('time_mode') or _time_mode(bag))),
        ('layout', str(run.get('layout', '-'))),
        ('duration [s]', (f'{duration} asked, ' if duration else '')
         + (f'{recorded:.2f} recorded (leader odometry)' if recorded is not None else '-')),
        ('commit', f'`{run["commit"]}`' if run.get('commit') else '-'),
        ('date', str(run.get('date', '-'))),
        ('bag', f'`{bag.path}`: {total} messages on {len(bag.topics)} topics'),
        ('followers', ', '.join(analysis.followers) or 'none'),
        ('sample time tau [s]', f'{analysis.tau:g}'),
    ]
    return ['## What was run', ''] + _table(('', ''), rows)


def _time_mode(bag: Any) -> str:
    log_time = bag.custom_data.get('formation_control.log_time')
    if log_time == 'header':
        return 'lockstep (header-stamped bag)'
    if CLOCK_TOPIC in bag.topics:
        return 'lockstep (/clock recorded)'
    return '-'


def _verdict(analysis: Analysis, context: ReportContext) -> List[str]:
    bad = [n for n in analysis.violating_robots if n != LEADER]
    parts = ['w_max exceeded by ' + ', '.join(
        f'{n} ({analysis.robots[n].omega_violation_steps} steps)' for n in bad)
        if bad else 'no follower exceeds w_max' if analysis.omega_max is not None
        else f'w_max not judged: {analysis.w_max_source}']
    if LEADER in analysis.violating_robots:
        parts.append(f'the virtual leader exceeds w_max in '
                     f'{analysis.robots[LEADER].omega_violation_steps} steps')
    parts.append(_wheel_verdict(analysis))
    parts += analysis.unanswered
    if context.checker is not None:
        parts += counted(context.checker)
    if context.slow:
        parts.append(context.slow)
    ignored = analysis.bag.ignored_count
    if ignored:
        parts.append(f'{ignored} recorded messages ignored, as the nodes would refuse them '
                     '(see Warnings)')
    if analysis.separation is not None:
        parts.append(_separation_verdict(analysis))
    return [f'**{"; ".join(parts)}.**']


def _wheel_verdict(analysis: Analysis) -> str:
    """Who needed the wheel clamp (1); the followers it cannot be judged for (no config and
    no wheel topic) are named, not counted as never needing it."""
    saturated = [n for n, m in analysis.robots.items() if m.wheel_saturation_steps]
    unjudged = [n for n in analysis.followers
                if n in analysis.robots and not analysis.robots[n].wheel_saturation_judged]
    if saturated:
        return 'wheel clamp (1) needed by ' + ', '.join(saturated)
    if unjudged and len(unjudged) == len(analysis.followers):
        return 'the wheel clamp (1) not judged (no config and no wheel topic)'
    if unjudged:
        return ('the wheel clamp (1) never needed where judged; not judged for '
                + ', '.join(unjudged) + ' (no config and no wheel topic)')
    return 'the wheel clamp (1) never needed'


def _separation_verdict(analysis: Analysis) -> str:
    report = analysis.separation
    assert report is not None
    closest = report.closest
    assert closest is not None
    where = f'{closest.a}-{closest.b} {closest.minimum:.3f} m at t = {closest.time:.2f} s'
    if report.episodes:
        # in the words of the run's last line
        return separation_part({'separation': report.to_dict()})[0]
    if math.isnan(report.contact):
        return f'closest followers {where} (no config: 2 r unknown)'
    return f'no follower pair below 2 r = {report.contact:g} m (closest {where})'


def _separation(analysis: Analysis) -> List[str]:
    """Closest approach of every pair, each episode below 2 r."""
    report = analysis.separation
    if report is None:
        return []
    scenario = analysis.scenario
    on = scenario is not None and scenario.barrier.enabled
    lines = ['', '## Separation of the followers', '',
             f'Centre-to-centre distance of every follower pair at the odometry stamps, against '
             f'2 r = {report.contact:g} m (safety.robot_radius); collision avoidance '
             f'{"on" if on else "off"}.', '']
    pairs = sorted(report.pairs, key=lambda p: p.minimum)
    shown = pairs[:10]
    lines += _table(('pair', 'closest [m]', 'at t [s]', 'episodes below 2 r'),
                    [(f'{p.a}-{p.b}', f'{p.minimum:.4f}', f'{p.time:.2f}', str(len(p.episodes)))
                     for p in shown])
    if len(pairs) > len(shown):
        lines += ['', f'({len(pairs) - len(shown)} more pairs, all farther apart: see '
                  'summary.json)']
    episodes = [(p, e) for p in pairs for e in p.episodes]
    if episodes:
        lines += ['', 'Contact episodes:', '']
        lines += _table(('pair', 'start [s]', 'end [s]', 'closest [m]', 'at t [s]'),
                        [(f'{p.a}-{p.b}', f'{e.start:.2f}', f'{e.end:.2f}', f'{e.minimum:.4f}',
                          f'{e.time:.2f}') for p, e in episodes])
    return lines


def _slow_offline(analysis: Analysis, context: ReportContext) -> List[str]:
    """A slow realtime run: how far it was from offline, and that its rate explains it."""
    if not context.slow:
        return []
    gaps = [m.max_position_deviation_from_offline for m in analysis.robots.values()
            if m.max_position_deviation_from_offline is not None]
    far = (f'it was up to {max(gaps):.3g} m from the offline simulation' if gaps
           else 'no offline comparison was made')
    from formation_control.analysis.provenance import robot_rates
    rates = robot_rates(analysis.bag)
    each = ', '.join(f'{name} {rates[name]:.1f}' for name in
                     [n for n in [LEADER] + analysis.followers if n in rates])
    return [f'**A slow run**: {context.slow}. Odometry per robot [Hz]: {each}. Each robot '
            f'integrated over the time that really passed, so {far}; the offline simulator '
            'steps every tau, and the rate explains the difference (the same config in '
            'lockstep equals offline to 1e-9 m).', '']


def _promises(context: ReportContext) -> List[str]:
    """The re-armed promise per robot, as the checker worked it out live (its summary)."""
    robots = (context.checker or {}).get('robots')
    if not isinstance(robots, dict):
        return []
    rows = []
    for name, r in robots.items():
        p = r.get('promise') if isinstance(r, dict) else None
        if not isinstance(p, dict):
            continue
        held = {'yes': 'held', 'no': f'broken at t = {_f(p.get("broken_at"), ".2f")} s',
                None: 'not reached'}.get(p.get('held'), '?')
        rows.append((name, _f(p.get('b_D')), _f(p.get('last_outside_5'), '.2f'),
                     _f(p.get('T_D_rearmed'), '.2f'), held, _f(p.get('max_D_after'))))
    if not rows:
        return []
    return ['', '## The settle promise, re-armed (checker, live)', '',
            'D <= b_D from T_D_rearmed = t_x + T(D(t_x)) on, t_x the last instant the robot '
            'was outside Assumption 1 (5) (cos e_theta < delta_theta; - : never) and T(D) the '
            'settle time of the comparison system of (19).', ''] + _table(
                ('robot', 'b_D [m]', 'outside (5) last [s]', 'T_D_rearmed [s]', 'promise',
                 'max D after [m]'), rows)


def _conditions(report: FeasibilityReport) -> List[str]:
    rows = [(c.equation, c.description, f'{c.lhs_text} = {_f(c.lhs)}', c.relation,
             f'{c.rhs_text} = {_f(c.rhs)}', 'PASS' if c.holds else 'FAIL')
            for c in report.conditions]
    lines = ['## The paper\'s conditions for this config', '']
    lines += _table(('eq.', 'condition', 'value', '', 'limit', 'verdict'), rows)
    lines += ['', f'Result: **{"PASS" if report.ok else "FAIL"}** (every condition and every '
              'slot; `check_formation CONFIG` prints the per-slot check).', '',
              'Ultimate bounds (21), (22), (27), (28):', '']
    lines += _table(('robot', '\\|v_traj^sup\\| [m/s]', 'b_D [m]', 'T_D [s]', 'b_e_theta [rad]',
                     'T_e_theta [s]'),
                    [(name, _f(b.v_traj_sup), _f(b.b_D), _f(b.T_D), _f(b.b_e_theta),
                      _f(b.T_e_theta)) for name, b in report.bounds.items()])
    return lines


ROBOT_COLUMNS: 'OrderedDict[str, Any]' = OrderedDict((
    ('samples', lambda m: str(m.samples)),
    ('max \\|v\\| [m/s]', lambda m: f'{m.max_abs_v:.4f}'),
    ('max \\|omega_cmd\\| [rad/s]', lambda m: f'{m.max_abs_omega_cmd:.4g}'),
    ('w_max [rad/s]', lambda m: _f(m.omega_max, 'g')),
    ('violation steps', lambda m: str(m.omega_violation_steps)
     if m.omega_max is not None else '-'),
    ('wheel-clamped steps', lambda m: str(m.wheel_saturation_steps)
     if m.wheel_saturation_judged else '-'),
    ('b_D [m]', lambda m: _f(m.b_D)),
    ('within b_D from [s]', lambda m: _f(m.time_within_b_D, '.2f')),
    ('b_e_theta [rad]', lambda m: _f(m.b_e_theta)),
    ('within b_e_theta from [s]', lambda m: _f(m.time_within_b_e_theta, '.2f')),
    ('final D [m]', lambda m: _f(m.final_D)),
    ('max \\|D - D_offline\\| [m]', lambda m: _f(m.max_D_deviation_from_offline, '.2e')),
    ('max position deviation from offline [m]',
     lambda m: _f(m.max_position_deviation_from_offline, '.2e')),
))


def _robot_rows(robots: Sequence[RobotMetrics]) -> List[List[str]]:
    return [[m.name] + [cell(m) for cell in ROBOT_COLUMNS.values()] for m in robots]


def _warnings(analysis: Analysis, context: ReportContext) -> List[str]:
    lines: List[str] = []
    for w in context.warnings:
        lines.append(f'- analyze: {w}')
    grouped: Dict[Tuple[str, int], List[Any]] = {}
    for d in analysis.bag.diagnostics:
        if d.level > 0 and d.name.startswith('checker'):
            grouped.setdefault((d.name, d.level), []).append(d)
    level_names = {1: 'WARN', 2: 'ERROR', 3: 'STALE'}
    for (name, level), samples in sorted(grouped.items()):
        first, last = samples[0], samples[-1]
        lines.append(f'- {name} ({level_names.get(level, level)}, {len(samples)} diagnostics '
                     f'from t = {first.t - analysis.t0:.2f} s): {last.message}')
    if context.checker is not None:
        for f in context.checker.get('foreign_publishers') or []:
            if isinstance(f, dict):
                lines.append(f'- checker: foreign publisher {f.get("node", "?")} on '
                             f'{f.get("topic", "?")}')
    return lines + _envelope_warnings(analysis)


def _envelope_warnings(analysis: Analysis) -> List[str]:
    """A robot leader (trajectory.type external): each stretch the recorded leader spent
    outside the envelope the formation was checked for, found in the bag as the checker finds
    it live."""
    scenario = analysis.scenario
    leader = analysis.bag.robots.get(LEADER)
    if scenario is None or not scenario.trajectory.external or leader is None:
        return []
    reference = scenario.trajectory
    watch = EnvelopeWatch(reference.max_speed, reference.min_turn_radius)
    for t, x, y, theta in zip(leader.t, leader.x, leader.y, leader.theta):
        watch.offer(float(t) - analysis.t0, float(x), float(y), float(theta))
    lines = []
    for e in watch.episodes:
        end = 'the end' if math.isnan(e['end']) else f't = {e["end"]:.2f} s'
        lines.append(f'- leader outside its envelope ({reference.max_speed:g} m/s, turns >= '
                     f'{reference.min_turn_radius:g} m) from t = {e["start"]:.2f} s to {end}: '
                     f"{watch.extremes(e)}; the formation's guarantees do not hold there")
    return lines


def _leader_section(analysis: Analysis, header: List[str]) -> List[str]:
    """The leader's table: the virtual leader on x_d, or the robot relayed as the leader."""
    lines: List[str] = []
    leader = analysis.robots.get(LEADER)
    external = analysis.scenario is not None and analysis.scenario.trajectory.external
    if leader is not None and external:
        lines += ['', '## Leader (a robot)', '', 'The robot relayed as the leader '
                  '(trajectory.type external: no x_d, so no D); the conditions above are '
                  'those of its envelope.', '']
        lines += _table(header, _robot_rows([leader]))
    elif leader is not None:
        lines += ['', '## Virtual leader', '', 'The unicycle tracking x_d(t) (no body, not a '
                  'follower); D is its distance from x_d(t_k).', '']
        lines += _table(header, _robot_rows([leader]))
    return lines


def render_markdown(analysis: Analysis, figures: Sequence[str] = (),
                    comparison: Optional[Comparison] = None,
                    context: Optional[ReportContext] = None) -> str:
    """The report: what was run, verdict, conditions and bounds, the leader, the followers,
    every violation, warnings, the comparison with a baseline run (if any), the figures."""
    context = context or ReportContext()
    bag = analysis.bag
    name = context.run.get('config') or Path(context.config).name or bag.path.name
    lines: List[str] = [f'# Run report: {name}, {context.run.get("time_mode") or "run"} of '
                        f'{len(analysis.followers)} followers', '']
    lines += _verdict(analysis, context) + ['']
    lines += _what_was_run(analysis, context)
    if bag.truncated:
        lines += ['', f'**Truncated bag**: {bag.truncation_reason}. Everything up to the last '
                  'complete chunk is analysed.']
    for topic, why in sorted(bag.skipped.items()):
        lines.append(f'- skipped `{topic}`: {why}')
    if context.feasibility is not None:
        lines += [''] + _conditions(context.feasibility)
    header = ['robot'] + list(ROBOT_COLUMNS)
    lines += _leader_section(analysis, header)
    followers = [analysis.robots[n] for n in analysis.followers if n in analysis.robots]
    lines += ['', f'## Followers ({len(followers)})', '']
    if followers:
        lines += ['D is the distance from the slot (36) around the recorded leader pose; the '
                  'offline columns compare with the offline simulator of the same config at '
                  'the same stamps.', '']
        lines += _slow_offline(analysis, context)
        lines += _table(header, _robot_rows(followers))
    else:
        lines.append('No follower in the bag.')
    lines += _separation(analysis)
    lines += _promises(context)
    episodes = [(n, v) for n, m in analysis.robots.items() for v in m.violations]
    if episodes:
        lines += ['', '## Violations of w_max', '']
        lines += _table(('robot', 'start [s]', 'step', 'end [s]', 'steps', 'place (x, y) [m]',
                         'peak \\|omega_cmd\\| [rad/s]'),
                        [(n, f'{v.start - analysis.t0:.2f}', str(v.start_step),
                          _f(None if v.end is None else v.end - analysis.t0, '.2f'),
                          str(v.steps), f'({v.x:.3f}, {v.y:.3f})', f'{v.peak:.4g}')
                         for n, v in episodes])
    warnings = _warnings(analysis, context)
    lines += ['', '## Warnings', ''] + (warnings or ['None.'])
    if comparison is not None:
        lines += _comparison(comparison)
    if figures:
        lines += ['', '## Figures', '']
        for f in figures:
            caption = FIGURE_CAPTIONS.get(f, f)
            lines += [f'{caption}:', '', f'![{caption}]({f})', '']
    return '\n'.join(lines).rstrip('\n') + '\n'


def _comparison(comparison: Comparison) -> List[str]:
    lines = ['', f'## Against the baseline `{comparison.baseline}`', '',
             f'**{"within" if comparison.within else "OUTSIDE"} {comparison.factor:g} b_D '
             'after settling**', '']
    lines += _table(('robot', 'b_D [m]', 'from t [s]', 'samples', 'max \\|D - D_base\\| [m]',
                     'mean [m]', 'limit [m]', 'max D [m]', 'max D baseline [m]', 'verdict'),
                    [(r.name, f'{r.b_D:.4g}', f'{r.settle_time:.2f}', str(r.samples),
                      f'{r.max_abs_D_difference:.4g}', f'{r.mean_abs_D_difference:.4g}',
                      f'{r.limit:.4g}', f'{r.max_D:.4g}', f'{r.max_D_baseline:.4g}',
                      'ok' if r.within else 'EXCEEDED' if r.judged else 'not judged')
                     for r in comparison.robots.values()])
    for r in comparison.robots.values():
        if not r.judged:
            lines.append(f'\n{r.name}: {r.reason}.')
    return lines
