"""The separation figure of a run (separation.png): every pair's distance over time against the
contact distance 2 r, and the closest approaches marked on the trajectories.
"""
from __future__ import annotations

import math
from typing import Any, List, Tuple

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from formation_control.analysis.metrics import Analysis  # noqa: E402
from formation_control.analysis.figure_parts import colours_of, few_robots  # noqa: E402


#: Closest approaches marked on the trajectory figure at most (the closest first).
MAX_MARKED_APPROACHES = 6


CONTACT_COLOUR = '#d62728'


def closest_approaches(analysis: Analysis) -> List[Tuple[str, str, float, float, bool]]:
    """(a, b, distance [m], t [s from t0], contact) to mark: the closest instant of every
    contact episode below 2 r, else the closest pair of the run; closest first."""
    report = analysis.separation
    if report is None or not report.pairs:
        return []
    marks = [(p.a, p.b, e.minimum, e.time, True) for p in report.pairs for e in p.episodes]
    if not marks:
        closest = report.closest
        assert closest is not None
        marks = [(closest.a, closest.b, closest.minimum, closest.time, False)]
    return sorted(marks, key=lambda m: m[2])[:MAX_MARKED_APPROACHES]


def _mark_closest_approaches(analysis: Analysis, ax: Any) -> None:
    """Each closest approach: both robots joined at that instant; and a zoomed inset around the
    closest one with the robots' paths and their discs of radius r there."""
    samples = analysis.separation_samples
    marks = closest_approaches(analysis)
    if samples is None or not marks or analysis.separation is None:
        return
    t, x, y, names = samples
    colours = colours_of(analysis)
    for a, b, distance, when, contact in marks:
        k = int(np.argmin(np.abs(t - when)))
        i, j = names.index(a), names.index(b)
        ax.plot([x[k, i], x[k, j]], [y[k, i], y[k, j]], '-o',
                color=CONTACT_COLOUR if contact else '0.25', ms=7, mfc='none', mew=1.4, lw=1.2)
    contact_distance = analysis.separation.contact
    ax.plot([], [], '-o', color=CONTACT_COLOUR if marks[0][4] else '0.25', ms=6, mfc='none',
            label=(f'closest approach below 2 r = {contact_distance:g} m' if marks[0][4]
                   else 'closest approach of two followers'))
    a, b, distance, when, contact = marks[0]
    k = int(np.argmin(np.abs(t - when)))
    i, j = names.index(a), names.index(b)
    cx, cy = 0.5 * (x[k, i] + x[k, j]), 0.5 * (y[k, i] + y[k, j])
    radius = 0.5 * contact_distance if math.isfinite(contact_distance) else 0.5 * distance
    half = max(6.0 * radius, 2.0 * distance, 1e-3)
    # the inset in the corner of the plotted data farthest from the approach
    box = ax.dataLim
    fx = (cx - box.x0) / max(box.width, 1e-9)
    fy = (cy - box.y0) / max(box.height, 1e-9)
    left = 0.03 if fx > 0.5 else 0.59
    bottom = 0.59 if fy < 0.5 else 0.03
    inset = ax.inset_axes([left, bottom, 0.38, 0.38])
    window = np.abs(t - when) <= max(2.0, 40.0 * (t[1] - t[0]) if t.size > 1 else 2.0)
    for n, name in enumerate(names):
        inset.plot(x[window, n], y[window, n], lw=1.0, color=colours[name], gid=name)
    for n, name in ((i, a), (j, b)):
        rgb = to_rgb(colours[name])
        inset.add_patch(Circle((x[k, n], y[k, n]), radius, facecolor=(*rgb, 0.2),
                               edgecolor=rgb, lw=1.2, gid=name))
    inset.plot([x[k, i], x[k, j]], [y[k, i], y[k, j]], '-', lw=1.0,
               color=CONTACT_COLOUR if contact else '0.25')
    inset.set_xlim(cx - half, cx + half)
    inset.set_ylim(cy - half, cy + half)
    inset.set_aspect('equal', adjustable='box')
    inset.tick_params(labelsize=6)
    inset.text(0.03, 0.97, f'{a}-{b}: {distance:.3f} m\nat t = {when:.2f} s'
               + (' (contact)' if contact else '') + f'\ndiscs of r = {radius:g} m',
               transform=inset.transAxes, fontsize=7, va='top',
               color=CONTACT_COLOUR if contact else '0.2',
               bbox={'facecolor': 'white', 'alpha': 0.8, 'lw': 0})
    ax.indicate_inset_zoom(inset, edgecolor='0.4')


def figure_separation(analysis: Analysis) -> Figure:
    """Each follower's distance to its nearest other follower over time, against 2 r (and
    the look-ahead separation 2 (r + l) the filter keeps, when it is on)."""
    fig, ax = plt.subplots(figsize=(10, 4.2))
    samples, colours = analysis.separation_samples, colours_of(analysis)
    assert samples is not None and analysis.separation is not None
    t, x, y, names = samples
    nearest = np.empty_like(x)
    for i in range(len(names)):                 # a robot at a time: rows x robots memory
        d = np.hypot(x - x[:, i:i + 1], y - y[:, i:i + 1])
        d[:, i] = np.inf
        nearest[:, i] = d.min(axis=1)
    for i, name in enumerate(names):
        ax.plot(t, nearest[:, i], lw=1.0, color=colours[name], label=name, gid=name)
    contact = analysis.separation.contact
    if math.isfinite(contact):
        ax.axhline(contact, color=CONTACT_COLOUR, lw=1.2, ls='--',
                   label=f'2 r = {contact:g} m (contact)')
    scenario = analysis.scenario
    if scenario is not None and scenario.barrier.enabled:
        ax.axhline(contact + 2.0 * scenario.barrier.lookahead, color='0.35', lw=0.9, ls=':',
                   label=f'2 (r + l) = {scenario.barrier.safe_distance:g} m (barrier, on the '
                   'look-ahead points)')
    top = float(np.nanpercentile(nearest, 99.5)) if nearest.size else 1.0
    ax.set_ylim(0.0, max(top, 2.5 * contact if math.isfinite(contact) else 0.0) * 1.05 or 1.0)
    ax.set_xlabel('t [s]')
    ax.set_ylabel('nearest follower [m]')
    ax.grid(True, alpha=0.3)
    closest = analysis.separation.closest
    ax.legend(*few_robots(*ax.get_legend_handles_labels(),
                          keep=(closest.a, closest.b) if closest is not None else ()),
              fontsize=7, loc='upper left', bbox_to_anchor=(1.01, 1.0))
    on = scenario is not None and scenario.barrier.enabled
    ax.set_title('Separation of the followers (centre to centre), collision avoidance '
                 + ('on' if on else 'off'))
    fig.tight_layout()
    return fig
