"""Log lines that say what happened once per episode, not once per message."""
from __future__ import annotations

from typing import Any, Callable, Optional

from formation_control.core.inputs.received import Episodes


def emit(log: Callable[[str], Any], message: str) -> None:
    """Call a logger method (``logger.info`` ...) from a line of its own per severity.

    rclpy keys its log-call context by the calling line and refuses a second severity from
    the same line (``ValueError: Logger severity cannot be changed between calls``).
    """
    kind = getattr(log, '__name__', '')
    if kind == 'debug':
        log(message)
    elif kind == 'info':
        log(message)
    elif kind in ('warning', 'warn'):
        log(message)
    elif kind == 'error':
        log(message)
    elif kind == 'fatal':
        log(message)
    else:
        log(message)


class OnceLogger:
    """Log a condition once when it starts; log again only after it has been clear for
    ``quiet`` seconds (:class:`formation_control.core.inputs.received.Episodes`): good and bad
    input interleaved (a foreign publisher beside a good one) give one line per episode, not one
    per message. The closing line says how often the condition was seen."""

    def __init__(self, log: Callable[[str], Any], quiet: float = 1.0) -> None:
        self._log = log
        self.episodes = Episodes(quiet=quiet)

    def start(self, key: str, message: str) -> bool:
        """The condition ``key`` holds: log ``message`` if this starts an episode."""
        if not self.episodes.seen(key):
            return False
        emit(self._log, message)
        return True

    def clear(self, key: str, message: Optional[str] = None,
              log: Optional[Callable[[str], Any]] = None) -> None:
        """The condition ``key`` does not hold: log ``message`` (with ``log`` or the default)
        if this ends its episode."""
        episode = self.episodes.clear(key)
        if episode is not None and message:
            seen = (f' (seen {episode.count} times over {episode.last - episode.start:.1f} s)'
                    if episode.count > 1 else '')
            emit(log or self._log, message + seen)

    def count(self, key: str) -> int:
        """How often ``key`` was seen in all."""
        return self.episodes.total.get(key, 0)
