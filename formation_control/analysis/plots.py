"""The paper's figures from an :class:`~formation_control.analysis.metrics.Analysis` (headless).

Each ``figure_*`` function returns a matplotlib Figure (for a notebook, or to test what was
drawn); :func:`plot_all` saves them as PNG:

- ``trajectories.png`` (cf. Figs. 5, 10, 11): paths, the reference x_d(t), the formation at a
  few instants with their times, w_max violations marked where they happened;
- ``errors.png`` (cf. Fig. 6): the error terms e_x, e_y, D, e_theta;
- ``bounds.png`` (cf. Fig. 8): D and |e_theta| against the ultimate bounds b_D, b_e_theta;
- ``velocities.png`` (cf. Figs. 7, 12): the inputs v, omega against v_max, w_max, commanded
  (solid) and applied (dotted); a spike that would flatten the omega panel is clipped and its
  peak written on the axis;
- ``wheels.png``: right and left wheel speeds, applied and commanded, against the wheel limit.

Every robot keeps one colour in every figure (:mod:`formation_control.presentation.colours`); each
artist drawn for a robot carries the robot's name as its ``gid``. Every w_max violation episode
is shaded, in the robot's colour, on every time plot.
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from formation_control.analysis.metrics import Analysis  # noqa: E402
from formation_control.bag.reader import LEADER  # noqa: E402
from formation_control.core.reference.factory import make_trajectory  # noqa: E402
from formation_control.analysis.figure_parts import (  # noqa: E402
    LIMIT_COLOUR, _finish_panels, _names, _save, _shade_violations, clip_spikes, colours_of,
    few_robots, violation_spans)
from formation_control.analysis.separation_figure import (_mark_closest_approaches,  # noqa: E402
                                                          closest_approaches, figure_separation)


def snapshot_times(t: np.ndarray, count: int = 5) -> List[float]:
    """``count`` instants [s] spread evenly over ``t`` (the formation drawn at each)."""
    if t.size == 0:
        return []
    return sorted({float(t[int(i)]) for i in np.linspace(0, t.size - 1, count)})


def figure_trajectories(analysis: Analysis) -> Figure:
    """Paths of every robot, the reference x_d and the formation polygon at a few instants."""
    fig, ax = plt.subplots(figsize=(9.5, 6.5))
    bag, colours = analysis.bag, colours_of(analysis)
    scenario = analysis.scenario
    if scenario is not None and scenario.trajectory.type == 'goals' and bag.reference_plans:
        moving = [plan for plan in bag.reference_plans           # a plan that holds: no goal
                  if np.ptp(plan[:, 1]) + np.ptp(plan[:, 2]) > 0.0]
        for k, plan in enumerate(moving):                        # each plan as recorded
            ax.plot(plan[:, 1], plan[:, 2], color='0.7', lw=1.0, ls='--',
                    label='reference $x_d(t)$, as planned' if k == 0 else None)
            ax.plot(plan[-1, 1], plan[-1, 2], marker='x', ms=9, mew=2, color='0.35',
                    ls='none', label='goal' if k == 0 else None)
    elif scenario is not None and not scenario.trajectory.external:
        traj = make_trajectory(scenario.trajectory)
        ts = np.linspace(0.0, traj.period, 800)
        xd, yd = traj.position(ts)
        ax.plot(xd, yd, color='0.7', lw=1.0, ls='--', label='reference $x_d(t)$')
    for name in _names(analysis):
        track = bag.robots[name]
        lw = 2.0 if name == LEADER else 1.1
        ax.plot(track.x, track.y, lw=lw, color=colours[name], label=name, gid=name)
        if track.x.size:
            ax.plot(track.x[0], track.y[0], 'o', ms=5, color=colours[name], gid=name)
        metrics = analysis.robots.get(name)
        if metrics is not None and metrics.violations:
            ax.plot([v.x for v in metrics.violations], [v.y for v in metrics.violations], 'X',
                    ms=11, color=colours[name], mec='black', mew=1.0, gid=name)
    leader = bag.robots.get(LEADER)
    if leader is not None and leader.t.size and analysis.followers:
        for t in snapshot_times(leader.t):
            i = int(np.clip(np.searchsorted(leader.t, t), 0, leader.t.size - 1))
            pts = []
            for name in analysis.followers:
                tr = bag.robots.get(name)
                if tr is not None and tr.t.size:
                    j = int(np.clip(np.searchsorted(tr.t, t), 0, tr.t.size - 1))
                    pts.append((tr.x[j], tr.y[j]))
                    ax.plot(tr.x[j], tr.y[j], 'o', ms=3.5, color=colours[name], gid=name)
            if len(pts) >= 2:
                poly = np.array(pts + [pts[0]])
                ax.plot(poly[:, 0], poly[:, 1], color='0.45', lw=0.8, alpha=0.8)
            ax.plot(leader.x[i], leader.y[i], 's', color=colours[LEADER], ms=5, gid=LEADER)
            ax.annotate(f't = {t - analysis.t0:.0f} s', (leader.x[i], leader.y[i]),
                        xytext=(4, 4), textcoords='offset points', fontsize=7, color='0.2')
    if any(m.violations for m in analysis.robots.values()):
        ax.plot([], [], 'X', ms=9, mfc='white', mec='black',
                label='$|\\omega_{cmd}| > w_{max}$ (robot colour)')
    _mark_closest_approaches(analysis, ax)
    ax.plot([], [], color='0.45', lw=0.8, label='formation at the times written')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_aspect('equal', adjustable='datalim')
    ax.grid(True, alpha=0.3)
    ax.legend(*few_robots(*ax.get_legend_handles_labels()), fontsize=8, loc='upper left',
              bbox_to_anchor=(1.02, 1.0))
    ax.set_title('Trajectories and formation (cf. Figs. 5, 10, 11)')
    fig.tight_layout()
    return fig


def figure_errors(analysis: Analysis) -> Figure:
    """The error terms e_x, e_y, D and e_theta of every robot (cf. Fig. 6)."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    colours, t0 = colours_of(analysis), analysis.t0
    for name in _names(analysis):
        m = analysis.robots.get(name)
        if m is None or m.D.size == 0:
            continue
        t = m.D_t - t0
        for ax, values in zip(axes, (m.e_x, m.e_y, m.D, m.e_theta)):
            ax.plot(t, values, lw=1.0, color=colours[name], label=name, gid=name)
    _shade_violations(analysis, axes)
    return _finish_panels(fig, axes, ('$e_x$ [m]', '$e_y$ [m]', '$D$ [m]',
                                      '$e_\\theta$ [rad]'),
                          'Error terms converging to a neighbourhood of zero (cf. Fig. 6)')


