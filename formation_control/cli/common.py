"""Shared CLI plumbing: loading a config with a one-line error and exit code 2."""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Dict, NoReturn, Optional, Sequence


from formation_control.core.config import strict_yaml
from formation_control.core.config.parser import (SCHEMA_BY_NAME, as_rcl_reads, check_ros_value,
                                                  known_option, read_params_file,
                                                  scenario_from_parameters, unknown_key_error)
from formation_control.core.config.errors import ParameterError, shortened
from formation_control.core.config.scenario import Scenario

EXIT_BAD_INPUT = 2


def fail(prog: str, message: str, code: int = EXIT_BAD_INPUT) -> NoReturn:
    """Print ``prog: message`` on one line on stderr and exit with ``code``."""
    print(f'{prog}: {" ".join(message.split())}', file=sys.stderr)
    raise SystemExit(code)


#: Longest path and path component the kernel takes (PATH_MAX, NAME_MAX) [bytes].
PATH_MAX, NAME_MAX = 4095, 255


def path_problem(path: Path) -> Optional[str]:
    """Why ``path`` cannot be used at all (too long, a component too long, a symlink loop, a
    NUL byte), or None; never raises."""
    text = str(path)
    if '\x00' in text:
        return 'contains a NUL byte'
    if len(os.fsencode(text)) > PATH_MAX:
        return f'is longer than {PATH_MAX + 1} bytes (PATH_MAX)'
    long = [part for part in path.parts if len(os.fsencode(part)) > NAME_MAX]
    if long:
        return f'has a name longer than {NAME_MAX} bytes (NAME_MAX): {long[0][:40]}...'
    try:
        path.exists()
        path.resolve()
    except (OSError, RuntimeError) as exc:
        return str(getattr(exc, 'strerror', None) or exc)
    return None


def check_out_dir(prog: str, out: Path, files: Sequence[str] = ()) -> None:
    """An output directory that can be written: an existing directory, or one that can be made
    in the nearest existing directory above it, where none of the ``files`` it will hold is
    anything but a regular file (a directory, a FIFO); else one line and exit 2, before any
    work."""
    why = path_problem(out)
    if why is not None:
        fail(prog, f'--out {shortened(str(out))}: {why}')
    if out.exists() and not out.is_dir():
        fail(prog, f'--out {out}: exists and is not a directory')
    above = out
    while not above.exists():
        above = above.parent
    if not above.is_dir():
        fail(prog, f'--out {out}: {above} is not a directory')
    if not os.access(above, os.W_OK | os.X_OK) or str(above.resolve()).startswith(
            ('/proc', '/sys')):
        fail(prog, f'--out {out}: {above} cannot be written')
    for name in files:
        target = out / name
        if (target.exists() or target.is_symlink()) and not target.is_file():
            fail(prog, f'--out {out}: {name} exists there and is not a regular file')


def check_out_file(prog: str, out: Path) -> None:
    """An output file that can be written: a usable path, not anything but a regular file
    where it exists, in an existing directory that can be written; else one line and exit 2,
    before any work."""
    why = path_problem(out)
    if why is None and (out.exists() or out.is_symlink()) and not out.is_file():
        why = 'exists and is not a regular file'
    folder = out.parent
    if why is None and not folder.is_dir():
        why = f'{folder} is not a directory'
    if why is None and (not os.access(folder, os.W_OK | os.X_OK)
                        or str(folder.resolve()).startswith(('/proc', '/sys'))):
        why = f'{folder} cannot be written'
    if why is not None:
        fail(prog, f'--out {shortened(str(out))}: {why}')


#: Longest value a ``-p NAME:=VALUE`` may give [characters].
MAX_VALUE_CHARACTERS = 65536

OVERRIDE_HELP = ('override a scenario parameter of the config, as ros2 run takes it '
                 '(e.g. -p safety.enabled:=false); repeatable')


def parse_override(text: str) -> Dict[str, Any]:
    """``NAME:=VALUE`` (VALUE read as YAML, as ``ros2 run ... -p`` does) of a scenario
    parameter; raises :class:`ParameterError` for anything else."""
    name, sep, value = text.partition(':=')
    if not sep or not name:
        raise ParameterError('-p', text, 'must be NAME:=VALUE')
    if name not in SCHEMA_BY_NAME:
        if known_option(name):
            raise ParameterError(name, value, 'is a node option, not a scenario parameter '
                                 '(give it to the nodes: run_formation.sh -p, ros2 run ... -p)')
        raise unknown_key_error(name, value)
    if len(value) > MAX_VALUE_CHARACTERS:
        raise ParameterError(name, value, f'longer than {MAX_VALUE_CHARACTERS} characters')
    if not value.strip():
        raise ParameterError(name, value, 'has no value: give one (NAME:=VALUE); an empty '
                             'value would silently restore the default')
    try:
        parsed = as_rcl_reads(strict_yaml.load(value))
    except strict_yaml.YamlRefused as exc:
        raise ParameterError(name, value, f'is not a valid value ({exc})') from None
    if parsed is None:
        raise ParameterError(name, value, 'is null: give a value')
    check_ros_value(name, parsed)
    return {name: parsed}


def load_params_or_exit(prog: str, path: str,
                        overrides: Sequence[str] = ()) -> Dict[str, Any]:
    """The flat parameters of ``path`` with the ``-p NAME:=VALUE`` ``overrides`` applied (not
    yet validated as a scenario), or a one-line error and exit code 2."""
    why = path_problem(Path(path))
    if why is not None:
        fail(prog, f'config {shortened(path)}: {why}')
    if not Path(path).exists():
        fail(prog, f'config {path!r} not found')
    if not Path(path).is_file():
        fail(prog, f'config {path!r} is not a regular file')
    try:
        params = read_params_file(path)
    except ParameterError as exc:
        fail(prog, f'invalid config {path}: {exc}')
    for text in overrides:
        try:
            params.update(parse_override(text))
        except ParameterError as exc:
            fail(prog, f'-p {shortened(text)}: {exc.rule}')
    return params


def load_or_exit(prog: str, path: str, overrides: Sequence[str] = ()) -> Scenario:
    """The validated scenario of ``path`` with the ``-p NAME:=VALUE`` ``overrides``, or a
    one-line error and exit code 2."""
    params = load_params_or_exit(prog, path, overrides)
    try:
        return scenario_from_parameters(params)
    except ParameterError as exc:
        given = f' with {" ".join("-p " + t for t in overrides)}' if overrides else ''
        fail(prog, f'invalid config {path}{given}: {exc}')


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
