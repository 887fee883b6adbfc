"""``report.md`` of an :class:`~formation_control.analysis.metrics.Analysis`: the run in a page."""
from __future__ import annotations

from typing import List, Optional, Sequence

from formation_control.analysis.compare import Comparison
from formation_control.analysis.metrics import Analysis


def _f(value: Optional[float], fmt: str = '.4g', unit: str = '') -> str:
    if value is None:
        return '-'
    return f'{value:{fmt}}{(" " + unit) if unit else ""}'


def render_markdown(analysis: Analysis, figures: Sequence[str] = (),
                    comparison: Optional[Comparison] = None) -> str:
    """A short Markdown report: verdict, per-robot table, every violation, the comparison with
    a baseline run (if any), the figures."""
    bag = analysis.bag
    lines: List[str] = [f'# Run report: `{bag.path}`', '']
    total = sum(t.count for t in bag.topics.values())
    lines.append(f'{total} messages on {len(bag.topics)} topics, {len(bag.robots)} robots, '
                 f'sample time {analysis.tau:g} s.')
    if bag.truncated:
        lines += ['', f'**Truncated bag**: {bag.truncation_reason}. Everything up to the last '
                  'complete chunk is analysed.']
    for topic, why in sorted(bag.skipped.items()):
        lines.append(f'- skipped `{topic}`: {why}')
    bad = analysis.violating_robots
    lines += ['', '**w_max violations: ' + (', '.join(bad) if bad else 'none') + '**', '',
              '| robot | samples | max \\|v\\| [m/s] | max \\|omega_cmd\\| [rad/s] | w_max '
              '| violation steps | wheel-saturated steps | b_D [m] | within b_D from [s] '
              '| b_etheta [rad] | within b_etheta from [s] | final D [m] '
              '| max deviation from offline |',
              '|' + '---|' * 13]
    for name, m in analysis.robots.items():
        lines.append(
            f'| {name} | {m.samples} | {m.max_abs_v:.4f} | {m.max_abs_omega_cmd:.4g} | '
            f'{_f(m.omega_max, "g")} | {m.omega_violation_steps} | '
            f'{m.wheel_saturation_steps} | {_f(m.b_D)} | {_f(m.time_within_b_D, ".2f")} | '
            f'{_f(m.b_e_theta)} | {_f(m.time_within_b_e_theta, ".2f")} | {_f(m.final_D)} | '
            f'{_f(m.max_pose_deviation_from_offline, ".2e")} |')
    episodes = [(n, v) for n, m in analysis.robots.items() for v in m.violations]
    if episodes:
        lines += ['', '## Violations of w_max', '',
                  '| robot | start [s] | step | end [s] | steps | place (x, y) [m] '
                  '| peak \\|omega_cmd\\| [rad/s] |', '|' + '---|' * 7]
        for n, v in episodes:
            lines.append(f'| {n} | {v.start - analysis.t0:.2f} | {v.start_step} | '
                         f'{_f(None if v.end is None else v.end - analysis.t0, ".2f")} | '
                         f'{v.steps} | ({v.x:.3f}, {v.y:.3f}) | {v.peak:.4g} |')
    if comparison is not None:
        lines += ['', f'## Against the baseline `{comparison.baseline}`', '',
                  f'**{"within" if comparison.within else "OUTSIDE"} {comparison.factor:g} b_D '
                  'after settling**', '',
                  '| robot | b_D [m] | from t [s] | samples | max \\|D - D_base\\| [m] '
                  '| mean [m] | limit [m] | max D [m] | max D baseline [m] | |',
                  '|' + '---|' * 10]
        for r in comparison.robots.values():
            lines.append(f'| {r.name} | {r.b_D:.4g} | {r.settle_time:.2f} | {r.samples} | '
                         f'{r.max_abs_D_difference:.4g} | {r.mean_abs_D_difference:.4g} | '
                         f'{r.limit:.4g} | {r.max_D:.4g} | {r.max_D_baseline:.4g} | '
                         f'{"ok" if r.within else "EXCEEDED" if r.judged else "not judged"} |')
        for r in comparison.robots.values():
            if not r.judged:
                lines.append(f'\n{r.name}: {r.reason}.')
    if figures:
        lines += ['', '## Figures', '']
        lines += [f'![{f}]({f})' for f in figures]
    return '\n'.join(lines) + '\n'
