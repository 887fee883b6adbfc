"""DDS domain ids for the tests, shared out between pytest-xdist workers."""
from __future__ import annotations

import itertools
import os
from typing import Iterator


def worker_domains(first: int, last: int) -> range:
    """The DDS domain ids ``first``..``last``, or this pytest-xdist worker's share of them:
    tests side by side on two workers never meet on one domain. Domains 215..232 are the
    scripts' own (their lease takes the first free one of those)."""
    workers = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1'))
    worker = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0')[2:] or 0)
    size = (last - first + 1) // workers
    return range(first + worker * size, first + (worker + 1) * size)


def domain_cycle(first: int, last: int, start: int) -> Iterator[int]:
    """This worker's share of ``first``..``last`` (:func:`worker_domains`), round and round
    from the ``start``-th (a process id, say: two runs of the suite start apart)."""
    own = worker_domains(first, last)
    return (own[k % len(own)] for k in itertools.count(start))
