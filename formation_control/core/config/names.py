"""Follower names: the ROS 2 name rules a follower name (= its namespace) must follow."""
from __future__ import annotations

import re
from typing import Any

from formation_control.core.config.errors import ParameterError

#: A follower name: one ROS 2 name token (ASCII letters, digits and underscores, not starting
#: with a digit, no ``__``, which ROS reserves for its own arguments), at most 64 characters.
FOLLOWER_NAME = re.compile(r'^(?!.*__)[A-Za-z_][A-Za-z0-9_]{0,63}$')
#: Names that the formation's own topics (/formation/..., /diagnostics, /clock, /tf) and the
#: checker's ``leader`` already take.
RESERVED_NAMES = frozenset(('formation', 'leader', 'diagnostics', 'clock', 'tf', 'tf_static',
                            'rosout', 'parameter_events'))


def check_follower_name(name: Any) -> str:
    """``name`` if it is a valid follower name (see :data:`FOLLOWER_NAME`), else
    :class:`ParameterError`."""
    if not isinstance(name, str) or not FOLLOWER_NAME.match(name):
        raise ParameterError('formation.followers', name, 'each name must be one ROS name '
                             'token: ASCII letters, digits and _, not starting with a digit, '
                             'no "__", at most 64 characters')
    if name in RESERVED_NAMES:
        raise ParameterError('formation.followers', name, 'is taken by the formation\'s own '
                             f'topics ({", ".join(sorted(RESERVED_NAMES))})')
    return name
