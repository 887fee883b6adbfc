"""What a sweep found, in words: ``report.md`` and the counterexample configs.

A **counterexample** is a scenario where every condition passes (the overall verdict is PASS)
and yet, within the duration, a bound of Theorem 1 is broken after its settle time (D above
b_D after T_D, or |e_theta| above b_e_theta after T_e_theta), or a command asks for more than
w_max. Each is written as a complete params file that ``simulate`` runs as it ran here.
"""
from __future__ import annotations

import math
import statistics
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import yaml

from formation_control.core.config.parser import rate_limit_value, ros_params_document
from formation_control.sweep.evaluate import (FAIL, INVALID, PASS, SweepRow, SweepSpec,
                                              sample_scenario)
from formation_control.sweep.space import VaryRange

VERDICTS = (PASS, FAIL, INVALID)


@dataclass(frozen=True)
class Counterexample:
    """A PASS scenario that broke what the theorem promises: ``broken`` names what."""

    row: SweepRow
    broken: Tuple[str, ...]


def broken_promises(row: SweepRow) -> Tuple[str, ...]:
    """What a scenario broke: 'b_D', 'b_e_theta' (after the settle time), 'b_D re-armed'
    (after T_D_rearmed), 'w_max'."""
    m = row.measured
    if m is None:
        return ()
    out = []
    if m.D_bound_held == 'no':
        out.append('b_D')
    if m.e_theta_bound_held == 'no':
        out.append('b_e_theta')
    if m.D_rearmed_held == 'no':
        out.append('b_D re-armed')
    if m.violation_steps:
        out.append('w_max')
    return tuple(out)


def counterexamples(rows: Sequence[SweepRow]) -> List[Counterexample]:
    """The counterexamples among ``rows``, in sample order."""
    return [Counterexample(r, broken_promises(r)) for r in rows
            if r.verdicts.overall == PASS and broken_promises(r)]


def counterexample_config(spec: SweepSpec, row: SweepRow, config: str) -> str:
    """The params file of a counterexample: the sample's parameters, starts and horizon."""
    params, _ = sample_scenario(spec, spec.sample(row.sample))
    document: Dict[str, Any] = ros_params_document(
        {k: v for k, v in params.items() if v is not None})
    head = (f'# sweep counterexample: sample {row.sample} of {config} (seed {spec.seed}): '
            f'{", ".join(broken_promises(row))} broken although every condition passes.\n'
            '# Reproduce: simulate THIS_FILE\n')
    return head + yaml.safe_dump(document, sort_keys=False, default_flow_style=None, width=99)


def write_counterexamples(spec: SweepSpec, found: Sequence[Counterexample], config: str,
                          out: Path, limit: int = 10_000) -> List[Path]:
    """``out/counterexamples/sample_<n>.yaml`` for every counterexample (the first ``limit``:
    a folder of more files is no help to anyone; ``summary.json`` lists them all)."""
    if not found:
        return []
    folder = out / 'counterexamples'
    folder.mkdir(exist_ok=True)
    paths = []
    for c in found[:limit]:
        path = folder / f'sample_{c.row.sample}.yaml'
        path.write_text(counterexample_config(spec, c.row, config))
        paths.append(path)
    return paths


#: A promise broken only before this instant [s] is counted as a start transient.
START_TRANSIENT = 1.0


def _instant(row: SweepRow, promise: str) -> float:
    """When a row broke ``promise``: the last instant above b_D / b_e_theta, the first w_max
    violation [s]."""
    m = row.measured
    assert m is not None
    return {'b_D': m.D_broken_until, 'b_e_theta': m.e_theta_broken_until,
            'b_D re-armed': m.T_D_rearmed, 'w_max': m.first_violation_time}[promise]


def counterexample_table(found: Sequence[Counterexample]) -> List[str]:
    """Per promise: how many counterexamples broke it, and how many only at the start."""
    lines = ['| promise | broken in | of them only before t = '
             f'{START_TRANSIENT:g} s | median instant [s] |', '|---|---|---|---|']
    for promise, instant in (('b_D', 'last above'), ('b_e_theta', 'last above'),
                             ('b_D re-armed', 'T_D_rearmed'), ('w_max', 'first violation')):
        times = [_instant(c.row, promise) for c in found if promise in c.broken]
        if not times:
            continue
        early = sum(t < START_TRANSIENT for t in times)
        lines.append(f'| {promise} | {len(times)} | {early} | {statistics.median(times):.2f} '
                     f'({instant}) |')
    return lines


def _share(part: int, whole: int) -> str:
    return f'{part} / {whole} ({100.0 * part / whole:.1f} %)' if whole else '-'


def verdict_table(rows: Sequence[SweepRow]) -> List[str]:
    """Per verdict, and within it inside and outside Assumption 1 (5) at t = 0: scenarios,
    and how often each promise held where it was decided."""
    lines = ['| verdict | (5) at t = 0 | scenarios | D <= b_D after T_D | D <= b_D after '
             'T_D_rearmed | \\|e_theta\\| <= b_e_theta after T_e_theta | no w_max '
             'violation |', '|---|---|---|---|---|---|---|']
    for verdict in VERDICTS:
        mine = [r for r in rows if r.verdicts.overall == verdict]
        if verdict == INVALID:
            lines.append(f'| {verdict} | - | {len(mine)} | - | - | - | - |')
            continue
        for where, cond in (('inside', PASS), ('outside', FAIL), ('all', None)):
            part = [r for r in mine if cond is None or r.verdicts.cond_5 == cond]
            ms = [r.measured for r in part if r.measured is not None]
            d = [m for m in ms if m.D_bound_held]
            a = [m for m in ms if m.D_rearmed_held]
            e = [m for m in ms if m.e_theta_bound_held]
            lines.append(
                f'| {verdict} | {where} | {len(part)} '
                f'| {_share(sum(m.D_bound_held == "yes" for m in d), len(d))} '
                f'| {_share(sum(m.D_rearmed_held == "yes" for m in a), len(a))} '
                f'| {_share(sum(m.e_theta_bound_held == "yes" for m in e), len(e))} '
                f'| {_share(sum(m.violation_steps == 0 for m in ms), len(ms))} |')
    return lines


