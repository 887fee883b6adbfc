"""The one schema mechanism: an :class:`Option` states one parameter (name, type, default, unit,
range or values allowed, description), for a node option (``-p NAME:=VALUE``) and a scenario
parameter of the params file (``robot.wheel_radius``) alike.

A node's options are a frozen dataclass whose fields are made with :func:`option_field`: the
class is the node's one table (:func:`table_of`) and, filled with checked values
(:func:`typed`), the typed object the node reads. From the table come the declaration with
descriptors (``formation_control.nodes.plumbing.declared_options``), the check of every value
(:func:`checked`), ``--help`` (:func:`help_text`) and docs/reference.md
(``formation_control.core.options.option_tables``). The scenario's parameters are
:data:`formation_control.core.config.parser.SCHEMA`.

Pure: no ROS import.
"""
from __future__ import annotations

import math
import re
import textwrap
from dataclasses import dataclass, field, fields
from typing import Any, cast, List, Optional, Sequence, Tuple, Type, TypeVar

from formation_control.core.config.errors import ParameterError

#: The value types an option may have (ROS parameter types).
KINDS = ('bool', 'int', 'double', 'string', 'string_array', 'double_array')


@dataclass(frozen=True)
class Option:
    """One node option.

    ``default`` None means not set (an option the node does without unless it is given);
    ``shown_default`` replaces the default in ``--help`` and docs/reference.md where the node
    computes it at start-up (``robot_name``: the namespace). ``minimum``/``maximum`` bound a
    number (in ``unit``), ``choices`` a string, ``length`` an array. ``regex`` says a string is
    a regular expression; ``required`` (a hint) that an empty string is refused. ``dynamic``
    options may be set at run time, every other one is read-only once the node runs.
    """

    name: str
    kind: str
    default: Any
    description: str
    unit: str = ''
    minimum: Optional[float] = None
    maximum: Optional[float] = None
    choices: Tuple[str, ...] = ()
    length: Optional[int] = None
    regex: bool = False
    required: str = ''
    shown_default: str = ''
    dynamic: bool = False

    def __post_init__(self) -> None:
        assert self.kind in KINDS, self.kind
        if self.default is not None and not self.shown_default:
            checked(self, self.default)       # a table's own default must pass its rules


def _numbers(option: Option, value: Any) -> List[float]:
    items = list(value) if isinstance(value, (list, tuple)) else None
    if items is None or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                for v in items):
        raise ParameterError(option.name, value, 'must be a list of numbers')
    return [float(v) for v in items]


def _range_rule(option: Option) -> str:
    unit = f' {option.unit}' if option.unit else ''
    low, high = (_number(v, option.unit) for v in (option.minimum, option.maximum))
    return f'[{low}, {high}]{unit}'


def checked(option: Option, value: Any) -> Any:
    """``value`` of ``option`` in its Python type (an int given for a double is a float), or
    :class:`ParameterError` naming the option, the value and the rule it breaks. None (not
    set) is the option's default when that is None or [] (rclpy declares no empty list), and
    refused otherwise."""
    if value is None and option.default in (None, []):
        return None if option.default is None else []
    kind = option.kind
    if kind == 'bool':
        if not isinstance(value, bool):
            raise ParameterError(option.name, value, 'must be true or false')
        return value
    if kind in ('int', 'double'):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                kind == 'int' and not isinstance(value, int)):
            raise ParameterError(option.name, value, 'must be an integer' if kind == 'int'
                                 else 'must be a number')
        try:
            number = float(value)
        except OverflowError:
            number = math.inf                       # a 401-digit integer: out of every range
        low = -math.inf if option.minimum is None else option.minimum
        high = math.inf if option.maximum is None else option.maximum
        if not math.isfinite(number) or not low <= number <= high:
            rule = (f'must be in {_range_rule(option)}' if option.minimum is not None
                    else 'must be a finite number')
            raise ParameterError(option.name, value, rule)
        return int(value) if kind == 'int' else number
    if kind == 'string':
        if not isinstance(value, str):
            raise ParameterError(option.name, value, 'must be a string')
        if option.choices and value not in option.choices:
            raise ParameterError(option.name, value,
                                 f'must be one of {", ".join(option.choices)}')
        if option.required and not value:
            raise ParameterError(option.name, value, option.required)
        if option.regex:
            try:
                re.compile(value)
            except re.error as exc:
                raise ParameterError(option.name, value, f'not a regular expression: {exc}')
        return value
    if kind == 'string_array':
        items = list(value) if isinstance(value, (list, tuple)) else None
        if items is None or not all(isinstance(v, str) for v in items):
            raise ParameterError(option.name, value, 'must be a list of strings')
        return [v for v in items if v]
    numbers = _numbers(option, value)
    if option.length is not None and len(numbers) != option.length:
        raise ParameterError(option.name, numbers,
                             f'must be {option.length} numbers{_unit_words(option)}')
    if not all(math.isfinite(v) for v in numbers):
        raise ParameterError(option.name, numbers, 'must be finite numbers')
    return numbers


