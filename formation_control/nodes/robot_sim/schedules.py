"""robot_sim's two schedules, one per time mode, chosen once at start-up: what a command and a
tick (the /clock tick in lockstep, the timer in realtime) do. Each returns the steps to take,
in order; the node integrates each (34) and publishes the state after it.

- :class:`LockstepSteps`: the command stamped t_k moves the pose from t_k to t_k+1, published on
  the /clock tick t_k+1; the tick of the current step publishes its state again (a nudge).
- :class:`RealtimeSteps`: the newest command is held until the next one or ``cmd_vel_timeout``;
  each timer tick integrates it over the time that really passed since the last tick (at most
  MAX_REALTIME_STEP tau), so late ticks slow nothing down, and publishes the state stamped now.
"""
from __future__ import annotations

from typing import Callable, Dict, List, NamedTuple, Optional, Sequence, Tuple

from formation_control.core.inputs.stamps import NS_PER_S
from formation_control.nodes.plumbing.logs import OnceLogger
from formation_control.nodes.plumbing.messages import ns_to_step

#: realtime: the longest interval [in tau] a late tick integrates over.
MAX_REALTIME_STEP = 10.0

#: A wheel command: (v [m/s], omega [rad/s]).
WheelCommand = Tuple[float, float]


class Step(NamedTuple):
    """A step to take: ``command`` held for ``seconds`` [s] (None: no motion, the state is
    published again), then the state published stamped ``stamp`` [ns]."""

    command: Optional[WheelCommand]
    seconds: float
    stamp: int


#: No step to take.
NO_STEPS: Tuple[Step, ...] = ()


class LockstepSteps:
    """lockstep at sample time ``tau`` [s] (``tau_ns`` [ns]): a step once its tick and its
    command are here; ``warn`` takes a tick that is not the lockstep clock's."""

    def __init__(self, name: str, tau: float, tau_ns: int, warn: OnceLogger) -> None:
        self.name = name
        self.tau, self.tau_ns = tau, tau_ns
        self.warn = warn
        self.step = 0                                 # the pose held is at t_step
        self.pending: Dict[int, WheelCommand] = {}    # commands by step
        self.tick = -1                                # the newest tick taken

    def take_command(self, command: WheelCommand, stamp: Optional[int]) -> Sequence[Step]:
        """The command of the current step (the first one wins), then every step due."""
        assert stamp is not None                  # lockstep needs stamped commands
        k = ns_to_step(stamp, self.tau_ns)
        if k == self.step and k not in self.pending:   # only the current step: bounded
            self.pending[k] = command
        # the common case, the command before its tick: nothing is due yet
        return self._advance([]) if self.tick > self.step else NO_STEPS

    def take_tick(self, stamp: int) -> Sequence[Step]:
        """A /clock tick at ``stamp`` [ns]: the current state again on its own step's tick,
        then every step due; a tick that leaps ahead is refused with one line."""
        tick = ns_to_step(stamp, self.tau_ns)
        if tick < self.tick:
            return NO_STEPS
        if tick > max(self.tick, self.step) + 1:
            # the lockstep clock advances one step at a time: a leap is not its tick
            self.warn.start('bad_clock', f'{self.name}: refused a /clock tick at step {tick} '
                            f'(this robot is at step {self.step}): not from the lockstep clock')
            return NO_STEPS
        self.tick = tick
        again = [Step(None, self.tau, self.step * self.tau_ns)] if tick == self.step else []
        return self._advance(again)

    def _advance(self, out: List[Step]) -> List[Step]:
        """Every step while the clock is ahead and the command of the current step is here,
        appended to ``out``."""
        while self.tick > self.step and self.step in self.pending:
            command = self.pending.pop(self.step)
            self.step += 1
            out.append(Step(command, self.tau, self.step * self.tau_ns))
        return out


class RealtimeSteps:
    """realtime at sample time ``tau`` [s]: the newest command held, for at most ``timeout``
    [s] of ``now_ns`` (the node's clock [ns]); ``warn`` and ``info`` take the timeout's
    episode."""

    def __init__(self, name: str, tau: float, timeout: float, now_ns: Callable[[], int],
                 warn: OnceLogger, info: Callable[[str], None]) -> None:
        self.name = name
        self.tau = tau
        self.timeout = timeout
        self.now_ns = now_ns
        self.warn = warn
        self.info = info
        self.command: WheelCommand = (0.0, 0.0)
        self.command_time: Optional[int] = None      # when the held command came [ns]
        self.started = False
        self.last_tick: Optional[int] = None         # the last timer tick [ns]

    def take_command(self, command: WheelCommand, stamp: Optional[int]) -> Sequence[Step]:
        """Held until the next one, or until the timeout: no step now."""
        self.command = command
        self.command_time = self.now_ns()
        return NO_STEPS

    def take_tick(self, now_ns: int) -> Sequence[Step]:
        """A timer tick at ``now_ns`` [ns]: the held command (zero once it is older than the
        timeout) over the time since the last tick, within [0, MAX_REALTIME_STEP tau]; the
        first tick only publishes the start."""
        seconds = self.tau
        if self.started and self.last_tick is not None:
            dt = (now_ns - self.last_tick) / NS_PER_S
            seconds = min(max(dt, 0.0), MAX_REALTIME_STEP * self.tau)
        self.last_tick = now_ns
        command: Optional[WheelCommand] = None
        if self.started:
            fresh = (self.command_time is not None
                     and now_ns - self.command_time <= self.timeout * NS_PER_S)
            if not fresh and self.command_time is not None:
                self.warn.start('timeout', f'{self.name}: no cmd_vel for more than '
                                f'{self.timeout} s, stopping')
            elif fresh:
                self.warn.clear('timeout', f'{self.name}: cmd_vel again', self.info)
            command = self.command if fresh else (0.0, 0.0)
        self.started = True
        return [Step(command, seconds, now_ns)]