def figure_bounds(analysis: Analysis) -> Figure:
    """D(t) and |e_theta(t)| of every robot against its ultimate bounds (cf. Fig. 8)."""
    fig, (ax_d, ax_e) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    colours, t0 = colours_of(analysis), analysis.t0
    for name in _names(analysis):
        m = analysis.robots.get(name)
        if m is None or m.D.size == 0:
            continue
        ax_d.plot(m.D_t - t0, m.D, lw=1.0, color=colours[name], label=name, gid=name)
        ax_e.plot(m.D_t - t0, np.abs(m.e_theta), lw=1.0, color=colours[name], gid=name)
        if m.b_D is not None:      # each robot's own bound b_D (21), dashed in its colour
            ax_d.axhline(m.b_D, color=colours[name], ls='--', lw=0.8, gid=name)
    b_e = [m.b_e_theta for m in analysis.robots.values() if m.b_e_theta is not None]
    if b_e:
        ax_d.plot([], [], color='0.3', ls='--', lw=0.8, label='$b_D$ (21), robot colour')
        ax_e.axhline(max(b_e), color=LIMIT_COLOUR, ls='--', lw=1.0,
                     label=f'$b_{{e\\theta}}$ = {max(b_e):.3g} rad (27)')
    ax_d.set_yscale('symlog', linthresh=1e-3)
    ax_e.set_yscale('symlog', linthresh=1e-4)
    ax_d.set_ylim(bottom=0.0)
    ax_e.set_ylim(bottom=0.0)
    _shade_violations(analysis, (ax_d, ax_e))
    return _finish_panels(fig, (ax_d, ax_e), ('D [m]', '$|e_\\theta|$ [rad]'),
                          'D and $|e_\\theta|$ ultimately bounded (cf. Fig. 8)')


