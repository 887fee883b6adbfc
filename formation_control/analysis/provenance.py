"""What a bag says about the run that made it, and whether a config belongs to it.

The recorder stores the scenario parameters it was started with and a description of the run
(``run_formation.sh`` puts config name, time mode, layout, duration, commit and date there) as
the bag's custom data. :func:`recorded_scenario` reads the first back as a params file through
the one validator; :func:`config_mismatch` names the first way a ``--config`` cannot be the
config of the bag (followers, sample time, the reference path recorded in the bag);
:func:`config_differences` lists every other parameter it changes.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from formation_control.presentation.checker_line import SLOW_SHARE
from formation_control.analysis.recorded_limits import median_sample_time, omega_max_known
from formation_control.bag.reader import LEADER, Bag
from formation_control.bag.writer import RUN_KEY, SCENARIO_KEY
from formation_control.core.config.parser import read_params_text, scenario_from_parameters
from formation_control.core.config.scenario import Scenario
from formation_control.core.reference.factory import make_trajectory

#: Largest distance [m] between the recorded reference path and the config's x_d(t).
REFERENCE_TOLERANCE = 1e-6
#: Largest relative difference between the bag's median sample period and the config's tau.
SAMPLE_TIME_TOLERANCE = 0.05


@dataclass
class RecordedConfig:
    """The scenario recorded with a run: its flat parameters and the validated scenario."""

    parameters: Dict[str, Any]
    scenario: Scenario


def recorded_scenario(bag: Bag) -> Optional[RecordedConfig]:
    """The scenario the recorder was started with, None when the bag holds none. Raises
    :class:`~formation_control.core.config.errors.ParameterError` when it is there but invalid."""
    text = bag.custom_data.get(SCENARIO_KEY)
    if not text:
        return None
    flat = read_params_text(text, f'{bag.path} (recorded config)', allow_null=True)
    return RecordedConfig(flat, scenario_from_parameters(flat))


def run_description(bag: Bag) -> Dict[str, Any]:
    """The run's description recorded with the bag (``{}`` when none; ``{'run': text}`` when
    it is not a JSON object)."""
    text = bag.custom_data.get(RUN_KEY, '')
    if not text:
        return {}
    try:
        value = json.loads(text)
    except ValueError:
        return {'run': text}
    return value if isinstance(value, dict) else {'run': text}


def _names(names: List[str]) -> str:
    return ', '.join(names) if names else 'none'


def reference_gap(bag: Bag, scenario: Scenario) -> Optional[float]:
    """Largest distance [m] between the recorded reference path (one lap of x_d, evenly
    sampled) and the config's x_d at the same times; None when the bag has no path."""
    path = bag.reference_path
    if scenario.trajectory.type == 'goals' and bag.reference_plans:
        path = bag.reference_plans[0][:, 1:]      # the config's plan (later ones: live goals)
    if path.shape[0] < 2 or scenario.trajectory.external:
        return None
    traj = make_trajectory(scenario.trajectory)
    t = np.linspace(0.0, traj.period, path.shape[0])
    xd, yd = traj.position(t)
    return float(np.max(np.hypot(path[:, 0] - np.asarray(xd), path[:, 1] - np.asarray(yd))))


def config_mismatch(bag: Bag, scenario: Scenario,
                    recorded: Optional[Scenario] = None,
                    is_recorded: bool = False) -> Optional[str]:
    """The first way ``scenario`` cannot be the config of ``bag`` (whose own recorded config
    is ``recorded``, if any; ``is_recorded``: ``scenario`` is that recorded config), as one
    sentence; None when it can. A bag may hold more robots than the formation (a wider
    recording), but every follower of the config must be in it.

    The sample time: where the bag's own config vouches for tau (``scenario`` is it, or has
    its tau), a bag sampled slower than tau is a run that was short of CPU, a finding the
    report states (:func:`slow_sampling`), not a mismatch; sampled faster it is not this
    run. Without a recorded config the sampling is the only evidence, and must be tau."""
    followers = sorted(n for n in bag.robots if n != LEADER)
    configured = list(scenario.follower_names)
    missing = [n for n in configured if n not in followers]
    if recorded is not None and list(recorded.follower_names) != configured:
        return (f'the run was recorded with followers {_names(list(recorded.follower_names))}'
                f', the config has {_names(configured)}')
    if followers and missing:
        return (f'follower(s) {_names(missing)} of the config have no data in the bag (it '
                f'holds {_names(followers)})')
    tau, measured = scenario.controller.sample_time, median_sample_time(bag)
    if recorded is not None and recorded.controller.sample_time != tau:
        return (f'the config\'s sample time is {tau:g} s, the run was recorded with '
                f'{recorded.controller.sample_time:g} s')
    vouched = is_recorded or recorded is not None
    if math.isfinite(measured) and abs(measured - tau) > SAMPLE_TIME_TOLERANCE * tau and not (
            vouched and measured > tau):
        return (f'the bag was sampled every {measured:.4g} s, the config\'s sample time is '
                f'{tau:g} s')
    gap = reference_gap(bag, scenario)
    if gap is not None and gap > REFERENCE_TOLERANCE:
        return (f'the reference path recorded in the bag is not the config\'s x_d(t) '
                f'({scenario.trajectory.type}; up to {gap:.3g} m apart)')
    return start_mismatch(bag, scenario) or w_max_mismatch(bag, scenario)


