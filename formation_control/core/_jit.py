"""Make a scalar core function callable from numba-compiled kernels, unchanged for Python callers.

``register_jitable`` leaves the function a plain Python function (the ROS nodes call it as such)
and lets :mod:`formation_control.core.sim` compile it into its kernel: one source for both.
"""
from __future__ import annotations

from typing import Callable, TypeVar

F = TypeVar('F', bound=Callable[..., object])

try:
    from numba.extending import register_jitable as _register_jitable
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - numba is pinned in requirements.txt
    HAVE_NUMBA = False


def jitable(func: F) -> F:
    """Return ``func`` itself, registered for use inside numba kernels when numba is present."""
    if not HAVE_NUMBA:  # pragma: no cover
        return func
    registered: F = _register_jitable(func)
    return registered
