"""When the checker's /diagnostics array goes out, and what it holds.

Realtime: every ``diagnostics_period``, with what the checker holds then.

Lockstep: the array of T = k * diagnostics_period is the formation as of the steps before T,
stamped T. The checker is no part of the lockstep handshake and takes its topics in whatever
order its executor serves them, so what it held when its own /clock reached T differed from run
to run (one run's array at t = 1 s counted the leader's 100 commands, the next run's 99; the
closest approach at 1.99 s or at 2 s). Here each robot's status is taken when its own command
of the step before T has been judged (a robot's commands are judged in stamp order, so it then
holds exactly the commands before T), the followers' separation when their sample of that step
is taken, and the array goes out once all are in: the same arrays on every run. A robot still
missing WAIT_LIMIT of wall time after the first status of T was taken (one that fell silent)
does not hold the array back: its status as it is then goes in.
"""
from __future__ import annotations

import time
from typing import Callable, Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticStatus

from formation_control.nodes.checker.robot_watch import RobotWatch

#: Wall time [s] a lockstep array waits for a robot's step before it goes out without it.
WAIT_LIMIT = 1.0


class DiagnosticsDue:
    """The arrays of ``robots`` every ``period_ns`` [ns] (lockstep: steps of ``step_ns``),
    each robot's status by ``status_of``, the followers' separation by ``separation_of`` (None:
    fewer than two followers), given to ``publish(stamp [ns], statuses)`` in robot order with
    the separation last."""

    def __init__(self, robots: Dict[str, RobotWatch], step_ns: int, period_ns: int,
                 status_of: Callable[[RobotWatch], DiagnosticStatus],
                 separation_of: Optional[Callable[[], DiagnosticStatus]],
                 publish: Callable[[int, List[DiagnosticStatus]], None]) -> None:
        self.robots = robots
        self.step_ns, self.period_ns = step_ns, max(period_ns, step_ns)
        self.status_of, self.separation_of = status_of, separation_of
        self.publish = publish
        #: lockstep: the T [ns] of each robot's next status and of the next separation
        self.next_at = {name: self.period_ns for name in robots}
        self.next_separation = self.period_ns
        #: lockstep: the statuses taken of each T that waits, and when its first was [s]
        self.taken: Dict[int, Dict[str, DiagnosticStatus]] = {}
        self.first_taken: Dict[int, float] = {}

    def now(self, stamp: int) -> None:
        """Realtime: the array of now, ``stamp`` [ns]."""
        statuses = [self.status_of(watch) for watch in self.robots.values()]
        if self.separation_of is not None:
            statuses.append(self.separation_of())
        self.publish(stamp, statuses)

    def judged(self, watch: RobotWatch) -> None:
        """Lockstep: ``watch``'s robot had a command judged its own (stamp ``last_stamp``)."""
        while watch.last_stamp >= self.next_at[watch.name] - self.step_ns:
            at = self.next_at[watch.name]
            self.next_at[watch.name] = at + self.period_ns
            self._take(at, watch.name, self.status_of(watch))

    def sampled(self, stamp: int) -> None:
        """Lockstep: the followers' separation was sampled at ``stamp`` [ns]."""
        while self.separation_of is not None and stamp >= self.next_separation - self.step_ns:
            at = self.next_separation
            self.next_separation = at + self.period_ns
            self._take(at, '', self.separation_of())

    def look(self) -> None:
        """On the wall clock: an array that waited WAIT_LIMIT goes out, what is missing taken
        as it is now."""
        for at in [a for a, since in self.first_taken.items()
                   if time.monotonic() - since > WAIT_LIMIT]:
            for name, watch in self.robots.items():
                if self.next_at[name] <= at:
                    self.next_at[name] = at + self.period_ns
                    self._take(at, name, self.status_of(watch))
            if self.separation_of is not None and self.next_separation <= at:
                self.next_separation = at + self.period_ns
                self._take(at, '', self.separation_of())

    def _take(self, at: int, name: str, status: DiagnosticStatus) -> None:
        taken = self.taken.setdefault(at, {})
        self.first_taken.setdefault(at, time.monotonic())
        taken[name] = status
        if len(taken) < len(self.robots) + (self.separation_of is not None):
            return
        del self.taken[at], self.first_taken[at]
        self.publish(at, [taken[n] for n in self.robots]
                     + ([taken['']] if self.separation_of is not None else []))