def figure_velocities(analysis: Analysis) -> Figure:
    """Commanded (solid) and applied (dotted) v and omega against v_max, w_max (cf. Figs. 7,
    12); the omega axis is clipped around a spike, with the peak written on it."""
    fig, (ax_v, ax_w) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    colours, t0 = colours_of(analysis), analysis.t0
    for name in _names(analysis):
        track = analysis.bag.robots[name]
        c = colours[name]
        ax_v.plot(track.cmd_t - t0, track.v_cmd, lw=1.0, color=c, label=name, gid=name)
        ax_v.plot(track.t - t0, track.v, lw=1.0, ls=':', color=c, gid=name)
        ax_w.plot(track.cmd_t - t0, track.omega_cmd, lw=1.0, color=c, gid=name)
        ax_w.plot(track.t - t0, track.omega, lw=1.0, ls=':', color=c, gid=name)
    sc = analysis.scenario
    if sc is not None:
        backwards = any((tr.v_cmd < 0).any() for tr in analysis.bag.robots.values())
        for sign in (1, -1) if backwards else (1,):
            ax_v.axhline(sign * sc.robot.v_max, color=LIMIT_COLOUR, ls='--', lw=1.0,
                         label=f'$v_{{max}}$ = {sc.robot.v_max:.3g} m/s' if sign > 0
                         else None)
    omega_max = next((m.omega_max for m in analysis.robots.values() if m.omega_max), None)
    if omega_max:
        for sign in (1, -1):
            ax_w.axhline(sign * omega_max, color=LIMIT_COLOUR, ls='--', lw=1.0,
                         label=f'$\\pm w_{{max}}$ = {omega_max:.3g} rad/s' if sign > 0
                         else None)
    ax_v.plot([], [], color='0.3', lw=1.0, label='commanded (cmd_vel)')
    ax_v.plot([], [], color='0.3', lw=1.0, ls=':', label='applied (odometry)')
    names = _names(analysis)
    clip_spikes(ax_w, [(n, analysis.bag.robots[n].cmd_t - t0, analysis.bag.robots[n].omega_cmd)
                       for n in names], omega_max, 'rad/s', colours)
    _shade_violations(analysis, (ax_v, ax_w))
    return _finish_panels(fig, (ax_v, ax_w), ('v [m/s]', '$\\omega$ [rad/s]'),
                          'Control inputs and their limits (cf. Figs. 7, 12)')


def figure_wheels(analysis: Analysis) -> Figure:
    """Applied (solid) and commanded (dotted) right and left wheel speeds against the limit."""
    fig, (ax_r, ax_l) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    colours, t0 = colours_of(analysis), analysis.t0
    for name in _names(analysis):
        track = analysis.bag.robots[name]
        if track.wheel_t.size == 0:
            continue
        t, c = track.wheel_t - t0, colours[name]
        ax_r.plot(t, track.wheel_right, lw=1.0, color=c, label=name, gid=name)
        ax_l.plot(t, track.wheel_left, lw=1.0, color=c, gid=name)
        if np.isfinite(track.wheel_right_cmd).any():
            ax_r.plot(t, track.wheel_right_cmd, lw=1.0, ls=':', color=c, gid=name)
            ax_l.plot(t, track.wheel_left_cmd, lw=1.0, ls=':', color=c, gid=name)
    limit = (analysis.scenario.robot.max_wheel_speed if analysis.scenario is not None
             else None)
    for ax, pick in ((ax_r, 'right'), (ax_l, 'left')):
        series = []
        for name in _names(analysis):
            tr = analysis.bag.robots[name]
            if tr.wheel_t.size:
                series += [(name, tr.wheel_t - t0, getattr(tr, f'wheel_{pick}')),
                           (name, tr.wheel_t - t0, getattr(tr, f'wheel_{pick}_cmd'))]
        clip_spikes(ax, series, limit, 'rad/s', colours)
    if limit is not None:
        for ax in (ax_r, ax_l):
            for sign in (1, -1):
                ax.axhline(sign * limit, color=LIMIT_COLOUR, ls='--', lw=1.0,
                           label=f'max wheel speed {limit:g} rad/s'
                           if sign > 0 and ax is ax_r else None)
    ax_r.plot([], [], color='0.3', lw=1.0, label='applied')
    ax_r.plot([], [], color='0.3', lw=1.0, ls=':', label='commanded (before the clamp)')
    _shade_violations(analysis, (ax_r, ax_l))
    return _finish_panels(fig, (ax_r, ax_l), ('right wheel [rad/s]', 'left wheel [rad/s]'),
                          'Wheel speeds against the motor limit (1)')


def figures_of(analysis: Analysis) -> Dict[str, Figure]:
    """Every figure of ``analysis`` by file name (errors and bounds only with D, that is with
    the scenario)."""
    figures = {'trajectories.png': figure_trajectories(analysis)}
    if any(m.D.size for m in analysis.robots.values()):
        figures['errors.png'] = figure_errors(analysis)
        figures['bounds.png'] = figure_bounds(analysis)
    figures['velocities.png'] = figure_velocities(analysis)
    figures['wheels.png'] = figure_wheels(analysis)
    if analysis.separation_samples is not None:
        figures['separation.png'] = figure_separation(analysis)
    return figures


def plot_all(analysis: Analysis, out: Path) -> List[Path]:
    """Every figure into ``out`` (PNG); returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    return [_save(fig, out / name) for name, fig in figures_of(analysis).items()]


__all__ = ['clip_spikes', 'colours_of', 'figure_bounds', 'figure_errors',
           'figure_separation', 'figure_trajectories', 'figure_velocities', 'figure_wheels',
           'figures_of', 'closest_approaches',
           'plot_all', 'snapshot_times', 'violation_spans']
