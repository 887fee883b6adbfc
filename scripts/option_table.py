#!/usr/bin/env python3
"""Write the config table and the node option table of docs/reference.md from their schemas.

    scripts/option_table.py [--check] [PAGE]

The config table between ``<!-- config keys: begin -->`` and ``<!-- config keys: end -->`` is
made by ``formation_control.core.config.scenario_keys.config_table()`` (the scenario schema the
parser validates against). The table between ``<!-- node options: begin -->`` and
``<!-- node options: end -->`` is made by
``formation_control.core.options.option_tables.markdown_table()``: every option of every node,
stated once in that module. ``--check`` only says whether the page is up to date (exit 1 if
not); ``test_config.py`` runs the same comparison.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from formation_control.core.config.scenario_keys import config_table  # noqa: E402
from formation_control.core.options.option_tables import markdown_table  # noqa: E402

BEGIN = '<!-- node options: begin -->\n'
END = '<!-- node options: end -->\n'
CONFIG_BEGIN = '<!-- config keys: begin -->\n'
CONFIG_END = '<!-- config keys: end -->'


def _between(text: str, begin: str, end: str, table: str) -> str:
    if begin not in text or end not in text:
        raise SystemExit(f'option_table.py: no {begin.strip()} ... {end.strip()} in the page')
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return head + begin + table + end + tail


def with_table(text: str) -> str:
    """``text`` (docs/reference.md) with both generated tables between their markers."""
    text = _between(text, CONFIG_BEGIN, CONFIG_END, config_table())
    return _between(text, BEGIN, END, markdown_table())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('readme', nargs='?', default=str(ROOT / 'docs' / 'reference.md'))
    parser.add_argument('--check', action='store_true', help='exit 1 if the table is stale')
    args = parser.parse_args()
    path = Path(args.readme)
    text = path.read_text()
    new = with_table(text)
    if args.check:
        if new != text:
            print(f'{path}: the node option table is stale; run scripts/option_table.py')
            return 1
        return 0
    path.write_text(new)
    return 0


if __name__ == '__main__':
    sys.exit(main())
