"""A second implementation of the paper's discrete-time formation controller, written from the
equations alone (no import of the package's maths), to re-simulate sweep rows.

Circle or ellipse references only; every scenario of a batch shares tau and the horizon. Arrays
run over (scenario, robot), robot 0 the leader. Per step k: the leader tracks x_d(t_k), follower
i its slot x_0 + R_f (cos, sin)(theta_0 + alpha_i) (35), (36); the tracking controller (4), (7),
(11), (12); the wheel clamp of (1); the exact unicycle step of (34).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Batch:
    """Scenarios of one shape: ``poses`` (S, N, 3) starts, ``slot_radius`` / ``slot_angle``
    (S, N) (robot 0 unused), reference ellipse ``centre`` (S, 2), ``axes`` (S, 2),
    ``period`` (S,), and per scenario the robot and gains: ``wheel_radius``, ``wheel_base``,
    ``wheel_max``, ``v_max``, ``w_max``, ``eta_v``, ``eta_w``, ``margin`` (S,)."""

    poses: np.ndarray
    slot_radius: np.ndarray
    slot_angle: np.ndarray
    centre: np.ndarray
    axes: np.ndarray
    period: np.ndarray
    wheel_radius: np.ndarray
    wheel_base: np.ndarray
    wheel_max: np.ndarray
    v_max: np.ndarray
    w_max: np.ndarray
    eta_v: np.ndarray
    eta_w: np.ndarray
    margin: np.ndarray


def run(batch: Batch, tau: float, steps: int, clip: bool = False) -> dict:
    """Final D of every robot at t = steps tau, and per scenario the (robot, step) pairs with
    |omega_cmd| > w_max over the steps 0 .. steps - 1. With ``clip`` the estimate (7) is
    clipped to [-Omega_max, Omega_max] before (12) (the memory stays the unclipped theta_d),
    and omega, within w_max by construction, is kept so in floating point too."""
    x, y, th = (batch.poses[:, :, i].astype(float).copy() for i in range(3))
    col = lambda a: a[:, None]  # noqa: E731
    memory = np.full(x.shape, np.nan)
    violations = np.zeros(x.shape[0], dtype=int)
    for k in range(steps + 1):
        phase = 2.0 * np.pi / batch.period * (k * tau)
        gx = np.empty_like(x)
        gy = np.empty_like(y)
        gx[:, 0] = batch.centre[:, 0] + batch.axes[:, 0] * np.cos(phase)
        gy[:, 0] = batch.centre[:, 1] + batch.axes[:, 1] * np.sin(phase)
        bearing = col(th[:, 0]) + batch.slot_angle[:, 1:]
        gx[:, 1:] = col(x[:, 0]) + batch.slot_radius[:, 1:] * np.cos(bearing)
        gy[:, 1:] = col(y[:, 0]) + batch.slot_radius[:, 1:] * np.sin(bearing)
        ex, ey = gx - x, gy - y
        dist = np.sqrt(ex * ex + ey * ey)
        at_goal = dist < 1e-6
        raw = np.arctan2(ey, ex)
        fresh = np.isnan(memory)
        reference = np.where(fresh, th, memory)
        theta_d = reference + (raw - reference + np.pi) % (2 * np.pi) - np.pi
        # (-pi, pi] rather than [-pi, pi): a difference of exactly pi stays +pi
        theta_d = np.where(theta_d - reference == -np.pi, theta_d + 2 * np.pi, theta_d)
        rate = np.where(fresh, 0.0, (theta_d - memory) / tau)
        e_theta = theta_d - th
        v = col(batch.v_max) * np.cos(e_theta) * col(batch.eta_v) * dist / (
            1.0 + col(batch.eta_v) * dist)
        if clip:
            rate = np.clip(rate, -col(batch.margin), col(batch.margin))
        w = (col(batch.w_max) - col(batch.margin)) * np.tanh(col(batch.eta_w) * e_theta) + rate
        if clip:
            w = np.clip(w, -col(batch.w_max), col(batch.w_max))
        v = np.where(at_goal, 0.0, v)
        w = np.where(at_goal, 0.0, w)
        memory = np.where(at_goal, np.nan, theta_d)
        if k == steps:
            return {'final_D': dist, 'violations': violations}
        violations += (np.abs(w) > col(batch.w_max)).sum(axis=1)
        radius, base, limit = col(batch.wheel_radius), col(batch.wheel_base), col(batch.wheel_max)
        right = np.clip((2.0 * v + w * base) / (2.0 * radius), -limit, limit)
        left = np.clip((2.0 * v - w * base) / (2.0 * radius), -limit, limit)
        v = radius * (right + left) / 2.0
        w = radius * (right - left) / base
        turning = np.abs(w) >= 1e-9
        safe_w = np.where(turning, w, 1.0)
        arc_x = x + v / safe_w * (np.sin(th + w * tau) - np.sin(th))
        arc_y = y - v / safe_w * (np.cos(th + w * tau) - np.cos(th))
        x = np.where(turning, arc_x, x + v * tau * np.cos(th))
        y = np.where(turning, arc_y, y + v * tau * np.sin(th))
        th = th + w * tau
    raise AssertionError('unreachable')
