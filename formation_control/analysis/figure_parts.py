"""What every figure of a run shares: a colour per robot, the limit lines, spikes clipped off a
panel (and said), w_max violations shaded, the panels finished alike and saved.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from formation_control.presentation.colours import RGB, robot_colours  # noqa: E402
from formation_control.analysis.metrics import Analysis  # noqa: E402
from formation_control.bag.reader import LEADER  # noqa: E402

#: One robot's series of a panel.
Series = Tuple[str, np.ndarray, np.ndarray]      # robot, t [s after t = 0], values


LIMIT_COLOUR = 'black'


#: An episode is shaded at least this share of the time axis wide, so one step shows.
MIN_SHADE_SHARE = 0.004


#: Clip the omega axis when the largest |omega| exceeds this many times the readable range.
SPIKE_FACTOR = 2.0


def colours_of(analysis: Analysis) -> Dict[str, RGB]:
    """The colour of every robot of ``analysis`` (the leader, then followers in config order)."""
    return robot_colours(analysis.followers)


def _names(analysis: Analysis) -> List[str]:
    return [n for n in [LEADER] + analysis.followers if n in analysis.bag.robots]


def clip_spikes(ax: Any, series: Sequence[Series], limit: Optional[float], unit: str,
                colours: Dict[str, RGB]) -> List[str]:
    """Clip the axis ``ax`` when one robot's peak would flatten everything else: the range then
    covers ``limit`` and 99.5 % of the values, and each robot's clipped peak is written on the
    axis edge (in ``unit``) with a triangle at its time. Returns the texts written."""
    finite = [np.abs(v[np.isfinite(v)]) for _, _, v in series]
    finite = [v for v in finite if v.size]
    if not finite:
        return []
    every = np.concatenate(finite)
    readable = 1.25 * max(float(np.percentile(every, 99.5)), limit or 0.0)
    if not readable > 0 or float(every.max()) <= SPIKE_FACTOR * readable:
        return []
    ax.set_ylim(-readable, readable)
    peaks: Dict[str, Tuple[float, float]] = {}
    for name, t, values in series:
        ok = np.isfinite(values)
        if not ok.any():
            continue
        k = int(np.argmax(np.where(ok, np.abs(values), -1.0)))
        if abs(values[k]) > readable and abs(values[k]) > abs(peaks.get(name, (0, 0))[1]):
            peaks[name] = (float(t[k]), float(values[k]))
    texts = []
    t_end = max((float(np.nanmax(t)) for _, t, _ in series if t.size), default=0.0)
    for n, (name, (t_peak, peak)) in enumerate(peaks.items()):
        late = t_peak > 0.55 * t_end       # write it to the left, inside the axes
        edge = math.copysign(0.96 * readable, peak)
        ax.plot(t_peak, edge, '^' if peak > 0 else 'v', ms=8, color=colours[name], mec='black',
                gid=name)
        text = f'{name}: peak {peak:.4g} {unit} at t = {t_peak:.2f} s (axis clipped)'
        ax.annotate(text, (t_peak, edge), xytext=(-6 if late else 6,
                                                  (-12 if peak > 0 else 6) - 12 * n),
                    ha='right' if late else 'left', textcoords='offset points', fontsize=7,
                    color='black', gid=name,
                    bbox=dict(boxstyle='round,pad=0.2', fc='white', ec=colours[name], lw=0.8))
        texts.append(text)
    return texts


def violation_spans(analysis: Analysis) -> List[Tuple[str, float, float]]:
    """``(robot, start, end)`` [s after t = 0] of every w_max violation episode; an episode
    still open at the end of the bag ends at the robot's last command."""
    spans = []
    for name, m in analysis.robots.items():
        track = analysis.bag.robots.get(name)
        last = float(track.cmd_t[-1]) if track is not None and track.cmd_t.size else math.nan
        for v in m.violations:
            end = v.end if v.end is not None else last
            spans.append((name, v.start - analysis.t0, end - analysis.t0))
    return spans


def _shade_violations(analysis: Analysis, axes: Sequence[Any]) -> None:
    spans = violation_spans(analysis)
    if not spans:
        return
    colours = colours_of(analysis)
    times = [tr.t for tr in analysis.bag.robots.values() if tr.t.size]
    extent = (max(float(t[-1]) for t in times) - min(float(t[0]) for t in times)
              if times else 0.0)
    width = MIN_SHADE_SHARE * extent
    for ax in axes:
        for name, start, end in spans:
            mid, half = 0.5 * (start + end), 0.5 * max(end - start, width)
            ax.axvspan(mid - half, mid + half, color=colours.get(name, 'red'), alpha=0.25,
                       lw=0, gid=name)
    axes[0].add_artist(axes[0].legend(
        handles=[Patch(color='0.5', alpha=0.35, label='$|\\omega_{cmd}| > w_{max}$ '
                       '(robot colour)')], fontsize=7, loc='lower right'))


#: Most robots a legend names; the others are one entry ("and 38 more robots"): 51 entries
#: were taller than the figure, and its panels were squeezed flat to make room.
LEGEND_ROBOTS = 12


def few_robots(handles: Sequence[Any], labels: Sequence[str], keep: Sequence[str] = ()
               ) -> Tuple[List[Any], List[str]]:
    """A legend's entries with at most LEGEND_ROBOTS robots named (an entry is a robot's when
    its artist's gid is its label): those of ``keep`` and then the first ones; every other
    entry as it was, and one for the robots left out."""
    robots = [k for k, (h, lab) in enumerate(zip(handles, labels))
              if getattr(h, 'get_gid', lambda: None)() == lab]
    if len(robots) <= LEGEND_ROBOTS:
        return list(handles), list(labels)
    named = ([k for k in robots if labels[k] in keep]
             + [k for k in robots if labels[k] not in keep])[:LEGEND_ROBOTS]
    dropped = set(robots) - set(named)
    out = [(h, lab) for k, (h, lab) in enumerate(zip(handles, labels)) if k not in dropped]
    out.append((Line2D([], [], color='none'), f'and {len(dropped)} more robots'))
    return [h for h, _ in out], [lab for _, lab in out]


def _finish_panels(fig: Figure, axes: Sequence[Any], ylabels: Sequence[str],
                   title: str) -> Figure:
    """Stacked time plots sharing t: labels, grid, a legend on top, the title."""
    for ax, ylabel in zip(axes, ylabels):
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    for ax in axes[1:]:
        more = ax.get_legend_handles_labels()
        handles += [h for h, lab in zip(*more) if lab not in labels]
        labels += [lab for lab in more[1] if lab not in labels]
    if handles:
        axes[0].legend(*few_robots(handles, labels), fontsize=7, loc='upper right', ncol=2)
    axes[-1].set_xlabel('t [s]')
    axes[0].set_title(title)
    fig.tight_layout()
    return fig


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
