"""The sweep's figures (headless): each ``figure_*`` returns a matplotlib Figure, :func:`save_all`
writes them as PNG next to ``report.md``.

- ``D_vs_bound.png``: per scenario, the measured D against b_D, coloured by verdict; filled
  where D is the largest after the settle time T_D, hollow where T_D lies past the duration
  and D is the largest at t = duration;
- ``D_rearmed.png``: per scenario where it was decided, the largest D after T_D_rearmed over
  b_D of the same robot against T_D_rearmed;
- ``within_bounds.png``: per verdict, the share of scenarios within b_D at t = duration and
  after T_D (where decided);
- ``parameters.png``: D at t = duration over b_D against each varied parameter.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Dict, List, Sequence

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from formation_control.sweep.evaluate import FAIL, PASS, Measured, SweepRow  # noqa: E402
from formation_control.sweep.space import VaryRange  # noqa: E402

COLOURS = {PASS: (0.173, 0.627, 0.173), FAIL: (0.839, 0.153, 0.157)}


def _measured(rows: Sequence[SweepRow], verdict: str) -> List[Measured]:
    return [r.measured for r in rows if r.verdicts.overall == verdict and r.measured is not None]


def figure_d_vs_bound(rows: Sequence[SweepRow]) -> Figure:
    """Measured D [m] against b_D [m], one point per scenario."""
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    top, bottom = 0.0, math.inf
    for verdict, colour in COLOURS.items():
        ms = [m for m in _measured(rows, verdict) if math.isfinite(m.b_D) and m.b_D > 0
              and m.max_D_final > 0]
        after = [m for m in ms if math.isfinite(m.max_D_after_settle)]
        final = [m for m in ms if not math.isfinite(m.max_D_after_settle)]
        if after:
            ax.scatter([m.b_D for m in after], [m.max_D_after_settle for m in after], s=12,
                       color=colour, label=f'{verdict}: largest D after T_D ({len(after)})')
        if final:
            ax.scatter([m.b_D for m in final], [m.max_D_final for m in final], s=12,
                       facecolors='none', edgecolors=colour,
                       label=f'{verdict}: D at t = duration, T_D later ({len(final)})')
        top = max([top] + [m.b_D for m in ms])
        bottom = min([bottom] + [m.b_D for m in ms])
    if top > 0:
        ax.plot([bottom, top], [bottom, top], color='black', lw=0.8, label='D = b_D')
        ax.set_xscale('log')
        ax.set_yscale('log')
    ax.set_xlabel('b_D, largest over the robots [m]')
    ax.set_ylabel('measured D [m]')
    ax.set_title('Measured distance error against the ultimate bound')
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def figure_rearmed(rows: Sequence[SweepRow]) -> Figure:
    """Per scenario where the re-armed promise was decided: the largest D after T_D_rearmed
    over b_D of the same robot, against T_D_rearmed [s]."""
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    lowest, highest = 1.0, 1.0
    for verdict, colour in COLOURS.items():
        ms = [m for m in _measured(rows, verdict) if m.D_rearmed_held
              and math.isfinite(m.D_rearmed_ratio) and math.isfinite(m.T_D_rearmed)]
        if ms:
            held = sum(m.D_rearmed_held == 'yes' for m in ms)
            ratios = [m.D_rearmed_ratio for m in ms]
            lowest, highest = min([lowest] + ratios), max([highest] + ratios)
            ax.scatter([m.T_D_rearmed for m in ms], ratios, s=8, color=colour, alpha=0.5,
                       label=f'{verdict}: held in {held} of {len(ms)} decided')
    ax.axhline(1.0, color='black', lw=1.2, ls='--', label='D = b_D (above it: broken)')
    ax.set_xlabel('T_D_rearmed = t_x + T(D(t_x)), largest over the robots [s]')
    ax.set_ylabel('largest D after T_D_rearmed / b_D of the same robot')
    ax.set_title('The settle promise re-armed after the last instant outside (5)')
    span = max(highest - lowest, 0.05)
    ax.set_ylim(max(0.0, lowest - 0.1 * span), highest + 0.15 * span)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc='lower right')
    fig.tight_layout()
    return fig


def figure_within_bounds(rows: Sequence[SweepRow]) -> Figure:
    """Share of scenarios within b_D, per verdict."""
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    width = 0.38
    for k, verdict in enumerate(COLOURS):
        ms = [m for m in _measured(rows, verdict) if math.isfinite(m.b_D)]
        final = sum(m.max_D_final <= m.b_D for m in ms) / len(ms) if ms else 0.0
        decided = [m for m in ms if m.D_bound_held]
        after = (sum(m.D_bound_held == 'yes' for m in decided) / len(decided)
                 if decided else 0.0)
        bars = ax.bar([k - width / 2, k + width / 2], [final, after], width,
                      color=COLOURS[verdict], alpha=0.85)
        bars[1].set_hatch('//')
        for bar, n in zip(bars, (len(ms), len(decided))):
            ax.text(bar.get_x() + bar.get_width() / 2, bar.get_height() + 0.02, f'n = {n}',
                    ha='center', fontsize=8)
    ax.set_xticks(range(len(COLOURS)), [f'{v}\nD at t = duration | after T_D (hatched)'
                                        for v in COLOURS], fontsize=8)
    ax.set_ylim(0.0, 1.15)
    ax.set_ylabel('share within b_D')
    ax.set_title('Scenarios within the bound, by verdict')
    fig.tight_layout()
    return fig


def figure_parameters(ranges: Sequence[VaryRange], rows: Sequence[SweepRow]) -> Figure:
    """D at t = duration over b_D (log scale) against each varied parameter."""
    count = max(1, len(ranges))
    cols = min(2, count)
    lines = math.ceil(count / cols)
    fig, axes = plt.subplots(lines, cols, figsize=(5.2 * cols, 3.6 * lines), squeeze=False)
    for k in range(lines * cols):
        ax = axes[k // cols][k % cols]
        if k >= len(ranges):
            ax.set_visible(False)
            continue
        for verdict, colour in COLOURS.items():
            mine = [(row.values[k], row.measured) for row in rows
                    if row.verdicts.overall == verdict and row.measured is not None
                    and math.isfinite(row.measured.b_D) and row.measured.b_D > 0
                    and row.measured.max_D_final > 0]
            ax.scatter([v for v, _ in mine], [m.max_D_final / m.b_D for _, m in mine], s=8,
                       color=colour, label=verdict, alpha=0.6)
        ax.axhline(1.0, color='black', lw=0.8)
        ax.set_yscale('log')
        ax.set_xlabel(ranges[k].name)
        ax.set_ylabel('D at t = duration / b_D')
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle('Effect of the varied parameters (the line: D = b_D)')
    fig.tight_layout()
    return fig


def save_all(ranges: Sequence[VaryRange], rows: Sequence[SweepRow], out: Path) -> List[str]:
    """Write every figure into ``out``; returns their file names."""
    figures: Dict[str, Figure] = {'D_vs_bound.png': figure_d_vs_bound(rows),
                                  'D_rearmed.png': figure_rearmed(rows),
                                  'within_bounds.png': figure_within_bounds(rows)}
    if ranges:
        figures['parameters.png'] = figure_parameters(ranges, rows)
    for name, fig in figures.items():
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
    return list(figures)
