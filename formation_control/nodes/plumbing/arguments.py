"""The ROS arguments of a node process, checked before rclpy sees them.

rcl reads ``--params-file`` and ``-p`` itself, and its failures are tracebacks (a missing file,
``center: [0, 0.5]``, which rcl refuses as a list of mixed types) or silence (a misspelled
``-p`` option is never declared, so it is ignored). Here every params file goes through the
package's one validator (:func:`formation_control.core.config.parser.read_params_file`, the same
that ``check_formation`` and ``simulate`` use) and is handed to rcl as a normalised copy it reads
the same way; every ``-p`` name must be one that some node of the package or ROS itself
declares. A failure is a :class:`ArgumentError` with one line.
"""
from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path
from typing import Any, Dict, List, Optional

import yaml

from formation_control.core.config.parser import (SCHEMA_BY_NAME, known_option, read_params_file,
                                                  ros_params_document, scenario_from_parameters,
                                                  unknown_key_error)
from formation_control.core.config.errors import ParameterError, shortened


class ArgumentError(Exception):
    """A bad ``--params-file`` or ``-p`` argument; the message is one line."""


_TMP: Optional[Path] = None


def _normalised_copy(flat: Dict[str, Any], source: str) -> str:
    """A params file rcl reads exactly as the validator did (see ``ros_params_document``)."""
    global _TMP
    if _TMP is None:
        _TMP = Path(tempfile.mkdtemp(prefix='formation_control-params-'))
        atexit.register(shutil.rmtree, str(_TMP), True)
    path = _TMP / f'{len(list(_TMP.iterdir()))}-{Path(source).name}'
    path.write_text(yaml.safe_dump(ros_params_document(flat), sort_keys=False))
    return str(path)


def checked_ros_args(argv: List[str]) -> List[str]:
    """``argv`` with every ``--params-file`` replaced by its validated, normalised copy.

    Raises :class:`ArgumentError` for a params file the validator refuses and for a ``-p`` /
    ``--param`` name no node knows (with the nearest known name).
    """
    out: List[str] = []
    in_ros = False
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == '--ros-args':
            in_ros = True
        elif arg == '--':
            in_ros = False
        elif in_ros and arg == '--params-file':
            if i + 1 >= len(argv):
                raise ArgumentError('--params-file needs a file')
            path = argv[i + 1]
            try:
                flat = read_params_file(path)
                if any(name in SCHEMA_BY_NAME for name in flat):
                    scenario_from_parameters(flat)     # the scenario rules, as every tool
            except ParameterError as exc:
                raise ArgumentError(f'--params-file {path}: {exc}') from exc
            out += [arg, _normalised_copy(flat, path)]
            i += 2
            continue
        elif in_ros and arg in ('-p', '--param'):
            if i + 1 >= len(argv) or ':=' not in argv[i + 1]:
                raise ArgumentError(f'{arg} needs NAME:=VALUE')
            name = argv[i + 1].split(':=', 1)[0]
            if not known_option(name):
                rule = unknown_key_error(name, None).rule
                raise ArgumentError(f'-p {shortened(argv[i + 1])}: {rule}')
            out += [arg, argv[i + 1]]
            i += 2
            continue
        out.append(arg)
        i += 1
    return out
