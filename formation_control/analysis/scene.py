"""The 3D panel's scene drawn from a bag's own ``/formation/markers`` (headless), for a reader
without Foxglove or RViz at hand: at a few instants the slots, the formation polygon, the
leader, each robot's body to scale with its heading, and every w_max violation marked where it
happened, over the recorded paths (``/<robot>/path``) and the reference path."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from formation_control.analysis.figure_parts import few_robots  # noqa: E402
from formation_control.bag.reader import iter_decoded  # noqa: E402
from formation_control.core.topics import MARKERS_TOPIC, REFERENCE_PATH_TOPIC  # noqa: E402

MARKERS = MARKERS_TOPIC


def _rgba(color: Any) -> Tuple[float, float, float, float]:
    return (color.r, color.g, color.b, max(color.a, 0.15))


def _seconds(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def _read_markers(bag: Path) -> Tuple[List[Any], Dict[str, Any], Any]:
    """The non-empty marker arrays, each robot's last path and the reference path of ``bag``."""
    arrays: List[Any] = []
    paths: Dict[str, Any] = {}
    reference = None
    for raw, msg in iter_decoded(bag):
        if raw.topic == MARKERS:
            arrays.append(msg)
        elif raw.topic.endswith('/path') and raw.topic != REFERENCE_PATH_TOPIC:
            paths[raw.topic.split('/')[1]] = msg
        elif raw.topic == REFERENCE_PATH_TOPIC:
            reference = msg
    return [a for a in arrays if a.markers], paths, reference


def _robot_colours(markers: Sequence[Any]) -> Dict[str, Any]:
    """Each robot's colour by name, from the names and the bodies of one marker array."""
    colors = {m.text: _rgba(m.color) for m in markers if m.ns == 'names'}
    bodies = [m for m in markers if m.ns == 'bodies']
    names = [m for m in markers if m.ns == 'names']
    for body, label in zip(bodies, names):
        colors[label.text] = _rgba(body.color)
    return colors


def _arrow(ax: Any, m: Any, lw: float, color: str) -> None:
    x, y = m.pose.position.x, m.pose.position.y
    yaw = 2.0 * math.atan2(m.pose.orientation.z, m.pose.orientation.w)
    ax.annotate('', (x + m.scale.x * math.cos(yaw), y + m.scale.x * math.sin(yaw)),
                (x, y), arrowprops=dict(arrowstyle='-|>', lw=lw, color=color))


def _draw_marker(ax: Any, m: Any, last: bool, violations_drawn: bool) -> bool:
    """Draw one marker; names and violations only at the ``last`` instant. True once a
    violation has been drawn (it is labelled once)."""
    x, y = m.pose.position.x, m.pose.position.y
    if m.ns == 'formation':
        ax.plot([p.x for p in m.points], [p.y for p in m.points], color=_rgba(m.color), lw=0.8)
    elif m.ns == 'slots':      # drawn larger than to scale, to be seen
        ax.plot(x, y, 'o', mfc='none', mec=_rgba(m.color)[:3], ms=7)
    elif m.ns == 'bodies':     # to scale (a disc of the wheel base), and a dot
        ax.add_patch(Circle((x, y), m.scale.x / 2, color=_rgba(m.color)))
        ax.plot(x, y, 'o', color=_rgba(m.color)[:3], ms=4)
    elif m.ns == 'headings':
        _arrow(ax, m, 0.8, 'k')
    elif m.ns == 'leader':
        _arrow(ax, m, 1.5, '0.3')
    elif m.ns == 'names' and last:
        ax.text(x, y, m.text, fontsize=7, ha='center', va='bottom')
    elif m.ns == 'violations' and last:
        ax.plot(x, y, 'X', color=_rgba(m.color)[:3], ms=11,
                label=None if violations_drawn else 'w_max violation')
        return True
    return violations_drawn


def plot_scene(bag: Path, out: Path, instants: Optional[Sequence[float]] = None,
               count: int = 4) -> Path:
    """Draw the markers of ``bag`` at ``instants`` [s of the bag] (default: ``count`` evenly
    spread) into ``out`` (PNG). Raises ValueError when the bag has no markers."""
    arrays, paths, reference = _read_markers(bag)
    if not arrays:
        raise ValueError(f'{bag}: no {MARKERS} in the bag')
    times = [_seconds(a.markers[0].header.stamp) for a in arrays]
    if instants is None:
        instants = [times[0] + (times[-1] - times[0]) * k / max(count - 1, 1)
                    for k in range(count)]
    chosen = [min(range(len(arrays)), key=lambda i: abs(times[i] - t)) for t in instants]
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    if reference is not None:
        ax.plot([p.pose.position.x for p in reference.poses],
                [p.pose.position.y for p in reference.poses], color='0.75', ls='--', lw=1.0,
                label='reference path')
    colors = _robot_colours(arrays[-1].markers)
    for name, path in sorted(paths.items()):
        ax.plot([p.pose.position.x for p in path.poses], [p.pose.position.y for p in path.poses],
                lw=0.8, color=colors.get(name, '0.55'), alpha=0.6, label=f'{name} path')
    violations_drawn = False
    for index in chosen:
        for m in arrays[index].markers:
            violations_drawn = _draw_marker(ax, m, index == chosen[-1], violations_drawn)
        leader = next((m for m in arrays[index].markers if m.ns == 'leader'), None)
        if leader is not None:
            ax.text(leader.pose.position.x, leader.pose.position.y - 0.6,
                    f't = {times[index]:.0f} s', fontsize=7, color='0.3', ha='center')
    ax.set_aspect('equal')
    # the checker's world_frame, as its markers name it
    frame = next((m.header.frame_id for m in arrays[-1].markers if m.header.frame_id), 'world')
    ax.set_xlabel(f'x [m] ({frame})')
    ax.set_ylabel(f'y [m] ({frame})')
    ax.set_title(MARKERS_TOPIC + ' at ' + ', '.join(f'{times[i]:.0f}' for i in chosen) + ' s')
    ax.legend(*few_robots(*ax.get_legend_handles_labels()), loc='upper left', fontsize=7,
              ncol=2)
    ax.grid(True, lw=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
