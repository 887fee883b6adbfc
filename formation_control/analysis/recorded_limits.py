"""What a bag says of its own run when no config does: the sample time its streams keep,
w_max as the project's checker published it on /diagnostics (a foreign or absurd status
ignored and counted; statuses that disagree leave w_max unjudged), and which of a robot's
recorded commands are its own (those it followed).
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Dict, Optional, Tuple

import numpy as np

from formation_control.bag.reader import Bag, RobotTrack
from formation_control.core.config.scenario_keys import SCHEMA_BY_NAME


def _omega_max_from_diagnostics(bag: Bag) -> Optional[float]:
    """w_max [rad/s] as the checker's diagnostics give it (see :func:`omega_max_known`)."""
    return omega_max_known(bag)[0]


#: The w_max [rad/s] a status may give: what robot.max_angular_speed may be in a config.
OMEGA_MAX_RANGE = (SCHEMA_BY_NAME['robot.max_angular_speed'].minimum or 0.0,
                   SCHEMA_BY_NAME['robot.max_angular_speed'].maximum or math.inf)


def omega_max_known(bag: Bag) -> Tuple[Optional[float], str]:
    """(w_max [rad/s] of the recorded checker's diagnostics, or None; how it is known, or
    why it cannot be judged). Only statuses named as the checker names them (``checker:
    <robot>``, a robot of the bag) with a value a config could give (OMEGA_MAX_RANGE) count;
    any other status carrying ``omega_max`` (nan, -1, 1e308, text, another name) is ignored and
    counted. Statuses that disagree (a foreign
    ``omega_max = 1e308`` beside the checker's 11.5) leave w_max unjudged: nothing in a bag
    says which of them is the checker."""
    seen: Dict[float, int] = {}
    ignored = 0
    for d in bag.diagnostics:
        if 'omega_max' not in d.values:
            continue
        try:
            value = float(d.values['omega_max'])
        except ValueError:
            value = math.nan
        robot = d.name[len('checker: '):] if d.name.startswith('checker: ') else ''
        if (robot not in bag.robots or not math.isfinite(value)
                or not OMEGA_MAX_RANGE[0] <= value <= OMEGA_MAX_RANGE[1]):
            ignored += 1
            continue
        seen[value] = seen.get(value, 0) + 1
    aside = (f' ({ignored} other /diagnostics statuses with an omega_max ignored)' if ignored
             else '')
    if not seen:
        return None, ('no config and no w_max in the checker\'s /diagnostics: w_max cannot be '
                      'judged' + aside)
    if len(seen) > 1:
        values = ', '.join(f'{v:g}' for v in sorted(seen))
        return None, (f'the /diagnostics statuses give different w_max ({values} rad/s): w_max '
                      'cannot be judged without a config' + aside)
    value = next(iter(seen))
    return value, f'w_max = {value:g} rad/s from the checker\'s /diagnostics' + aside


def median_sample_time(bag: Bag) -> float:
    """The median period between odometry samples of every robot [s]; of the commands in a
    bag without odometry; nan without either."""
    diffs = [np.diff(r.t) for r in bag.robots.values() if r.t.size > 2]
    if not diffs:
        diffs = [np.diff(r.cmd_t) for r in bag.robots.values() if r.cmd_t.size > 2]
    diffs = [d[d > 0] for d in diffs]
    if not diffs or not sum(d.size for d in diffs):
        return math.nan
    return float(np.median(np.concatenate(diffs)))


def own_commands(track: RobotTrack) -> Tuple[RobotTrack, np.ndarray]:
    """The track with only the robot's own commands, as robot_sim follows them, and the
    omega_cmd [rad/s] of the others. The formation's controllers stamp a command with the
    stamp of the state it answers, so when some of the robot's commands answer a recorded
    state, those that answer none are another publisher's (or their state is not in the bag).
    When none answers one (unstamped Twist, a controller of another convention), all are its
    own."""
    answers = np.isin(track.cmd_t, track.t)
    if answers.all() or not answers.any():
        return track, np.empty(0)
    return replace(track, cmd_t=track.cmd_t[answers], v_cmd=track.v_cmd[answers],
                   omega_cmd=track.omega_cmd[answers]), track.omega_cmd[~answers]
