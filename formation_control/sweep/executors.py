"""Where the scenarios of a sweep run: this process, a local process pool, or an existing Dask
distributed cluster. Each gets the same tasks (ranges of sample indices, see
:func:`formation_control.sweep.evaluate.evaluate_samples`) and the rows come back in index
order, so the table is the same bytes whichever ran it.
"""
from __future__ import annotations

import math
import multiprocessing
import os
import socket
import struct
import sys
import time
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple

from formation_control.sweep.evaluate import SweepRow, SweepSpec, evaluate_samples

Task = Tuple[int, int]

#: Scenarios per task at most (a task is one simulator batch of its valid samples).
MAX_TASK = 16
#: Seconds between two progress lines.
PROGRESS_EVERY = 10.0
#: Seconds to wait for a Dask scheduler to answer, and for its first worker.
SCHEDULER_TIMEOUT = 10.0


class SweepRunError(RuntimeError):
    """The sweep could not run where it was asked to (the message says why, in one line);
    ``code`` is the exit code: 2 when nothing ran (a scheduler that does not answer), else 1."""

    def __init__(self, message: str, code: int = 1) -> None:
        super().__init__(message)
        self.code = code


def tasks_of(count: int, workers: int) -> List[Task]:
    """Index ranges [first, stop) covering 0 .. count - 1: at least four per worker (so that
    the load balances), at most :data:`MAX_TASK` samples each."""
    size = max(1, min(MAX_TASK, math.ceil(count / max(1, 4 * workers))))
    return [(a, min(count, a + size)) for a in range(0, count, size)]


@dataclass
class Progress:
    """Prints ``sweep: 1200 / 10000 scenarios, 95.3 scenarios/s, ETA 92 s`` at most every
    :data:`PROGRESS_EVERY` seconds of wall time (``say`` receives the line)."""

    total: int
    say: Callable[[str], None]
    every: float = PROGRESS_EVERY
    done: int = 0
    started: float = 0.0
    last: float = 0.0

    def __post_init__(self) -> None:
        self.started = self.last = time.monotonic()

    def add(self, count: int) -> None:
        """``count`` more scenarios finished."""
        self.done += count
        now = time.monotonic()
        if now - self.last >= self.every and self.done < self.total:
            self.last = now
            rate = self.done / max(now - self.started, 1e-9)
            eta = (self.total - self.done) / rate if rate > 0 else math.inf
            self.say(f'sweep: {self.done} / {self.total} scenarios, {rate:.1f} scenarios/s, '
                     f'ETA {eta:.0f} s')


def _collect(results: Iterable[List[SweepRow]], progress: Progress) -> List[SweepRow]:
    rows: Dict[int, SweepRow] = {}
    for chunk in results:
        for row in chunk:
            rows[row.sample] = row
        progress.add(len(chunk))
    return [rows[i] for i in sorted(rows)]


def run_here(spec: SweepSpec, tasks: Sequence[Task], progress: Progress) -> List[SweepRow]:
    """Every task in this process, one after the other (one core)."""
    return _collect((evaluate_samples(spec, a, b) for a, b in tasks), progress)


def run_pool(spec: SweepSpec, tasks: Sequence[Task], workers: int,
             progress: Progress) -> List[SweepRow]:
    """The tasks on a pool of ``workers`` fresh processes (spawned: numba's threads do not
    survive a fork)."""
    context = multiprocessing.get_context('spawn')
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures: List[Future[List[SweepRow]]] = [pool.submit(evaluate_samples, spec, a, b)
                                                 for a, b in tasks]
        try:
            return _collect((f.result() for f in as_completed(futures)), progress)
        except BrokenProcessPool as exc:
            raise SweepRunError(f'a worker process died ({exc})') from exc
        finally:
            for f in futures:
                f.cancel()


