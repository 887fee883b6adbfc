"""The hot paths compiled by numba, cached on disk: one function per callback, that takes a
message's CDR bytes (a ``uint8`` array) and the node's state, and returns a :class:`Outcome`
code with the new state, having written the output's bytes into a template.

Every check and every equation in them is a :func:`formation_control.core._jit.jitable`
function of ``core`` that the Python path calls too: one source. A compiled path handles the
plain case only; for anything else (a refused field, a pose that jumped, a stream that is not
plainly the next message, another encoding) it changes nothing and says why, and the node
runs its Python path on the same message, which refuses, counts and logs as it always did.
"""
from __future__ import annotations

from enum import IntEnum
from typing import Any, Callable, Dict

from formation_control.core._jit import drop_stale_cache, register_jitables

#: Every module the hot paths inline (numba's cache is keyed on the defining file alone).
HOT_PATH_SOURCES = ('hot_path/follower_path.py', 'hot_path/robot_path.py',
                    'hot_path/checker_path.py', 'wire/cdr.py',
                    'control/controller.py', 'control/kinematics.py', 'control/slots.py',
                    'control/leader_predictor.py', 'inputs/stamps.py', 'inputs/received.py',
                    'inputs/frames.py', 'floating.py', '_jit.py')


class Outcome(IntEnum):
    """What a compiled path did with a message."""

    DONE = 0           # handled: the output's bytes are written, the new state returned
    NOT_READ = 1       # not plain little-endian CDR of the type, or too short
    REFUSED = 2        # a field the input checks refuse (the Python path says which)
    NOT_PLAIN = 3      # not plainly the next of its stream (a jump, the same stamp again)


_COMPILED: Dict[str, Callable[..., Any]] = {}


def compiled(function: Callable[..., Any]) -> Callable[..., Any]:
    """``function`` compiled by numba (cached on disk; compiled, or loaded from the cache, on
    the first call in a process)."""
    key = f'{function.__module__}.{function.__qualname__}'
    if key not in _COMPILED:
        from numba import njit
        for module in ('follower_path', 'robot_path', 'checker_path'):
            drop_stale_cache(__file__, f'{module}.', HOT_PATH_SOURCES)
        register_jitables()
        _COMPILED[key] = njit(cache=True, nogil=True)(function)
    return _COMPILED[key]