#: How far [m] a robot's first recorded odometry may be from its configured start, besides
#: what it can have driven since t = 0 at v_max.
START_TOLERANCE = 1e-3


def start_mismatch(bag: Bag, scenario: Scenario) -> Optional[str]:
    """The first robot whose first recorded odometry is not where the config starts it
    (``formation.initial_poses``, ``leader.initial_pose``: a config with the followers in
    another order, another formation or other starts), as a sentence; None when each is.
    A robot recorded from after t = 0 may have moved up to v_max per second since. Only the
    robots the package simulates are judged (their ``wheel_commands`` are in the bag, and
    their odometry starts where the config puts them), and the virtual leader: a robot's own
    odometry starts in its own odom frame, wherever that is."""
    starts: Dict[str, Tuple[float, ...]] = {}
    if scenario.formation is not None:
        starts.update(zip(scenario.formation.followers, scenario.formation.initial_poses))
    if scenario.leader_initial_pose is not None and not scenario.trajectory.external:
        starts[LEADER] = scenario.leader_initial_pose
    firsts = [float(r.t[0]) for r in bag.robots.values() if r.t.size]
    # t = 0: the reference path's stamp, else the first odometry of any robot
    t0 = bag.reference_start if bag.reference_start is not None else min(firsts, default=0.0)
    for name, pose in starts.items():
        track = bag.robots.get(name)
        simulated = name == LEADER or f'/{name}/wheel_commands' in bag.topics
        if track is None or track.t.size == 0 or not simulated:
            continue
        since = max(0.0, float(track.t[0]) - t0)
        allowed = START_TOLERANCE + scenario.robot.v_max * since
        gap = math.hypot(float(track.x[0]) - pose[0], float(track.y[0]) - pose[1])
        if gap > allowed:
            return (f'{name} starts at ({pose[0]:.4g}, {pose[1]:.4g}) in the config, its '
                    f'first odometry is at ({float(track.x[0]):.4g}, {float(track.y[0]):.4g}),'
                    f' {gap:.3g} m away')
    return None


def w_max_mismatch(bag: Bag, scenario: Scenario) -> Optional[str]:
    """The recorded checker judged the commands against another w_max than the config's
    (its /diagnostics statuses state the one it used), as a sentence; None otherwise."""
    recorded, _ = omega_max_known(bag)
    configured = scenario.robot.omega_max
    if recorded is None or abs(recorded - configured) <= 1e-9 * configured:
        return None
    return (f'the checker of the run judged against w_max = {recorded:g} rad/s, the config '
            f'has {configured:g} rad/s')


def slow_sampling(bag: Bag, tau: float) -> Optional[str]:
    """A realtime run whose robots published slower than ``SLOW_SHARE`` / tau, in words (the
    mean rate, the slowest robot's), as the checker's last line says it; None otherwise."""
    rates = robot_rates(bag)
    if not rates:
        return None
    slowest = min(rates, key=lambda n: rates[n])
    if rates[slowest] >= SLOW_SHARE / tau:
        return None
    mean = sum(rates.values()) / len(rates)
    return (f'the robots published odometry at {mean:.1f} Hz mean of the {1 / tau:g} Hz of '
            f'tau (slowest {slowest} {rates[slowest]:.1f} Hz): the run was short of CPU')


def robot_rates(bag: Bag) -> Dict[str, float]:
    """Each robot's odometry per second of its stamps [Hz] (two samples at least)."""
    out = {}
    for name, track in bag.robots.items():
        t = np.unique(track.t)
        if t.size >= 2 and t[-1] > t[0]:
            out[name] = float((t.size - 1) / (t[-1] - t[0]))
    return out


def config_differences(given: Dict[str, Any], recorded: Dict[str, Any]) -> List[str]:
    """``name (given vs recorded)`` for every parameter where two flat configs differ."""
    out = []
    for name in sorted(set(given) | set(recorded)):
        a, b = given.get(name), recorded.get(name)
        if _same(a, b):
            continue
        out.append(f'{name} ({_text(a)} vs {_text(b)})')
    return out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    numbers = (int, float)
    if (isinstance(a, numbers) and isinstance(b, numbers) and not isinstance(a, bool)
            and not isinstance(b, bool)):
        return float(a) == float(b)
    return bool(a == b)


def _text(value: Any) -> str:
    return 'unset' if value is None else str(value)


__all__ = ['RecordedConfig', 'config_differences', 'config_mismatch', 'recorded_scenario',
           'reference_gap', 'robot_rates', 'run_description', 'slow_sampling']