def tightest(rows: Sequence[SweepRow]) -> Optional[SweepRow]:
    """The PASS row whose D came closest to (or went farthest past) its bound after T_D."""
    ranked = [r for r in rows if r.verdicts.overall == PASS and r.measured is not None
              and not math.isnan(r.measured.D_ratio)]
    return max(ranked, key=lambda r: r.measured.D_ratio if r.measured else 0.0, default=None)


def _law(spec: SweepSpec) -> str:
    """The controller law the sweep ran (``controller.theta_d_rate_limit``; offline, auto is
    the paper's)."""
    given = spec.base.get('controller.theta_d_rate_limit')
    value = rate_limit_value('auto' if given is None else given)
    return ('theta_d_hat clipped to Omega_max before (12): |omega| <= w_max by construction '
            '(controller.theta_d_rate_limit on)' if value == 'on' else
            f"the paper's (12), theta_d_hat unclipped (controller.theta_d_rate_limit {value})")


def _values(ranges: Sequence[VaryRange], row: SweepRow) -> str:
    return ', '.join(f'{r.name} = {v:.6g}' for r, v in zip(ranges, row.values))


def render(spec: SweepSpec, rows: Sequence[SweepRow], found: Sequence[Counterexample],
           written: Sequence[Path], config: str, command: str, run: Dict[str, Any],
           figures: Sequence[str]) -> str:
    """``report.md``."""
    count = len(rows)
    ranges = spec.ranges
    starts = (f'random, uniform within {spec.pose_radius:g} m of each slot at t = 0, any '
              'heading' if spec.pose_radius is not None else 'as in the config')
    lines = [f'# Sweep of {config}: {count} scenarios', '', f'    {command}', '',
             f'- seed {spec.seed}; duration '
             f'{"as in the config" if spec.duration is None else f"{spec.duration:g} s"}; '
             f'follower starts {starts}',
             f'- law: {_law(spec)}',
             f'- ran on {run["where"]} in {run["seconds"]:.1f} s '
             f'({run["robot_steps"]:.3e} robot-steps, {run["rate"]:.3e} robot-steps/s)', '',
             '| varied | from | to |', '|---|---|---|']
    lines += [f'| `{r.name}` | {r.low:g} | {r.high:g} |' for r in ranges]
    lines += ['', '## Verdicts and the bounds', '',
              'A promise counts where it was decided within the duration: a robot whose '
              'settle time lies past the duration is left out of that column.', '']
    lines += verdict_table(rows)
    best = tightest(rows)
    if best is not None and best.measured is not None:
        ratios = [r.measured.D_ratio for r in rows if r.verdicts.overall == PASS
                  and r.measured is not None and not math.isnan(r.measured.D_ratio)]
        lines += ['', 'Tightest, over the robots whose T_D lies within the duration: D after '
                  f'T_D reached {best.measured.D_ratio:.4f} of b_D '
                  f'(sample {best.sample}: {_values(ranges, best)}); median over the PASS '
                  f'scenarios {statistics.median(ratios):.4f}.']
    invalid = Counter(r.reason for r in rows if r.verdicts.overall == INVALID)
    if invalid:
        lines += ['', 'Refused samples, by reason (most common first):', '']
        lines += [f'- {n} x {reason}' for reason, n in invalid.most_common(5)]
    lines += ['', '## Counterexamples', '']
    if not found:
        lines.append('None: every scenario whose conditions all pass kept w_max, and every '
                     'bound that was decided within the duration (see the table above for how '
                     'many were).')
    else:
        kinds = Counter(k for c in found for k in c.broken)
        lines.append(f'{len(found)} scenarios pass every condition and break a promise ('
                     + ', '.join(f'{k}: {n}' for k, n in sorted(kinds.items())) + '). '
                     f'{len(written)} configs in `counterexamples/`'
                     + ('' if len(written) == len(found) else ' (the first ones)')
                     + ', each run by `simulate counterexamples/sample_N.yaml`.')
        lines += [''] + counterexample_table(found)
        lines += ['', '| sample | broken | values | D after T_D / b_D | broken until [s] '
                  '| w_max steps |', '|---|---|---|---|---|---|']
        for c in found[:20]:
            m = c.row.measured
            assert m is not None
            until = max((t for t in (m.D_broken_until, m.e_theta_broken_until) if t == t),
                        default=math.nan)
            first = (f' (first at {m.first_violation_time:.2f})' if m.violation_steps
                     else '')
            lines.append(f'| {c.row.sample} | {", ".join(c.broken)} | {_values(ranges, c.row)} '
                         f'| {m.D_ratio:.4f} | {"-" if until != until else f"{until:.2f}"} '
                         f'| {m.violation_steps}{first} |')
    lines += ['', '## Figures', '']
    lines += [f'![{name}]({name})' for name in figures]
    return '\n'.join(lines) + '\n'
