"""Shared CLI plumbing: loading a config with a one-line error and exit code 2."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import NoReturn

from formation_control.core.config import load_scenario
from formation_control.core.errors import ParameterError
from formation_control.core.params import Scenario

EXIT_BAD_INPUT = 2


def fail(prog: str, message: str, code: int = EXIT_BAD_INPUT) -> NoReturn:
    """Print ``prog: message`` on one line on stderr and exit with ``code``."""
    print(f'{prog}: {" ".join(message.split())}', file=sys.stderr)
    raise SystemExit(code)


def load_or_exit(prog: str, path: str) -> Scenario:
    """The validated scenario of ``path``, or a one-line error and exit code 2."""
    if not Path(path).is_file():
        fail(prog, f'config {path!r} not found')
    try:
        return load_scenario(path)
    except ParameterError as exc:
        fail(prog, f'invalid config {path}: {exc}')


class ProgressBar:
    """A one-line progress bar on stderr, shown only on a terminal."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.enabled = sys.stderr.isatty()

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        width = 40
        filled = int(width * done / max(total, 1))
        sys.stderr.write(f'\r{self.label} [{"#" * filled}{"." * (width - filled)}] '
                         f'{100.0 * done / max(total, 1):5.1f}%')
        if done >= total:
            sys.stderr.write('\n')
        sys.stderr.flush()
