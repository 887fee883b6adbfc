"""The end of a ``run_formation.sh`` run, once every node has stopped: what each node's exit
status means, the checker's line, whether the bag holds every robot's state and commands,
the report, and the last line, which tells the truth: ok, interrupted, or every failure."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Sequence, Tuple

import yaml

from formation_control.presentation.checker_line import checker_line
from formation_control.core.topics import LEADER_ODOM_TOPIC, LEADER_POSE_TOPIC

#: The teardown alarm of a node that saved everything and then hung in rclpy (a warning).
TEARDOWN_ALARM = 14
#: Stopped by the script's own SIGINT / SIGTERM before rclpy's handler was installed.
STOPPED = (130, 143)
_CAUSE = re.compile(r'\[(ERROR|FATAL)\]|invalid (parameter|argument)')


@dataclass
class RunEnd:
    """How the run ended, as the script saw it."""

    out: Path
    stepped: bool
    followers: List[str]
    record: bool
    analyze: bool
    interrupted: bool
    exit_codes: Dict[str, int] = field(default_factory=dict)
    failures: List[str] = field(default_factory=list)      # found by the script already
    plots: bool = True                                      # the report with its figures


def fail(end: RunEnd, reason: str) -> None:
    """A failure of the run: said at once on stderr, kept for the last line."""
    print(f'run_formation: {reason}', file=sys.stderr, flush=True)
    end.failures.append(reason)


def say(line: str) -> None:
    print(f'run_formation: {line}', flush=True)


def node_failures(end: RunEnd) -> None:
    """A failure per node that exited with an error (the cause as its log gives it), a warning
    per node ended by its teardown alarm."""
    for name, code in end.exit_codes.items():
        if code == TEARDOWN_ALARM:
            print(f'run_formation: warning: {name} hung in rclpy\'s teardown after saving '
                  'everything and ended by its 5 s alarm (exit 14)', file=sys.stderr)
        elif code != 0 and code not in STOPPED:
            log = end.out / 'logs' / f'{name}.log'
            cause = _last_cause(log)
            fail(end, f'{name} exited with status {code}{": " + cause if cause else ""} '
                 f'(log: {log})')


def _last_cause(log: Path) -> str:
    """The last error line a node logged, without its prefix ('' when none)."""
    try:
        lines = log.read_text(errors='replace').splitlines()
    except OSError:
        return ''
    found = [line for line in lines if _CAUSE.search(line)]
    return found[-1].split(']: ', 1)[-1] if found else ''


def bag_problems(metadata: Mapping[str, Any], followers: Sequence[str],
                 checker_robots: Mapping[str, Any], stepped: bool) -> Tuple[str, str]:
    """(why the bag is incomplete or '', a note on lost commands or ''): every robot's state
    and command topic must hold messages; in a stepped run the bag must hold every command the
    checker counted (both count one per step; in realtime a follower holds still until the
    leader's t = 0 and the checker may hear more of those zero commands: no loss)."""
    info = metadata['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    need = [LEADER_POSE_TOPIC, LEADER_ODOM_TOPIC] + [
        f'/{f}/{kind}' for f in followers for kind in ('odom', 'cmd_vel')]
    empty = [t for t in need if not counts.get(t)]
    if empty:
        return ('the bag has no message on ' + ', '.join(empty)
                + ' (the recorder never matched their publishers)', '')
    if not stepped:
        return '', ''
    short = {f: checker_robots[f]['commands'] - counts.get(f'/{f}/cmd_vel', 0)
             for f in followers
             if isinstance(checker_robots.get(f), dict) and 'commands' in checker_robots[f]}
    short = {f: n for f, n in short.items() if n > 0}
    if not short:
        return '', ''
    return '', (f'{sum(short.values())} commands missing from the bag ('
                + ', '.join(f'{f}: {n}' for f, n in short.items()) + ')')


def read_checker_summary(out: Path) -> Tuple[bool, Any]:
    """(whether the checker wrote its summary, the summary parsed or None when unreadable),
    read once for the checker's line and the bag check."""
    path = out / 'checker_summary.json'
    if not path.exists():
        return False, None
    try:
        return True, json.loads(path.read_text())
    except (OSError, ValueError):
        return True, None


def checker_verdict(end: RunEnd, written: bool, summary: Any) -> str:
    """The checker's line ('' when there is none), said; a failure when it is missing or
    unreadable."""
    if not written:
        if not end.interrupted:
            fail(end, f'no checker summary was written (see {end.out / "logs"}/)')
        return ''
    try:
        line = checker_line(summary)
    except (ValueError, KeyError, TypeError, AttributeError):
        fail(end, 'the checker summary is unreadable')
        return ''
    (end.out / 'logs' / 'checker_line.txt').write_text(line + '\n')
    say(f'checker: {line}')
    return line


def bag_verdict(end: RunEnd, summary: Any) -> str:
    """The recorder's note on lost commands ('' when none: it goes on the last line); a
    failure when a robot's state or command topic has no message in the bag."""
    metadata = end.out / 'bag' / 'metadata.yaml'
    if not end.record or not metadata.is_file() or end.interrupted:
        return ''
    robots = summary.get('robots') if isinstance(summary, dict) else None
    try:
        missing, lost = bag_problems(yaml.safe_load(metadata.read_text()), end.followers,
                                     robots if isinstance(robots, dict) else {}, end.stepped)
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        missing, lost = f'the bag\'s metadata.yaml is unreadable ({exc})', ''
    if missing:
        print(f'run_formation: {missing}', file=sys.stderr)
    if lost:
        print(f'run_formation: recorder: {lost}', file=sys.stderr)
    if missing:
        end.failures.append('messages missing from the bag')
    (end.out / 'logs' / 'bag_line.txt').write_text(lost + '\n' if lost else '')
    return lost


def report_verdict(end: RunEnd) -> None:
    """``analyze`` of the bag into ``report/`` (with the config recorded with the bag)."""
    if not (end.record and end.analyze and (end.out / 'bag').is_dir()):
        return
    log_path = end.out / 'logs' / 'analyze.log'
    with open(log_path, 'w') as log:
        done = subprocess.run(['ros2', 'run', 'formation_control', 'analyze',
                               str(end.out / 'bag'), '--out', str(end.out / 'report')]
                              + ([] if end.plots else ['--no-plots']),
                              stdout=log, stderr=subprocess.STDOUT)
    if done.returncode != 0:
        fail(end, f'analyze failed, see {log_path}')
    elif end.failures:
        say(f'report of the failed run in {end.out / "report"}')
    else:
        say(f'report in {end.out / "report"} (summary.json, report.md'
            + (', figures)' if end.plots else ')'))


def last_line(status: int, failures: Sequence[str], checker: str, bag: str) -> str:
    """The run's last line."""
    if status == 0:
        return (f'run_formation: ok (exit 0); checker: {checker or "no summary"}'
                + (f'; {bag}' if bag else ''))
    if status == 130:
        return 'run_formation: interrupted (exit 130)'
    more = f' (and {len(failures) - 1} more above)' if len(failures) > 1 else ''
    first = failures[0] if failures else 'see above'
    return f'run_formation: FAILED (exit {status}): {first}{more}'


def finish(end: RunEnd) -> int:
    """Say what the run's end shows and return the script's exit status."""
    node_failures(end)
    written, summary = read_checker_summary(end.out)
    checker = checker_verdict(end, written, summary)
    bag = bag_verdict(end, summary)
    report_verdict(end)
    status = 1 if end.failures else (130 if end.interrupted else 0)
    print(last_line(status, end.failures, checker, bag), flush=True)
    return status


def parse_exit_codes(items: Sequence[str]) -> Dict[str, int]:
    """``NAME=CODE`` items (the script's) by name."""
    out: Dict[str, int] = {}
    for item in items:
        name, _, code = item.rpartition('=')
        out[name] = int(code)
    return out
