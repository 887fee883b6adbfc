"""Helpers for in-process node tests: private contexts on their own domain, params files as
parameter overrides, bounded spinning."""
from __future__ import annotations

import os
import time
from typing import Any, Callable, Iterable, List

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from formation_control.core.config.parser import read_params_file
from domains import domain_cycle

_DOMAINS = domain_cycle(20, 139, os.getpid() * 7)


def next_domain() -> int:
    """A DDS domain id no other test of this run uses (20..139, or this worker's share,
    wrapping)."""
    return next(_DOMAINS)


def new_context() -> Context:
    context = Context()
    rclpy.init(context=context, domain_id=next_domain())
    return context


def overrides(config_path: Any, **extra: Any) -> List[Parameter]:
    """A params file (plus keyword extras, dots as '__') as parameter overrides."""
    flat = dict(read_params_file(config_path))
    flat.update({k.replace('__', '.'): v for k, v in extra.items()})
    return [Parameter(name, value=value) for name, value in flat.items()]


def spin_until(executor: SingleThreadedExecutor, done: Callable[[], bool],
               timeout: float) -> bool:
    """Spin until ``done()`` or ``timeout`` wall seconds; returns ``done()``."""
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    return done()


def spin_for(executor: SingleThreadedExecutor, seconds: float) -> None:
    """Spin for ``seconds`` wall seconds, whatever happens."""
    deadline = time.monotonic() + seconds
    spin_until(executor, lambda: time.monotonic() > deadline, seconds + 1.0)


def destroy(executor: SingleThreadedExecutor, nodes: Iterable[Any]) -> None:
    executor.shutdown()
    for node in nodes:
        node.destroy_node()
