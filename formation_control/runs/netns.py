"""What ``netns_formation.sh`` asks of Python: its loss probability checked, the packets each
namespace dropped, and each run's verdict (who was seen, w_max, D against the lossless run)."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Dict, List, Tuple


def probability(text: str) -> float:
    """``text`` as a loss probability in [0, 1); ValueError otherwise."""
    value = float(text)
    if not (math.isfinite(value) and 0.0 <= value < 1.0):
        raise ValueError(text)
    return value


def dropped_line(namespace: str, dropped: str, received: str) -> str:
    """How many of the packets that arrived the loss rule dropped."""
    d, r = int(dropped or 0), int(received or 0)
    if d > r:                   # the counters disagree (one missing, or read at other times)
        return (f'{namespace}: dropped {d} incoming packets (the count of those that arrived '
                f'says {r}: no share)')
    return f'{namespace}: dropped {d} of {r} incoming packets ({100 * d / max(r, 1):.1f} %)'


def run_verdict(checker: Dict[str, Any], report: Dict[str, Any], followers: List[str],
                run: str) -> Tuple[bool, List[str]]:
    """(ok, lines) of one run: the checker and the recorder saw every robot's commands, no
    w_max violation, and with a baseline every follower's D stayed within the band."""
    lines: List[str] = []
    ok = True
    expected = ['leader'] + followers
    for who, seen in (('checker', checker['robots']), ('recorder', report['robots'])):
        missing = [n for n in expected if n not in seen or not seen[n].get('commands')]
        if missing:
            lines.append(f'netns_formation: [{run}] the {who} did not see {", ".join(missing)}')
            ok = False
    bad = checker['violating_robots']
    lines.append(f'netns_formation: [{run}] checker: '
                 + ('no w_max violation' if not bad else 'w_max exceeded by ' + ', '.join(bad)))
    ok = ok and not bad
    comparison = report.get('comparison')
    if comparison:
        for name, r in comparison['robots'].items():
            if not r.get('judged', True):
                lines.append(f"netns_formation: [{run}] {name}: not judged, {r['reason']}")
                continue
            lines.append(f"netns_formation: [{run}] {name}: max |D - D_lossless| = "
                         f"{r['max_abs_D_difference']:.4f} m after t = {r['settle_time']:.1f} s "
                         f"(limit {r['limit']:.4f} m = {comparison['factor']:g} b_D): "
                         + ('ok' if r['within'] else 'EXCEEDED'))
        ok = ok and comparison['within']
    return ok, lines


def run_verdict_files(checker_path: Path, report_path: Path, followers: str,
                      run: str) -> Tuple[bool, List[str]]:
    """:func:`run_verdict` of the files a run wrote; not ok, with one line, when one is
    missing or unreadable."""
    try:
        checker = json.loads(checker_path.read_text())
        report = json.loads(report_path.read_text())
        return run_verdict(checker, report, [f for f in followers.split(',') if f], run)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return False, [f'netns_formation: [{run}] cannot read the run\'s summaries ({exc})']
