"""The memory a simulation's history may take: what the machine has free (cgroup limits
included), and the one-line refusal of a horizon that would not fit.
"""
from __future__ import annotations

import os


from formation_control.core.config.errors import ParameterError


def available_memory() -> int:
    """Memory this process may still allocate [bytes]: the machine's free memory
    (MemAvailable), or less when the process's own address-space limit (RLIMIT_AS) leaves
    less."""
    free = _free_memory()
    try:
        import resource
        limit = resource.getrlimit(resource.RLIMIT_AS)[0]
    except (ImportError, OSError, ValueError):
        return free
    if limit == resource.RLIM_INFINITY:
        return free
    try:
        with open('/proc/self/statm') as statm:
            used = int(statm.read().split()[0]) * os.sysconf('SC_PAGE_SIZE')
    except (OSError, ValueError, IndexError):
        used = 0
    return max(0, min(free, int(limit) - used))


def _free_memory() -> int:
    """Memory this machine has free for a new allocation [bytes] (MemAvailable)."""
    try:
        with open('/proc/meminfo') as info:
            for line in info:
                if line.startswith('MemAvailable:'):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return int(os.sysconf('SC_AVPHYS_PAGES') * os.sysconf('SC_PAGE_SIZE'))


def check_memory(needed: int, duration: float) -> None:
    """Refuse a simulation of ``duration`` [s] that needs more than 80 % of the free memory
    (``needed`` [bytes]), with the figure."""
    free = available_memory()
    if needed > 0.8 * free:
        raise ParameterError('duration', duration, f'the offline simulation would need '
                             f'{needed / 2**30:.3g} GiB, and this process has '
                             f'{free / 2**30:.3g} GiB left: shorten the duration or '
                             'raise the sample time')
