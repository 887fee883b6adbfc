"""Node options and scenario parameters declared with descriptors, validated at start-up."""
from __future__ import annotations

import math
from typing import Any, Dict, List, Optional

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from formation_control.core.config import SCHEMA, scenario_from_parameters
from formation_control.core.params import Scenario


TIME_MODES = ('realtime', 'lockstep')


def declare_serialized_publish(node: Node) -> bool:
    """The ``serialized_publish`` option: publish the per-step messages (odometry, TF, joint
    states, commands, the leader pose) as CDR bytes packed by :mod:`formation_control.nodes.cdr`
    (true, 3-5x cheaper a message) or as rclpy message objects (false: the earlier path, kept
    for comparison; the content is the same)."""
    return bool(declare(node, 'serialized_publish', True, 'publish the per-step messages as '
                        'CDR bytes packed here (false: rclpy message objects, the same '
                        'content, 3-5x the CPU per message)'))


class StartupError(Exception):
    """A node cannot start: the message names the parameter and why."""


#: Every node option declared through :func:`declare` in this process, for ``--help``.
DECLARED: List[Dict[str, Any]] = []


def declare(node: Node, name: str, default: Any, description: str,
            minimum: Optional[float] = None, maximum: Optional[float] = None,
            read_only: bool = False) -> Any:
    """Declare a node option with a descriptor (and range); return its checked value.

    A float option also accepts an integer value (``-p run_duration:=5``), as a user expects;
    a value of the wrong type or out of range raises :class:`StartupError` naming the option.
    """
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    is_float = isinstance(default, float)
    numeric = isinstance(default, (int, float)) and not isinstance(default, bool)
    if numeric and minimum is not None and maximum is not None:
        if is_float:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(minimum), to_value=float(maximum), step=0.0)]
        else:
            descriptor.integer_range = [IntegerRange(from_value=int(minimum),
                                                     to_value=int(maximum), step=1)]
    DECLARED.append({'name': name, 'default': default, 'description': description,
                     'minimum': minimum, 'maximum': maximum})
    if not is_float:
        return node.declare_parameter(name, default, descriptor).value
    descriptor.dynamic_typing = True
    value = node.declare_parameter(name, default, descriptor).value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise StartupError(f'{name} = {value!r}: must be a number')
    value = float(value)
    if not math.isfinite(value) or (minimum is not None and value < minimum) or (
            maximum is not None and value > maximum):
        raise StartupError(f'{name} = {value!r}: must be a finite number in '
                           f'[{minimum}, {maximum}]')
    return value


def declare_scenario(node: Node) -> None:
    """Declare every scenario parameter of :data:`SCHEMA` (unset ones stay NOT_SET)."""
    for spec in SCHEMA:
        descriptor = ParameterDescriptor(description=spec.description, dynamic_typing=True,
                                         read_only=True)
        if spec.kind == 'double' and spec.minimum is not None and spec.maximum is not None:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=spec.minimum, to_value=spec.maximum, step=0.0)]
        node.declare_parameter(spec.name, None, descriptor)


def scenario_of(node: Node) -> Scenario:
    """The node's scenario parameters, validated by the one core parser."""
    values: Dict[str, Any] = {}
    for spec in SCHEMA:
        param = node.get_parameter(spec.name)
        value = None if param.type_ == Parameter.Type.NOT_SET else param.value
        if value is not None and not isinstance(value, (str, bool, int, float)):
            value = list(value)
        values[spec.name] = value
    return scenario_from_parameters(values)


def time_mode_of(node: Node) -> str:
    """Declare and check ``time_mode``; lockstep switches ``use_sim_time`` on."""
    mode = declare(node, 'time_mode', 'realtime', 'realtime (wall clock, timers at 1/tau) or '
                   'lockstep (/clock advanced by lockstep_clock when every robot reported)')
    if mode not in TIME_MODES:
        raise StartupError(f'time_mode = {mode!r}: must be one of {", ".join(TIME_MODES)}')
    if mode == 'lockstep' and not node.get_parameter('use_sim_time').value:
        node.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
    return str(mode)
