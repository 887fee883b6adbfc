"""A node's options (its table in :mod:`formation_control.core.config.schema`) and the scenario
parameters, declared with descriptors and validated in one place.

rclpy's split, as ros2/demos' ``set_parameters_callback.py`` shows it: the on-set callback
validates (:func:`formation_control.core.config.schema.checked`: type, range, choices), the
post-set callback assigns the checked value. rclpy runs both for every ``declare_parameter``
too, so a value given at start-up and one set at run time go through the same check.
"""
from __future__ import annotations

from typing import Any, Callable, Dict, Generic, List, Mapping, Optional, Type, TypeVar

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from formation_control.core.time_mode import time_mode
from formation_control.core.config.parser import SCHEMA, scenario_from_parameters
from formation_control.core.config.errors import ParameterError
from formation_control.core.config.schema import allowed, checked, Option, table_of, typed
from formation_control.core.config.scenario import Scenario


class StartupError(Exception):
    """A node cannot start: the message names the parameter and why."""


def descriptor(option: Option) -> ParameterDescriptor:
    """The ROS descriptor of ``option``: its description, the values allowed as the
    descriptor's additional constraints, read-only unless the option is dynamic.

    Dynamically typed, with no descriptor range: the one check is :func:`checked` (an integer
    for a double is accepted, every refusal says the option's rule in the same words).
    """
    return ParameterDescriptor(description=option.description, dynamic_typing=True,
                               read_only=not option.dynamic,
                               additional_constraints=allowed(option))


T = TypeVar('T')


class NodeOptions(Generic[T]):
    """The options of ``options_class`` (a typed options class, the node's table) declared on
    ``node``; :attr:`now` is their checked values as an ``options_class``, remade after every
    change.

    ``defaults`` replaces a table default that the node computes at start-up (``robot_name``:
    the namespace). ``on_change(names)`` runs after a run-time change of dynamic options has
    been assigned. A value refused at start-up raises :class:`StartupError` with the rule.
    """

    def __init__(self, node: Node, options_class: Type[T],
                 defaults: Optional[Mapping[str, Any]] = None) -> None:
        table = table_of(options_class)
        self.options_class = options_class
        self.options = {option.name: option for option in table}
        self.values: Dict[str, Any] = {}
        self.on_change: Optional[Callable[[List[str]], None]] = None
        self.refusal = ''
        self.declaring = True
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._assign)
        defaults = defaults or {}
        for option in table:
            default = defaults.get(option.name, option.default)
            try:
                node.declare_parameter(option.name, None if default == [] else default,
                                       descriptor(option))
            except Exception as exc:  # noqa: BLE001 - rclpy's refusal: ours has the words
                raise StartupError(self.refusal or str(exc)) from exc
        self.declaring = False
        self.now: T = typed(options_class, self.values)

    def _value(self, param: Parameter) -> Any:
        option = self.options[param.name]
        value = None if param.type_ == Parameter.Type.NOT_SET else param.value
        if value is not None and not isinstance(value, (str, bool, int, float)):
            value = list(value)               # an array parameter
        return checked(option, value)

    def _validate(self, params: List[Parameter]) -> SetParametersResult:
        for param in params:
            if param.name in self.options:
                try:
                    self._value(param)
                except ParameterError as exc:
                    self.refusal = str(exc)
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _assign(self, params: List[Parameter]) -> None:
        names = [p.name for p in params if p.name in self.options]
        for param in params:
            if param.name in self.options:
                self.values[param.name] = self._value(param)
        if not self.declaring:
            self.now = typed(self.options_class, self.values)
        if names and not self.declaring and self.on_change is not None:
            self.on_change(names)


def declare_scenario(node: Node) -> None:
    """Declare every scenario parameter of :data:`SCHEMA` (unset ones stay NOT_SET)."""
    for spec in SCHEMA:
        node.declare_parameter(spec.name, None, ParameterDescriptor(
            description=spec.description, dynamic_typing=True, read_only=True))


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


def follow_time_mode(node: Node, name: str) -> None:
    """A mode on simulated time (lockstep) switches the node's ``use_sim_time`` on."""
    if time_mode(name).sim_time and not node.get_parameter('use_sim_time').value:
        node.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])


def scenario_and_options(node: Node, options_class: Type[T],
                         defaults: Optional[Mapping[str, Any]] = None) -> NodeOptions[T]:
    """The scenario parameters and the options of ``options_class`` declared on ``node``; a
    ``time_mode`` of lockstep switches ``use_sim_time`` on."""
    declare_scenario(node)
    options = NodeOptions(node, options_class, defaults)
    if 'time_mode' in options.options:
        follow_time_mode(node, options.values['time_mode'])
    return options
