"""Make a scalar core function callable from numba-compiled kernels, unchanged for Python callers.

:func:`jitable` leaves the function a plain Python function (the ROS nodes call it as such) and
notes it; :func:`register_jitables`, called by the modules that compile kernels
(:mod:`formation_control.core.simulation.simulator`, the compiled barrier filter) before they
compile, registers the noted functions with numba (``register_jitable``), so that a kernel
inlines them: one source for both. A node that compiles nothing never imports numba (a fifth
of a second of start-up per process).
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Callable, List, Sequence, Tuple, TypeVar

F = TypeVar('F', bound=Callable[..., object])

_PENDING: List[Callable[..., object]] = []
#: (Python function, what numba compiles in its place) of :func:`compiled_as`
_OVERLOADS: List[Tuple[Callable[..., object], Callable[..., object]]] = []
_REGISTERED: List[bool] = []            # [True] once numba has been given the functions


def jitable(func: F) -> F:
    """Return ``func`` itself, noted for use inside numba kernels."""
    if _REGISTERED:
        from numba.extending import register_jitable
        register_jitable(func)
    else:
        _PENDING.append(func)
    return func


def compiled_as(compiled: Callable[..., object]) -> Callable[[F], F]:
    """Return the function itself for Python callers; inside numba kernels ``compiled`` (a
    numba-compilable function of the same arguments) runs in its place. For a primitive whose
    numba version differs from CPython's in the last bit (``math.hypot``): ``compiled`` computes
    what CPython computes, so that a compiled path gives the same bits as the Python one."""
    def mark(func: F) -> F:
        if _REGISTERED:
            _overload(func, compiled)
        else:
            _OVERLOADS.append((func, compiled))
        return func
    return mark


def _overload(func: Callable[..., object], compiled: Callable[..., object]) -> None:
    from numba.extending import overload, register_jitable
    register_jitable(compiled)

    def typing(*args: object) -> Callable[..., object]:
        return compiled
    typing.__wrapped__ = compiled       # type: ignore[attr-defined]  # its signature, for numba
    overload(func)(typing)


def register_jitables() -> None:
    """Register every :func:`jitable` function (and every :func:`compiled_as` one) with numba
    (imported here): before compiling a kernel that calls them."""
    from numba.extending import register_jitable
    while _OVERLOADS:
        _overload(*_OVERLOADS.pop(0))
    while _PENDING:
        register_jitable(_PENDING.pop(0))
    _REGISTERED[:] = [True]


def numba_cache_subdir(module_file: str) -> str:
    """The directory, inside ``NUMBA_CACHE_DIR``, in which numba caches the functions defined
    in the files of ``module_file``'s directory: that directory's name and the SHA1 of its
    absolute path (numba's ``_CacheLocator.get_suitable_cache_subpath``)."""
    source_dir = os.path.dirname(os.path.abspath(module_file))
    return f'{os.path.basename(source_dir)}_{hashlib.sha1(source_dir.encode()).hexdigest()}'


#: The ``core`` package: what the kernels' sources are named relative to.
CORE_DIR = Path(__file__).resolve().parent


def drop_stale_cache(module_file: str, cached: str, sources: Sequence[str]) -> None:
    """numba keys its on-disk cache of a compiled function on the file that defines it alone,
    but the function inlines the scalar functions of other modules: drop the cache files named
    ``cached``* (e.g. ``simulator.``: every compiled function of that module) when any of
    ``sources`` (paths relative to the ``core`` package, e.g. ``control/controller.py``)
    changed, or a stale compiled function would run. A source that does not exist is an error:
    the check must not pass unnoticed.

    In ``NUMBA_CACHE_DIR`` the stamp and the files dropped are those of numba's directory for
    ``module_file``'s directory alone (:func:`numba_cache_subdir`): two checkouts that share a
    cache directory keep their own caches, where each used to drop the other's on every start
    (every process then compiled its paths again: 3 to 7 s of CPU each)."""
    here = Path(module_file).resolve().parent
    core = CORE_DIR
    digest = hashlib.sha256()
    for name in sources:
        digest.update((core / name).read_bytes())
    roots = [here / '__pycache__']
    import numba
    cache_dir = str(getattr(numba.config, 'CACHE_DIR', '') or '')
    if cache_dir:
        roots.append(Path(cache_dir) / numba_cache_subdir(module_file))
    for root in roots:
        stamp = root / f'formation_control_{cached}.sha256'
        try:
            if stamp.is_file() and stamp.read_text() == digest.hexdigest():
                continue
            for stale in root.rglob(f'{cached}*'):
                stale.unlink(missing_ok=True)
            root.mkdir(parents=True, exist_ok=True)
            stamp.write_text(digest.hexdigest())
        except OSError:
            pass                    # a read-only cache: numba itself will not write it either
