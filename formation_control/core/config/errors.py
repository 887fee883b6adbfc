"""The project's exception type for invalid parameters and configuration."""
from __future__ import annotations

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
        super().__init__(f'{name} = {value!r}: {rule}')
