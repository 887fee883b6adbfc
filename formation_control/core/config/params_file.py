"""ROS 2 params files in and out: a file (or its text) read as rcl reads it into flat dotted
parameters, bounded before parsing (size, nesting, aliases), every key known and every value one
a ROS parameter can hold; and flat parameters written back as a document rcl reads the same.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Dict, Mapping, Union


from formation_control.core.config import strict_yaml
from formation_control.core.config.errors import ParameterError
from formation_control.core.config.scenario_keys import (SCHEMA_BY_NAME, known_option,
                                                         unknown_key_error)


#: Deepest nesting of sections a params file may have (the schema's is 2).
MAX_DEPTH = 16


def flatten(tree: Mapping[str, Any], prefix: str = '', depth: int = 0) -> Dict[str, Any]:
    """Nested dicts -> dotted names, as ROS 2 reads a params file."""
    if depth > MAX_DEPTH:
        raise ParameterError('CONFIG', prefix.rstrip('.'), f'nested deeper than {MAX_DEPTH} '
                             'sections')
    out: Dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        inner = flatten(value, name + '.', depth + 1) if isinstance(value, Mapping) else {
            name: value}
        for key, item in inner.items():
            if key in out:
                raise ParameterError(key, item, 'is given twice (as a dotted name and in its '
                                     'section): give it once')
            out[key] = item
    return out


#: Largest params file read [bytes]: a config is a few kB; a bigger file is refused before
#: YAML parsing (a 50 MB list took minutes and gigabytes to refuse).
MAX_CONFIG_BYTES = 1 << 20


def read_params_file(path: Union[str, Path]) -> Dict[str, Any]:
    """Flat parameters of a ROS 2 params file: the ``/**`` entry's ``ros__parameters``.

    Raises :class:`ParameterError` for a missing or unreadable file, one that is not a params
    file, a node-specific section (``/robot1/robot_sim:``: only ``/**`` is read, by every node
    and by the offline tools alike, so that they can never disagree), a key that no node and no
    scenario section knows (with the nearest known name), or a value no ROS parameter can hold
    (a list of lists, a list mixing strings and numbers).
    """
    path = Path(path)
    try:
        if path.exists() and not path.is_file():
            raise ParameterError('CONFIG', str(path), 'is not a regular file')
        if path.stat().st_size > MAX_CONFIG_BYTES:
            raise ParameterError('CONFIG', str(path), f'is larger than {MAX_CONFIG_BYTES >> 10}'
                                 ' KiB: not a params file')
        text = path.read_text()
    except FileNotFoundError as exc:
        raise ParameterError('CONFIG', str(path), 'not found') from exc
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, 'strerror', None) or str(exc)
        raise ParameterError('CONFIG', str(path), f'cannot be read ({reason})') from exc
    return read_params_text(text, str(path))


def read_params_text(text: str, source: str, allow_null: bool = False) -> Dict[str, Any]:
    """Flat parameters of a params file's text (``source`` names it in errors); the rules of
    :func:`read_params_file`. A key with no value (``key:``, ``~``, ``null``) is refused, as an
    empty ``-p NAME:=`` is: leave the key out for its default. ``allow_null`` takes it as left
    out (the configs older recorders stored with a bag)."""
    path = source
    if len(text) > MAX_CONFIG_BYTES:
        raise ParameterError('CONFIG', str(path), f'is larger than {MAX_CONFIG_BYTES >> 10} KiB:'
                             ' not a params file')
    try:
        document = strict_yaml.load(text)
    except strict_yaml.YamlRefused as exc:
        raise ParameterError('CONFIG', str(path), f'is refused: {exc}') from None
    if not isinstance(document, Mapping) or not document:
        raise ParameterError('CONFIG', str(path), 'must be a ROS 2 params file '
                             '(/**: ros__parameters: ...)')
    flat: Dict[str, Any] = {}
    for node_name, entry in document.items():
        if not isinstance(entry, Mapping) or 'ros__parameters' not in entry:
            raise ParameterError('CONFIG', str(path),
                                 f'entry {node_name!r} has no ros__parameters mapping')
        if node_name != '/**':
            raise ParameterError('CONFIG', str(path),
                                 f'has a node-specific section {node_name!r}: only /** is '
                                 'read (by every node and the offline tools alike); give '
                                 'node options with -p NAME:=VALUE')
        params = entry['ros__parameters']
        if not isinstance(params, Mapping):
            raise ParameterError('CONFIG', str(path), 'ros__parameters must be a mapping')
        flat.update(flatten(params))
    for name, value in list(flat.items()):
        if not isinstance(name, str) or not known_option(name):
            raise unknown_key_error(str(name), value)
        if value is None:
            if not allow_null:
                raise ParameterError(name, value, 'has no value: give one, or leave the key '
                                     'out for its default')
            del flat[name]
            continue
        value = flat[name] = as_rcl_reads(value)
        check_ros_value(name, value)
    return flat


#: A float as rcl's params-file parser reads one (strtod) but PyYAML's YAML 1.1 does not:
#: ``1e-5``, ``9.0e6`` (no dot or no exponent sign).
_FLOAT_TEXT = re.compile(r'^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)[eE][-+]?[0-9]+$')


def as_rcl_reads(value: Any) -> Any:
    """``value`` with the number strings rcl reads as doubles turned into floats."""
    if isinstance(value, str) and _FLOAT_TEXT.match(value.strip()):
        return float(value)
    if isinstance(value, list):
        return [as_rcl_reads(v) for v in value]
    return value


def check_ros_value(name: str, value: Any) -> None:
    """``value`` is one a ROS parameter can hold: a scalar, or a non-empty flat list of scalars
    of one kind (integers and floats mix: they are read as floats)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return
    if not isinstance(value, (list, tuple)) or not value:
        raise ParameterError(name, value, 'must be a number, a string, a bool or a non-empty '
                             'flat list of them')
    kinds = set()
    for item in value:
        if isinstance(item, bool):
            kinds.add('bools')
        elif isinstance(item, (int, float)):
            kinds.add('numbers')
        elif isinstance(item, str):
            kinds.add('strings')
        else:
            raise ParameterError(name, list(value), 'must be a flat list (no nested lists or '
                                 'maps)')
    if len(kinds) > 1:
        raise ParameterError(name, list(value), 'must not mix ' + ' and '.join(sorted(kinds)))


def ros_params_document(flat: Mapping[str, Any]) -> Dict[str, Any]:
    """A params-file document (``/**: ros__parameters:``) of flat parameters that rcl's own
    parser reads exactly as :func:`read_params_file` does: the numbers of a double-array
    parameter, or of a list mixing integers and floats, all written as floats (rcl refuses
    ``[0, 0.5]`` outright), a double parameter given as an integer as a float."""
    tree: Dict[str, Any] = {}
    for name, value in flat.items():
        if value is None:
            continue                                # not given: the default
        spec = SCHEMA_BY_NAME.get(name)
        numeric_list = isinstance(value, (list, tuple)) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        if numeric_list and ((spec is not None and spec.kind == 'double_array')
                             or any(isinstance(v, float) for v in value)):
            value = [float(v) for v in value]
        elif (spec is not None and spec.kind == 'double' and isinstance(value, int)
              and not isinstance(value, bool)):
            value = float(value)
        node = tree
        parts = name.split('.')
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = list(value) if isinstance(value, tuple) else value
    return {'/**': {'ros__parameters': tree}}
