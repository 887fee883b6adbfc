"""The project's exception type for invalid parameters and configuration."""
from __future__ import annotations

import math
from typing import Any


class ParameterError(ValueError):
    """An invalid parameter: the message names the parameter, its value and the rule broken.

    Parameters
    ----------
    name : str
        Dotted parameter name as in the params file (``robot.max_wheel_speed``).
    value : Any
        The offending value.
    rule : str
        The rule it breaks, in words (``must be > 0``).
    """

    def __init__(self, name: str, value: Any, rule: str) -> None:
        self.name = name
        self.value = value
        self.rule = rule
        super().__init__(f'{name} = {shortened(repr(value))}: {rule}')


#: Longest value a message quotes whole [characters].
LONGEST_VALUE = 120


def shortened(text: str, longest: int = LONGEST_VALUE) -> str:
    """``text``, cut in the middle to at most ``longest`` characters."""
    if len(text) <= longest:
        return text
    half = (longest - 5) // 2
    return f'{text[:half]} ... {text[-half:]} ({len(text)} characters)'


def require_finite(name: str, value: float) -> None:
    """ParameterError unless ``value`` is a finite number (bool is not)."""
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ParameterError(name, value, 'must be a finite number')


def require_positive(name: str, value: float) -> None:
    """ParameterError unless ``value`` is a finite number > 0."""
    require_finite(name, value)
    if value <= 0.0:
        raise ParameterError(name, value, 'must be > 0')


def require_open_unit(name: str, value: float) -> None:
    """ParameterError unless ``value`` is a finite number in (0, 1)."""
    require_finite(name, value)
    if not 0.0 < value < 1.0:
        raise ParameterError(name, value, 'must lie in the open interval (0, 1)')
