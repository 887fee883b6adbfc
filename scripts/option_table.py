#!/usr/bin/env python3
"""Write the node option table of docs/reference.md from the nodes' option tables.

    scripts/option_table.py [--check] [PAGE]

The table between the lines ``<!-- node options: begin -->`` and ``<!-- node options: end -->``
is made by ``formation_control.core.config.schema.markdown_table()``: every option of every node,
stated once in that module. ``--check`` only says whether the page is up to date (exit 1 if
not); ``test_config.py`` runs the same comparison.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from formation_control.core.options.option_tables import markdown_table  # noqa: E402

BEGIN = '<!-- node options: begin -->\n'
END = '<!-- node options: end -->\n'


def with_table(text: str) -> str:
    """``text`` (docs/reference.md) with the generated table between the markers."""
    if BEGIN not in text or END not in text:
        raise SystemExit(f'option_table.py: no {BEGIN.strip()} ... {END.strip()} in the page')
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + BEGIN + markdown_table() + END + tail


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