def _unit_words(option: Option) -> str:
    return f' ({option.unit})' if option.unit else ''


# --- rendering ----------------------------------------------------------------------------------
def _number(value: Optional[float], unit: str = '') -> str:
    if value is None:
        return ''
    if abs(value) == 4.0 * math.pi:
        return f'{"-" if value < 0 else ""}4 pi'
    if unit == 'bytes' and value >= 1 << 20:
        for prefix, power in (('TiB', 40), ('GiB', 30), ('MiB', 20)):
            if int(value) % (1 << power) == 0:
                return f'{int(value) >> power} {prefix}'
    return f'{value:g}'.replace('e+0', 'e').replace('e+', 'e')


def shown_default(option: Option) -> str:
    """The default as ``--help`` and docs/reference.md show it."""
    if option.shown_default:
        return option.shown_default
    value = option.default
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return f'"{value}"' if not value else value
    if isinstance(value, list):
        return '[' + ', '.join(f'{v:g}' for v in value) + ']'
    unit = f' {option.unit}' if option.unit == 's' else ''
    return f'{_number(value, option.unit)}{unit}'


def allowed(option: Option) -> str:
    """The values allowed, in words: a range with its unit, the choices, or ''."""
    if option.choices:
        return ', '.join(option.choices)
    if option.minimum is not None:
        return _range_rule(option)
    if option.length is not None:
        return f'{option.length} numbers{_unit_words(option)}'
    return ''


def run_time(option: Option) -> str:
    return '; settable at run time' if option.dynamic else ''


def cell(text: str) -> str:
    """``text`` as Markdown shows it literally in a table cell: ``|`` would end the cell, ``*``
    start emphasis, ``<robot>`` be taken for an HTML tag."""
    for char, escaped in (('|', '\\|'), ('*', '\\*'), ('<', '&lt;'), ('>', '&gt;')):
        text = text.replace(char, escaped)
    return text


def help_text(options: Sequence[Option], width: int = 96) -> str:
    """The options part of a node's ``--help``: name, default, values and description."""
    out = []
    for option in options:
        values = allowed(option)
        head = f'  {option.name} ({option.kind}, default {shown_default(option)}' + (
            f'; {values}' if values else '') + run_time(option) + ')'
        out.append(head)
        out.append(textwrap.fill(option.description, width=width, initial_indent='      ',
                                 subsequent_indent='      '))
    return '\n'.join(out)


# --- typed options ------------------------------------------------------------------------------
T = TypeVar('T')


def option_field(option: Option) -> Any:
    """A dataclass field for ``option``: its default (a fresh list for an array) and the option
    itself in the field's metadata, so that the typed class is the table."""
    if isinstance(option.default, list):
        value = list(option.default)
        return field(default_factory=lambda: list(value), metadata={'option': option})
    return field(default=option.default, metadata={'option': option})


def table_of(options_class: Type[Any]) -> Tuple[Option, ...]:
    """The table of a typed options class (its fields, in order): what a node declares and
    checks, ``--help`` prints and docs/reference.md lists. Each field is named as its option."""
    table = tuple(f.metadata['option'] for f in fields(options_class))
    for f, option in zip(fields(options_class), table):
        assert f.name == option.name, (options_class.__name__, f.name, option.name)
    return table


def typed(options_class: Type[T], values: Any) -> T:
    """An instance of ``options_class`` from checked values by option name."""
    names = [f.name for f in fields(cast(Any, options_class))]
    return options_class(**{name: values[name] for name in names})
