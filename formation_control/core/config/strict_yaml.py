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


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader that refuses aliases, duplicate keys and deep nesting."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.events.AliasEvent):
            event = self.peek_event()  # type: ignore[no-untyped-call]
            raise YamlRefused(f'line {event.start_mark.line + 1}: an alias (*{event.anchor}): '
                              'anchors and aliases are not accepted')
        depth = getattr(self, '_depth', 0)
        if depth > MAX_NESTING:
            event = self.peek_event()  # type: ignore[no-untyped-call]
            raise YamlRefused(f'line {event.start_mark.line + 1}: nested deeper than '
                              f'{MAX_NESTING} levels')
        self._depth = depth + 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth = depth

    def construct_mapping(self, node: MappingNode,
                          deep: bool = False) -> Dict[Hashable, Any]:
        if isinstance(node, MappingNode):
            seen: Dict[Any, int] = {}
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:          # an unhashable key: the base class says so
                    break
                line = key_node.start_mark.line + 1
                if first is not None:
                    raise YamlRefused(f'key {key!r} is given twice in one mapping, on line '
                                      f'{first} and on line {line}')
                seen[key] = line
        return super().construct_mapping(node, deep=deep)


def load(text: str) -> Any:
    """The document of ``text``, or :class:`YamlRefused` saying what and where."""
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 (a SafeLoader)
    except YamlRefused:
        raise
    except RecursionError:
        raise YamlRefused(f'nested deeper than {MAX_NESTING} levels') from None
    except yaml.YAMLError as exc:
        raise YamlRefused(f'not valid YAML ({" ".join(str(exc).split())})') from exc
