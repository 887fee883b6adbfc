"""The paper's figures from an :class:`~formation_control.analysis.metrics.Analysis` (headless).

``trajectories.png`` (Fig. 6, 11: paths, reference, the formation drawn at a few instants, the
w_max violations marked), ``errors.png`` (Fig. 5, 7, 12: D and e_theta against b_D, b_e_theta),
``velocities.png`` (Fig. 8: v and omega_cmd against v_max, w_max), ``wheels.png`` (wheel speeds
against the maximum wheel speed).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, List, Sequence

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from formation_control.analysis.metrics import Analysis  # noqa: E402
from formation_control.bag.reader import LEADER  # noqa: E402
from formation_control.core.trajectory import make_trajectory  # noqa: E402


def _instants(t: np.ndarray, count: int = 5) -> List[int]:
    if t.size == 0:
        return []
    return sorted({int(i) for i in np.linspace(0, t.size - 1, count)})


def plot_trajectories(analysis: Analysis, path: Path) -> Path:
    """Paths of every robot, the reference x_d and the formation polygon at a few instants."""
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    bag = analysis.bag
    if analysis.scenario is not None:
        traj = make_trajectory(analysis.scenario.trajectory)
        ts = np.linspace(0.0, traj.period, 800)
        xd, yd = traj.position(ts)
        ax.plot(xd, yd, color='0.75', lw=1.0, ls='--', label='reference $x_d(t)$')
    for name, track in bag.robots.items():
        style = dict(lw=2.0, color='k') if name == LEADER else dict(lw=1.0)
        line, = ax.plot(track.x, track.y, label=name, **style)
        if track.x.size:
            ax.plot(track.x[0], track.y[0], 'o', ms=4, color=line.get_color())
        metrics = analysis.robots.get(name)
        if metrics is not None and metrics.violations:
            vx = [v.x for v in metrics.violations]
            vy = [v.y for v in metrics.violations]
            ax.plot(vx, vy, 'x', ms=10, mew=2, color='red')
    leader = bag.robots.get(LEADER)
    if leader is not None and bag.followers:
        for i in _instants(leader.t):
            t = leader.t[i]
            pts = []
            for name in bag.followers:
                tr = bag.robots[name]
                if tr.t.size:
                    j = int(np.clip(np.searchsorted(tr.t, t), 0, tr.t.size - 1))
                    pts.append((tr.x[j], tr.y[j]))
            if len(pts) >= 2:
                poly = np.array(pts + [pts[0]])
                ax.plot(poly[:, 0], poly[:, 1], color='tab:gray', lw=0.8, alpha=0.8)
            ax.plot(leader.x[i], leader.y[i], 's', color='k', ms=5)
    if any(m.violations for m in analysis.robots.values()):
        ax.plot([], [], 'x', color='red', mew=2, label='$|\\omega| > w_{max}$')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_aspect('equal', adjustable='datalim')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc='best')
    ax.set_title('Trajectories and formation (cf. Fig. 6, 11)')
    return _save(fig, path)


def plot_errors(analysis: Analysis, path: Path) -> Path:
    """D(t) and e_theta(t) of every robot against its ultimate bounds."""
    fig, (ax_d, ax_e) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    t0 = analysis.t0
    for name, m in analysis.robots.items():
        if m.D.size == 0:
            continue
        line, = ax_d.plot(m.D_t - t0, m.D, lw=1.0, label=name)
        ax_e.plot(m.D_t - t0, np.abs(m.e_theta), lw=1.0, color=line.get_color())
        if m.b_D is not None:      # each robot's own bound b_D (21), dashed in its colour
            ax_d.axhline(m.b_D, color=line.get_color(), ls='--', lw=0.8, alpha=0.8)
    b_e = [m.b_e_theta for m in analysis.robots.values() if m.b_e_theta is not None]
    if b_e:
        ax_d.plot([], [], color='0.3', ls='--', lw=0.8, label='$b_D$ of each robot (21)')
        ax_e.axhline(max(b_e), color='red', ls='--', lw=1.0,
                     label=f'$b_{{e\\theta}}$ = {max(b_e):.3g} rad (27)')
    ax_d.set_yscale('symlog', linthresh=1e-3)
    ax_e.set_yscale('symlog', linthresh=1e-4)
    ax_d.set_ylim(bottom=0.0)
    ax_e.set_ylim(bottom=0.0)
    return _save_panels(fig, (ax_d, ax_e), ('D [m]', '$|e_\\theta|$ [rad]'),
                        'Tracking errors against the ultimate bounds (cf. Fig. 5, 7, 12)', path)


def plot_velocities(analysis: Analysis, path: Path) -> Path:
    """Applied v(t) and commanded omega(t) against v_max and w_max."""
    fig, (ax_v, ax_w) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    t0 = analysis.t0
    for name, track in analysis.bag.robots.items():
        line, = ax_v.plot(track.t - t0, track.v, lw=1.0, label=name)
        ax_w.plot(track.cmd_t - t0, track.omega_cmd, lw=1.0, color=line.get_color())
    sc = analysis.scenario
    if sc is not None:
        ax_v.axhline(sc.robot.v_max, color='red', ls='--', lw=1.0,
                     label=f'$v_{{max}}$ = {sc.robot.v_max:.3g} m/s')
    omega_max = next((m.omega_max for m in analysis.robots.values() if m.omega_max), None)
    if omega_max:
        for sign in (1, -1):
            ax_w.axhline(sign * omega_max, color='red', ls='--', lw=1.0,
                         label=f'$\\pm w_{{max}}$ = {omega_max:.3g} rad/s' if sign > 0 else None)
    return _save_panels(fig, (ax_v, ax_w), ('v [m/s]', '$\\omega_{cmd}$ [rad/s]'),
                        'Velocities against the limits (cf. Fig. 8)', path)


def plot_wheels(analysis: Analysis, path: Path) -> Path:
    """Applied wheel speeds against the maximum wheel speed."""
    fig, ax = plt.subplots(figsize=(8, 4))
    t0 = analysis.t0
    for name, track in analysis.bag.robots.items():
        if track.wheel_t.size == 0:
            continue
        line, = ax.plot(track.wheel_t - t0, track.wheel_right, lw=1.0, label=f'{name} right')
        ax.plot(track.wheel_t - t0, track.wheel_left, lw=1.0, ls=':', color=line.get_color())
    if analysis.scenario is not None:
        limit = analysis.scenario.robot.max_wheel_speed
        for sign in (1, -1):
            ax.axhline(sign * limit, color='red', ls='--', lw=1.0,
                       label=f'max wheel speed {limit:g} rad/s' if sign > 0 else None)
    ax.set_xlabel('t [s]')
    ax.set_ylabel('wheel speed [rad/s] (right solid, left dotted)')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc='upper right', ncol=2)
    ax.set_title('Wheel speeds')
    return _save(fig, path)


def plot_all(analysis: Analysis, out: Path) -> List[Path]:
    """Every figure into ``out``; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    figures = [plot_trajectories(analysis, out / 'trajectories.png'),
               plot_velocities(analysis, out / 'velocities.png'),
               plot_wheels(analysis, out / 'wheels.png')]
    if any(m.D.size for m in analysis.robots.values()):
        figures.insert(1, plot_errors(analysis, out / 'errors.png'))
    return figures


def _save_panels(fig: 'plt.Figure', axes: Sequence[Any], ylabels: Sequence[str], title: str,
                 path: Path) -> Path:
    """Stacked time plots sharing t: labels, grid, legends, the title on top; then save."""
    for ax, ylabel in zip(axes, ylabels):
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc='upper right')
    axes[-1].set_xlabel('t [s]')
    axes[0].set_title(title)
    return _save(fig, path)


def _save(fig: 'plt.Figure', path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
