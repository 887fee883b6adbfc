"""A ROS domain of the run's own, held while the run lives (how ``run_formation.sh`` and
``netns_formation.sh`` keep two runs on one machine apart).

With ``ROS_DOMAIN_ID`` unset the lease takes the first domain (215..232, then 1..214) that no
other formation_control run holds (a lock in the lock directory) and on which no node at all
answers; with ``ROS_DOMAIN_ID`` set it uses that one, but refuses (exit 2, one line) when another
run holds it or a formation's nodes are on it.

``python -m formation_control.runs lease PROG PID`` prints ``domain=N`` once it holds domain N
and keeps the lock until process PID (the script) ends or the lease is stopped; on a refusal it
prints the one line on stderr and ``exit=STATUS`` on stdout, for the script to exit with.
"""
from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, IO, Iterable, Optional, Tuple

#: Where the locks are (one file per domain).
LOCK_DIR = Path(os.environ.get('FC_LOCK_DIR', '/tmp/formation_control-domains'))
#: How long a given domain is listened to for a formation on it [s] (discovery on one host
#: takes well under a second; a formation found ends the wait at once).
GIVEN_DOMAIN_PROBE = 2.0
#: The domains tried, in order, when none is given.
CANDIDATES = tuple(range(215, 233)) + tuple(range(1, 215))


class LeaseError(Exception):
    """The run cannot have a domain: ``str`` is the one line, ``status`` the exit status."""

    def __init__(self, line: str, status: int) -> None:
        super().__init__(line)
        self.status = status


#: probe(domain, any_node) -> (exit status of domain_probe, what it found)
Probe = Callable[[int, bool], Tuple[int, str]]


def probe(domain: int, any_node: bool) -> Tuple[int, str]:
    """Who is on ``domain`` (``domain_probe``, in its own process): its status (0 nobody, 3
    somebody) and what it printed."""
    command = [sys.executable, '-m', 'formation_control.cli.domain_probe', str(domain)]
    command += ['--any'] if any_node else ['--seconds', str(GIVEN_DOMAIN_PROBE)]
    done = subprocess.run(command, capture_output=True, text=True)
    return done.returncode, done.stdout.strip()


def lock_domain(lock_dir: Path, domain: int) -> Optional[IO[str]]:
    """The lock file of ``domain``, locked; None when another run holds it."""
    handle = open(lock_dir / f'{domain}.lock', 'w')
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        return None
    return handle


def acquire(prog: str, given: Optional[str], lock_dir: Path = LOCK_DIR,
            probe: Probe = probe,
            candidates: Iterable[int] = CANDIDATES) -> Tuple[int, IO[str]]:
    """The domain and its held lock (see the module); :class:`LeaseError` when refused."""
    lock_dir.mkdir(parents=True, exist_ok=True)
    try:
        lock_dir.chmod(0o1777)
    except OSError:
        pass                                # another user's directory: it is writable already
    if given is not None:
        if not given.isdigit() or int(given) > 232:
            raise LeaseError(f"{prog}: ROS_DOMAIN_ID '{given}': must be a number in 0..232", 2)
        domain = int(given)
        held = lock_domain(lock_dir, domain)
        if held is None:
            raise LeaseError(f'{prog}: another formation_control run is using ROS_DOMAIN_ID='
                             f'{domain}; unset ROS_DOMAIN_ID to take a free domain', 2)
        status, found = probe(domain, False)
        if status == 3:
            raise LeaseError(f'{prog}: another formation is running on ROS_DOMAIN_ID={domain} '
                             f'({found}); unset ROS_DOMAIN_ID to take a free domain', 2)
        if status != 0:
            raise LeaseError(f'{prog}: cannot look at ROS_DOMAIN_ID={domain}', 1)
        return domain, held
    for domain in candidates:
        held = lock_domain(lock_dir, domain)
        if held is None:
            continue
        if probe(domain, True)[0] == 0:
            return domain, held
        held.close()
    raise LeaseError(f'{prog}: no free ROS domain (every one of 1..232 is in use)', 1)


def hold_while(pid: int, period: float = 0.1) -> None:
    """Return once process ``pid`` has ended (or on SIGTERM / SIGINT)."""
    stop = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.append(1))
    while not stop:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        except PermissionError:
            pass                            # alive, another user's: still the script
        time.sleep(period)


def main(prog: str, pid: str) -> int:
    """The lease command (see the module)."""
    try:
        domain, held = acquire(prog, os.environ.get('ROS_DOMAIN_ID') or None)
    except LeaseError as exc:
        print(exc, file=sys.stderr)
        print(f'exit={exc.status}', flush=True)
        return exc.status
    print(f'domain={domain}', flush=True)
    sys.stdout.close()
    hold_while(int(pid))
    held.close()
    return 0
