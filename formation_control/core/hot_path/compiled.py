"""The hot paths compiled by numba, cached on disk: one function per callback, that takes a
message's CDR bytes (a ``uint8`` array) and the node's state, and returns an ``Outcome`` code
(:mod:`formation_control.core.hot_path.outcome`) with the new state, having written the
output's bytes into a template.

Every check and every equation in them is a :func:`formation_control.core._jit.jitable`
function of ``core`` that the Python path calls too: one source. A compiled path handles the
plain case only; for anything else (a refused field, a pose that jumped, a stream that is not
plainly the next message, another encoding) it changes nothing and says why, and the node
runs its Python path on the same message, which refuses, counts and logs as it always did.

A process loads its nodes' compiled paths in the background (:func:`load_in_background`),
once they pay: importing numba and loading the paths from its cache takes about 0.5 s of CPU
(compiling them with a cold cache 10 s; ``scripts/setup.sh`` fills the cache), and a compiled
path saves about 15 us of a message. So the loader starts once the process's messages have
taken the Python path :data:`COMPILE_AFTER` times (about what the load costs, as a ski rental:
at most twice the best cost whatever the run's length), or before the nodes spin with
``FORMATION_CONTROL_COMPILE_AFTER=0``. Until a path is loaded its messages take the Python path,
which gives the same bits (``test/ros/test_hot_path.py``). A node starts as fast as without
compiled paths.
"""
from __future__ import annotations

import os
import queue
import sys
import threading
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from formation_control.core._jit import drop_stale_cache, register_jitables

#: Every module the hot paths inline (numba's cache is keyed on the defining file alone).
HOT_PATH_SOURCES = ('hot_path/follower_path.py', 'hot_path/robot_path.py',
                    'hot_path/received_pose.py', 'hot_path/checker_path.py',
                    'hot_path/outcome.py', 'wire/cdr.py',
                    'control/controller.py', 'control/kinematics.py', 'control/slots.py',
                    'control/leader_predictor.py', 'inputs/stamps.py', 'inputs/received.py',
                    'inputs/frames.py', 'floating.py', '_jit.py')


_COMPILED: Dict[str, Callable[..., Any]] = {}


def compiled(function: Callable[..., Any]) -> Callable[..., Any]:
    """``function`` compiled by numba (cached on disk; compiled, or loaded from the cache, on
    the first call in a process). It keeps the GIL (no ``nogil``): a path runs for a few
    microseconds, and handing the GIL to another thread of the process for it made the
    executor's thread wait to have it back. One process per node, lockstep, 20 s of Example 2,
    three runs each: a real-time factor of 1.82-1.83 releasing it, 2.03-2.88 keeping it."""
    key = f'{function.__module__}.{function.__qualname__}'
    if key not in _COMPILED:
        from numba import njit
        if not _COMPILED:               # once a process: the sources are the same for all
            for module in ('follower_path', 'robot_path', 'received_pose', 'checker_path'):
                drop_stale_cache(__file__, f'{module}.', HOT_PATH_SOURCES)
        register_jitables()
        _COMPILED[key] = njit(cache=True)(function)
    return _COMPILED[key]


#: (function, warm-up arguments, ready, failed) waiting for the loader thread
_Request = Tuple[Callable[..., Any], Sequence[Any], Callable[[Any], None], Callable[[str], None]]
_WAITING: 'queue.Queue[_Request]' = queue.Queue()
_LOADER: List[threading.Thread] = []
#: set by :func:`start_loading`: the loader starts then
_START = threading.Event()
#: messages on the Python path after which a process loads its compiled paths (default)
COMPILE_AFTER = 30_000
_TAKEN = [0]


def compile_after() -> int:
    """:data:`COMPILE_AFTER`, or the environment's ``FORMATION_CONTROL_COMPILE_AFTER`` (an
    integer >= 0; anything else is refused with one line, and the default holds)."""
    text = os.environ.get('FORMATION_CONTROL_COMPILE_AFTER', '')
    if not text:
        return COMPILE_AFTER
    if text.isdigit() and len(text) <= 12:
        return int(text)
    print(f'FORMATION_CONTROL_COMPILE_AFTER={text[:40]!r}: not an integer >= 0; '
          f'{COMPILE_AFTER} holds', file=sys.stderr)
    return COMPILE_AFTER


_AFTER = [compile_after()]


def start_loading() -> None:
    """Load the compiled paths now (the loader thread starts on the first request)."""
    _START.set()


def python_path_taken() -> None:
    """A message took the Python path because its compiled path is not loaded: after
    :func:`compile_after` of them the process loads its paths."""
    _TAKEN[0] += 1
    if _TAKEN[0] >= _AFTER[0]:
        _START.set()


def _load_forever() -> None:
    _START.wait()
    while True:
        function, warm_up, ready, failed = _WAITING.get()
        try:
            path = compiled(function)
            path(*warm_up)          # the types of every real call: compiled or loaded now
        except Exception as exc:  # noqa: BLE001 - numba's errors are many: one line, no path
            failed(f'{function.__name__}: {type(exc).__name__}: {exc}'.splitlines()[0])
        else:
            ready(path)
        finally:
            _WAITING.task_done()


def load_in_background(function: Callable[..., Any], warm_up: Sequence[Any],
                       ready: Callable[[Any], None], failed: Callable[[str], None]) -> None:
    """Compile ``function`` (or load it from numba's cache) and call it once with ``warm_up``
    in the process's loader thread (a daemon: it never holds up an exit; it starts with
    :func:`start_loading` or :func:`python_path_taken`), then
    ``ready(compiled function)``; ``failed(one line)`` when numba cannot. The warm-up
    arguments must have the types of the real calls (a message is a read-only array), or the
    first real call compiles again."""
    _WAITING.put((function, warm_up, ready, failed))
    if not _LOADER:
        thread = threading.Thread(target=_load_forever, name='hot-path-loader', daemon=True)
        _LOADER.append(thread)
        thread.start()


def compile_all() -> None:
    """Compile every hot path for the types of the nodes' calls into numba's cache (what
    ``scripts/setup.sh`` does once, so that no node compiles)."""
    from formation_control.core.hot_path.checker_path import judged_command_warm_up
    from formation_control.core.hot_path.follower_path import (checked_pose_warm_up,
                                                               lockstep_command_warm_up,
                                                               realtime_odometry_warm_up)
    from formation_control.core.hot_path.received_pose import received_pose_warm_up
    from formation_control.core.hot_path.robot_path import (stamped_command_warm_up,
                                                            step_and_encode_warm_up)
    for function, warm_up in (checked_pose_warm_up(), realtime_odometry_warm_up(),
                              lockstep_command_warm_up(),
                              stamped_command_warm_up(), step_and_encode_warm_up(),
                              received_pose_warm_up(), judged_command_warm_up()):
        compiled(function)(*warm_up)


def wait_loaded(timeout: Optional[float] = None) -> bool:
    """Block until every path asked for so far is loaded (tests, benchmarks); True when it
    was within ``timeout`` [s]."""
    start_loading()
    done = threading.Event()

    def wait() -> None:
        _WAITING.join()
        done.set()
    threading.Thread(target=wait, daemon=True).start()
    return done.wait(timeout)