def run_dask(spec: SweepSpec, tasks: Sequence[Task], address: str,
             progress: Progress, timeout: Optional[float] = None) -> List[SweepRow]:
    """The tasks on the Dask distributed cluster whose scheduler is at ``address``
    (``tcp://HOST:PORT``); its workers must be able to import ``formation_control``."""
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError as exc:       # pragma: no cover - pinned in requirements.txt
        raise SweepRunError(f'--scheduler needs the distributed package ({exc})') from exc
    timeout = SCHEDULER_TIMEOUT if timeout is None else timeout
    why = dask_handshake_problem(address, timeout)
    if why is not None:
        raise SweepRunError(f'cannot reach the Dask scheduler at {address}: {why}', code=2)
    try:
        sys.unraisablehook = _quiet_failed_client
        client = Client(address, timeout=f'{timeout}s', set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepRunError(f'cannot reach the Dask scheduler at {address}: '
                            f'{" ".join(str(exc).split()) or type(exc).__name__}',
                            code=2) from exc
    try:
        if not client.scheduler_info().get('workers'):
            client.wait_for_workers(1, timeout=timeout)
        futures = [client.submit(evaluate_samples, spec, a, b, pure=False) for a, b in tasks]
        return _collect((f.result() for f in dask_completed(futures, loop=client.loop)),
                        progress)
    except (OSError, TimeoutError) as exc:
        raise SweepRunError(f'the Dask cluster at {address} failed: '
                            f'{" ".join(str(exc).split()) or type(exc).__name__}') from exc
    except ModuleNotFoundError as exc:
        raise SweepRunError(f'a Dask worker cannot import {exc.name}: start the workers in '
                            'the environment formation_control is installed in') from exc
    finally:
        client.close()


#: Most frames a Dask message has in its first (handshake) write.
MAX_HANDSHAKE_FRAMES = 64


def _quiet_failed_client(unraisable: Any) -> None:
    """A Client that failed to connect raises again from its ``__del__`` at exit, after the
    one line that said why: that second report is dropped; any other is printed as usual."""
    if 'Client' in repr(getattr(unraisable, 'object', '')):
        return
    sys.__unraisablehook__(unraisable)


def dask_handshake_problem(address: str, timeout: float) -> Optional[str]:
    """Why ``address`` (``tcp://HOST:PORT``) is no Dask scheduler within ``timeout`` [s], or
    None. A Dask TCP server writes its handshake first, as a frame count (8 bytes, little
    endian) and the frames: a listener that says nothing, or something else, is refused here
    before distributed's Client, which waited 45 s and more on one and left a traceback
    behind. Other schemes are refused: sweep takes no TLS or websocket settings."""
    scheme, _, rest = address.partition('://')
    if scheme != 'tcp' or not rest:
        return (f'{address!r} is not tcp://HOST:PORT' if scheme == address or not rest else
                f'the scheme {scheme}:// is not taken: give tcp://HOST:PORT (tls:// and ws:// '
                'need security settings that sweep does not take)')
    host, _, port_text = rest.rpartition(':')
    host = host.strip('[]')
    try:
        port = int(port_text)
        if not 0 < port < 65536:
            raise ValueError(port_text)
    except ValueError:
        return f'{port_text!r} is not a port'
    deadline = time.monotonic() + timeout
    try:
        with socket.create_connection((host or '127.0.0.1', port), timeout=timeout) as conn:
            head = b''
            while len(head) < 8:
                conn.settimeout(max(0.01, deadline - time.monotonic()))
                chunk = conn.recv(8 - len(head))
                if not chunk:
                    return 'it closed the connection without a Dask handshake'
                head += chunk
    except socket.timeout:
        return f'no Dask handshake within {timeout:g} s (is it a Dask scheduler?)'
    except OSError as exc:
        return exc.strerror or str(exc)
    frames = struct.unpack('<Q', head)[0]
    if not 1 <= frames <= MAX_HANDSHAKE_FRAMES:
        return 'it answered, but not as a Dask scheduler does'
    return None


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:       # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def run(spec: SweepSpec, count: int, workers: Optional[int], scheduler: Optional[str],
        say: Callable[[str], None]) -> Tuple[List[SweepRow], Dict[str, Any]]:
    """Run ``count`` scenarios; returns the rows and how they ran (where, tasks, seconds).
    Raises :class:`SweepRunError` when it cannot run there or a task fails."""
    try:
        return _run(spec, count, workers, scheduler, say)
    except SweepRunError:
        raise
    except Exception as exc:        # a task's own failure, raised again here by its runner
        raise SweepRunError(f'a worker failed: {type(exc).__name__}: '
                            f'{" ".join(str(exc).split())}') from exc


def _run(spec: SweepSpec, count: int, workers: Optional[int], scheduler: Optional[str],
         say: Callable[[str], None]) -> Tuple[List[SweepRow], Dict[str, Any]]:
    progress = Progress(count, say)
    if scheduler is not None:
        tasks = tasks_of(count, 8)
        rows = run_dask(spec, tasks, scheduler, progress)
        where = f'Dask cluster at {scheduler}'
    else:
        n = default_workers() if workers is None else workers
        tasks = tasks_of(count, n)
        if n == 1 or len(tasks) == 1:
            rows = run_here(spec, tasks, progress)
            where = 'this process'
        else:
            rows = run_pool(spec, tasks, n, progress)
            where = f'{n} worker processes'
    return rows, {'where': where, 'tasks': len(tasks),
                  'seconds': time.monotonic() - progress.started}
