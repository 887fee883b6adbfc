"""The checker's summary in one line: what ``run_formation.sh`` ends with, and what report.md
counts (``python -m formation_control.presentation.checker_line SUMMARY.json``). Pure: json only.
"""
from __future__ import annotations

import json
import sys
from typing import Any, Dict, List, Optional

#: Counters of the checker's per-robot summary worth a word, with what they count.
COUNTS = (('non_finite_commands', 'non-finite commands'),
          ('refused_commands', 'refused commands'),
          ('refused_states', 'refused odometry messages'),
          ('commands_without_state', "commands whose state never reached the checker (judged "
                                     "as the robots' own)"),
          ('unplaced_states', 'odometry messages with no transform into the world frame'),
          ('deadline_misses', 'deadline misses'),
          ('liveliness_lost', 'publishers that lost liveliness'))


def _robots(summary: Dict[str, Any]) -> Dict[str, Dict[str, Any]]:
    robots = summary.get('robots')
    return {n: r for n, r in robots.items() if isinstance(r, dict)} \
        if isinstance(robots, dict) else {}


def counted(summary: Dict[str, Any]) -> List[str]:
    """Everything but the w_max verdict: foreign publishers (the first three named, the
    commands dropped), each non-zero counter of :data:`COUNTS`, node restarts."""
    robots = _robots(summary)
    parts = []
    foreign = [f for f in summary.get('foreign_publishers') or [] if isinstance(f, dict)]
    if foreign:
        dropped = sum(int(r.get('foreign_commands', 0) or 0) for r in robots.values())
        parts.append(f'{len(foreign)} foreign publisher(s) ('
                     + ', '.join(f"{f.get('node', '?')} on {f.get('topic', '?')}"
                                 for f in foreign[:3])
                     + (', ...' if len(foreign) > 3 else '') + f'), {dropped} foreign commands '
                     'dropped')
    for key, label in COUNTS:
        count = sum(int(r.get(key, 0) or 0) for r in robots.values())
        if count:
            parts.append(f'{count} {label}')
    restarts = sum(len(r.get('restarts', []) or []) for r in robots.values())
    if restarts:
        parts.append(f'{restarts} node restart(s)')
    envelope = summary.get('leader_envelope')
    episodes = envelope.get('episodes') if isinstance(envelope, dict) else None
    if isinstance(episodes, list) and episodes:
        parts.append(f'{len(episodes)} episode(s) of the leader outside its envelope')
    return parts


#: A robot whose states came at less than this share of 1 / tau is named (realtime; in lockstep
#: every step is stamped and the rate is 1 / tau).
SLOW_SHARE = 0.95


def rate_part(summary: Dict[str, Any]) -> List[str]:
    """When some robot's odometry came at less than SLOW_SHARE of 1 / tau (``state_rate``,
    states per second of their stamps): the mean rate of all and the slowest robot's. A
    summary without rates (an earlier checker's) says nothing."""
    tau = summary.get('sample_time')
    rates = {n: r['state_rate'] for n, r in _robots(summary).items()
             if isinstance(r.get('state_rate'), (int, float))}
    if not isinstance(tau, (int, float)) or tau <= 0 or not rates:
        return []
    slowest = min(rates, key=lambda n: rates[n])
    if rates[slowest] >= SLOW_SHARE / tau:
        return []
    mean = sum(rates.values()) / len(rates)
    return [f'odometry at {mean:.1f} Hz mean of the {1 / tau:g} Hz of tau (slowest {slowest} '
            f'{rates[slowest]:.1f} Hz): the nodes were short of CPU or stalled']


#: The share of a run's timed commands that may come more than one tau after their state
#: before the checker says so (realtime; Example 2 on 2 cores, one process per node: 0.3-2.3 %
#: on a quiet host, 2.1-4.8 % beside two busy processes, D then within 0.9 cm of the offline
#: simulator; 43 % in a ring of 50 at 42 Hz).
LATE_SHARE = 0.1


def late_part(summary: Dict[str, Any]) -> List[str]:
    """When more than LATE_SHARE of the commands the checker timed (``timed_commands``) came
    more than one tau after the state they answer (``late_commands``): how many, and the
    longest delay with its robot, and the cause unless :func:`rate_part` gave it. Rates can
    hold while commands come late (a busy machine): the robot then steps on with the command
    before, and the formation error grows. A summary without the counts (lockstep, an earlier
    checker's) says nothing."""
    robots = _robots(summary)
    timed = sum(int(r.get('timed_commands', 0) or 0) for r in robots.values())
    late = sum(int(r.get('late_commands', 0) or 0) for r in robots.values())
    delays = {n: r['max_command_delay'] for n, r in robots.items()
              if isinstance(r.get('max_command_delay'), (int, float))}
    if not timed or late <= LATE_SHARE * timed or not delays:
        return []
    longest = max(delays, key=lambda n: delays[n])
    cause = '' if rate_part(summary) else ': the nodes were short of CPU or the network slow'
    return [f'{late} of {timed} commands came more than one tau after their state (up to '
            f'{1e3 * delays[longest]:.0f} ms, {longest}){cause}']


def separation_part(summary: Dict[str, Any]) -> List[str]:
    """The followers' contacts below 2 r (with the closest approach); with collision
    avoidance on and no contact, that it held."""
    separation = summary.get('separation')
    if not isinstance(separation, dict) or separation.get('minimum') is None:
        return []
    pair = '-'.join(separation.get('closest_pair') or ['?', '?'])
    closest = (f"closest {pair} {separation['minimum']:.3f} m at t = "
               f"{separation.get('time_of_minimum') or 0.0:.2f} s")
    episodes = int(separation.get('contact_episodes') or 0)
    if episodes:
        return [f"{episodes} contact episode(s) below 2 r = "
                f"{separation.get('contact_distance'):g} m ({closest})"]
    if summary.get('safety_enabled'):
        return [f'no contact ({closest})']
    return []


def checker_line(summary: Dict[str, Any]) -> str:
    """The w_max verdict (each robot over w_max with its steps and first time), then
    :func:`counted`, :func:`rate_part`, :func:`late_part` and :func:`separation_part`."""
    robots = _robots(summary)
    bad = summary['violating_robots']
    verdict = ('no w_max violation' if not bad else 'w_max exceeded by ' + ', '.join(
        f"{n} ({robots[n]['omega_violation_steps']} steps, first at t = "
        f"{robots[n]['first_omega_violation_time']:.2f} s)"
        if robots[n]['first_omega_violation_time'] is not None else n for n in bad))
    return '; '.join([verdict] + counted(summary) + rate_part(summary) + late_part(summary)
                     + separation_part(summary))


def main(argv: Optional[List[str]] = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    try:
        with open(args[0]) as f:
            summary = json.load(f)
        print(checker_line(summary))
    except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
        name = args[0] if args else 'SUMMARY.json'
        print(f'run_formation: the checker summary {name} is unreadable ({exc})',
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
