"""The two time modes and everything each means, stated once (pure: no rclpy).

A node reads its ``time_mode`` option once, as :func:`time_mode`, and asks the mode; no node
compares the mode's name. What the modes mean (the discrete-time contract is the README's):

- **realtime**: wall clock; each node steps on its own timer at 1/tau, integrating over the
  time that really passed. Commands may come from anything that publishes on ``cmd_vel``
  (``cmd_vel_source: any``), control loops subscribe best effort (a lost pose is skipped, not
  waited for), QoS deadlines and liveliness are watched on the wall clock, the estimate (7) is
  limited to Omega_max by default (jitter near D = 0 makes the backward difference large), the
  checker compares each robot's newest state with the others', and the recorder logs each
  message at its receive time.
- **lockstep**: simulated time on ``/clock`` (``use_sim_time``); a step is one tick of the
  lockstep clock, which ticks once every robot has answered the step before. A command must
  carry the stamp of the state it answers, the state topics are reliable, there are no
  wall-clock deadlines, (7) is the paper's unchanged, states are joined by their stamp, and
  the recorder logs each message at its header stamp (identical bags run to run).

The run scripts ask the same modes (``formation_control.runs``): what drives the end of a run
(the clock's last step, or the duration of wall time) follows ``stepped``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict


@dataclass(frozen=True)
class TimeMode:
    """What one time mode means for every node (see the module docstring)."""

    #: the ``time_mode`` option's value
    name: str
    #: the nodes run on simulated time from ``/clock`` (``use_sim_time`` on)
    sim_time: bool
    #: a step is driven by the lockstep clock's tick, not by a wall-clock timer
    stepped: bool
    #: ``cmd_vel`` must be stamped: a command names the state (step) it answers
    needs_stamped_commands: bool
    #: robot_sim may follow any command (``cmd_vel_source: any``), not only answers
    follows_any_command: bool
    #: the states of one instant are joined by their stamp (the checker's markers, errors and
    #: separation; its restart lines give simulated times)
    joins_by_stamp: bool
    #: control loops subscribe best effort (realtime) rather than with the reliable state QoS
    best_effort_control: bool
    #: QoS deadlines and liveliness leases are watched by default (wall-clock time)
    watches_deadlines: bool
    #: ``theta_d_rate_limit: auto`` limits theta_d_hat of (7) to Omega_max
    limits_rate_by_default: bool
    #: the recorder's ``log_time: auto`` is a message's header stamp (identical bags run to
    #: run), not when it was received
    logs_header_time: bool

    def rate_limited(self, option: str, configured: str = 'auto') -> bool:
        """Whether theta_d_hat is clipped to Omega_max: the node's ``theta_d_rate_limit``
        option (``on`` | ``off`` | ``auto``) overrides the config's
        ``controller.theta_d_rate_limit`` (``configured``); where both are ``auto``, the mode
        says (on in realtime, off in lockstep)."""
        chosen = configured if option == 'auto' else option
        return chosen == 'on' or (chosen == 'auto' and self.limits_rate_by_default)

    def __str__(self) -> str:
        return self.name


REALTIME = TimeMode('realtime', sim_time=False, stepped=False, needs_stamped_commands=False,
                    follows_any_command=True, joins_by_stamp=False, best_effort_control=True,
                    watches_deadlines=True, limits_rate_by_default=True,
                    logs_header_time=False)
LOCKSTEP = TimeMode('lockstep', sim_time=True, stepped=True, needs_stamped_commands=True,
                    follows_any_command=False, joins_by_stamp=True, best_effort_control=False,
                    watches_deadlines=False, limits_rate_by_default=False,
                    logs_header_time=True)
#: Every mode by its option value.
TIME_MODES: Dict[str, TimeMode] = {mode.name: mode for mode in (REALTIME, LOCKSTEP)}


def time_mode(name: str) -> TimeMode:
    """The mode a ``time_mode`` option names (the option's check has refused any other)."""
    try:
        return TIME_MODES[name]
    except KeyError:
        raise ValueError(f'time_mode = {name!r}: must be one of '
                         f'{", ".join(TIME_MODES)}') from None
