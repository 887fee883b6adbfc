"""YAML read strictly: no aliases (a kilobyte of "billion laughs" expands to gigabytes), no
key given twice in one mapping (YAML would keep the last one silently), a bounded nesting.

Every YAML the package reads from a user goes through :func:`load`: params files, ``-p``
values, a bag's recorded config and its ``metadata.yaml``. Pure: PyYAML only.
"""
from __future__ import annotations

from typing import Any, Dict, Hashable

import yaml
from yaml.nodes import MappingNode

#: Deepest nesting of collections a document may have.
MAX_NESTING = 64


class YamlRefused(ValueError):
    """A document that :func:`load` refuses: an alias, a duplicate key, nesting too deep, or
    not YAML at all; the message names the place (line numbers from 1)."""


def _unique_keys(loader: Any, node: MappingNode, deep: bool) -> Dict[Hashable, Any]:
    """The safe constructor's mapping of ``node``, refusing a key given twice (both lines
    named)."""
    seen: Dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            first = seen.get(key)
        except TypeError:              # an unhashable key: the base class says so
            break
        line = key_node.start_mark.line + 1
        if first is not None:
            raise YamlRefused(f'key {key!r} is given twice in one mapping, on line {first} '
                              f'and on line {line}')
        seen[key] = line
    result: Dict[Hashable, Any] = yaml.constructor.SafeConstructor.construct_mapping(
        loader, node, deep=deep)
    return result


def _check_graph(root: Any) -> None:
    """The composed node graph of a document: an alias is a node reached twice,
    refused; and so is nesting deeper than MAX_NESTING."""
    seen = set()
    stack = [(root, 0)]
    while stack:
        node, depth = stack.pop()
        if id(node) in seen:
            raise YamlRefused(f'line {node.start_mark.line + 1}: an alias: anchors and aliases '
                              'are not accepted')
        seen.add(id(node))
        if depth > MAX_NESTING:
            raise YamlRefused(f'line {node.start_mark.line + 1}: nested deeper than '
                              f'{MAX_NESTING} levels')
        if isinstance(node, yaml.SequenceNode):
            stack.extend((child, depth + 1) for child in node.value)
        elif isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                stack.extend(((key, depth + 1), (value, depth + 1)))


class _Strict:
    """The refusals, on top of a safe loader: the composed graph is checked (aliases, depth)
    before anything is constructed, and the keys of every mapping as it is constructed."""

    def get_single_data(self) -> Any:
        node = self.get_single_node()  # type: ignore[attr-defined]
        if node is None:
            return None
        _check_graph(node)
        return self.construct_document(node)  # type: ignore[attr-defined]

    def construct_mapping(self, node: MappingNode, deep: bool = False) -> Dict[Hashable, Any]:
        return _unique_keys(self, node, deep)


#: libyaml's safe loader where it is there (10x the pure one: a config of 10 000 followers),
#: else PyYAML's own; the same refusals either way.
_Loader: Any = type('_Loader', (_Strict, getattr(yaml, 'CSafeLoader', yaml.SafeLoader)), {})


def load(text: str) -> Any:
    """The document of ``text``, or :class:`YamlRefused` saying what and where."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (a safe loader)
    except YamlRefused:
        raise
    except RecursionError:
        raise YamlRefused(f'nested deeper than {MAX_NESTING} levels') from None
    except yaml.YAMLError as exc:
        raise YamlRefused(f'not valid YAML ({" ".join(str(exc).split())})') from exc
