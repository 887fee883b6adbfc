"""``python -m formation_control.runs COMMAND ...``: the run scripts' Python side (the scripts
start and stop the processes; everything else is here, with unit tests).

Commands: ``plan`` (run_formation.sh's arguments -> shell assignments; ``--check`` only checks
them), ``lease PROG PID`` (a ROS domain of the run's own, held while PID lives), ``progress``,
``finish`` (the end of a run and its last line), ``config PROG CONFIG`` (followers and duration),
``probability P``, ``positive S``, ``dropped NS DROPPED RECEIVED``, ``netns-verdict``.
"""
from __future__ import annotations

import sys
from typing import Callable, Dict, List

from formation_control.runs import commands


def main(argv: List[str]) -> int:
    table: Dict[str, Callable[[List[str]], int]] = {
        'plan': commands.plan, 'lease': commands.lease, 'progress': commands.progress,
        'finish': commands.finish, 'config': commands.config,
        'probability': commands.probability, 'positive': commands.positive,
        'dropped': commands.dropped, 'netns-verdict': commands.netns_verdict}
    if not argv or argv[0] not in table:
        print(f'formation_control.runs: a command: {", ".join(table)}', file=sys.stderr)
        return 2
    return table[argv[0]](argv[1:])


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
