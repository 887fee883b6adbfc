#!/usr/bin/env python3
"""How fast the ROS graph runs: lockstep real-time factor and realtime rates, per layout.

    python benchmarks/formation_rates.py [--lockstep-seconds S] [--realtime-seconds S]
                                         [--followers 5 20 50] [--skip-lockstep]
                                         [--skip-realtime] [--tf-every K] [--per-node-all]

Runs scripts/run_formation.sh (each run on its own DDS domain) and prints:
- lockstep, Example 2: first the floor (benchmarks/floor.py: rclpy carrying Example 2's own
  message pattern with no work, one process, measured in this run), then every real-time
  factor with its ratio to that floor; with one process per node and with every node in one
  process, per rclpy executor (single-threaded, multi-threaded, the C++ events executor); the
  first line (process per node, single-threaded: what the nodes did before the events
  executor) is the baseline of the ratios; and a ground station process (leader, checker,
  recorder) with the followers in robot processes (run_formation.sh --processes N);
- realtime, a ring of N followers: first the floor of each layout (floor.py's realtime
  pattern, measured in this run, the robots' TF thinned as --tf-every thins the run's), then
  per layout the per-robot odometry rate with its ratio to that floor, against the 100 Hz of
  tau = 0.01 s
  (missed deadlines = expected steps - samples), the state-to-command latency (odom stamp to
  the recorder receiving the cmd_vel computed from it, p50/p99), and CPU per node (percent of
  one core, sampled over the middle of the run), per layout (one process per node only up to
  5 followers unless --per-node-all: 2N + 3 processes do not finish discovery on 2 cores).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / 'scripts' / 'run_formation.sh'
sys.path.insert(0, str(ROOT))

from formation_control.bag.reader import read_raw  # noqa: E402

DOMAIN = [90]


def run(config: Path, out: Path, *extra: str, sample_cpu_at: Optional[float] = None
        ) -> Dict[str, float]:
    from floor import next_domain
    DOMAIN[0] = next_domain(hold=False)
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN[0]))
    proc = subprocess.Popen([str(SCRIPT), str(config), '--out', str(out), '--no-analyze',
                             *extra], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    cpu: Dict[str, float] = {}
    if sample_cpu_at is not None:       # seconds after the leader's t = 0
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not any(
                'realtime start: t = 0' in p.read_text() for p in (out / 'logs').glob('*.log')
                if p.name in ('virtual_leader.log', 'formation.log')):
            time.sleep(0.2)
        time.sleep(sample_cpu_at)
        cpu = cpu_per_node(str(DOMAIN[0]), 4.0)
    output, _ = proc.communicate(timeout=3600)
    if proc.returncode != 0:
        raise SystemExit(f'run failed ({proc.returncode}):\n{output}')
    return cpu


def _our_pids(domain: str) -> Dict[int, str]:
    pids = {}
    for pid in os.listdir('/proc'):
        if not pid.isdigit():
            continue
        try:
            env = Path(f'/proc/{pid}/environ').read_bytes().split(b'\0')
            args = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if f'ROS_DOMAIN_ID={domain}'.encode() in env and len(args) > 1 and \
                b'formation_control/lib' in args[1]:
            name = Path(args[1].decode()).name
            ns = next((a.decode().split('=', 1)[1] for a in args if a.startswith(b'__ns:=')),
                      '')
            pids[int(pid)] = f'{ns}/{name}' if ns else name
    # several processes of one executable (formation --processes N): tell them apart
    names = list(pids.values())
    for pid, name in sorted(pids.items()):
        if names.count(name) > 1:
            pids[pid] = f'{name}#{pid}'
    return pids


def _ticks(pid: int) -> int:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return int(fields[11]) + int(fields[12])


def cpu_per_node(domain: str, seconds: float) -> Dict[str, float]:
    """Percent of one core per node over ``seconds``."""
    pids = _our_pids(domain)
    start = {p: _ticks(p) for p in pids}
    time.sleep(seconds)
    hz = os.sysconf('SC_CLK_TCK')
    out = {}
    for p, name in pids.items():
        try:
            out[name] = 100.0 * (_ticks(p) - start[p]) / hz / seconds
        except OSError:
            pass
    return out


def rtf(log: Path) -> float:
    m = re.search(r'real-time factor ([0-9.]+)', log.read_text())
    return float(m.group(1)) if m else float('nan')


def stamp_of(data: bytes) -> int:
    sec, nanosec = struct.unpack_from('<iI' if data[1] == 1 else '>iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def realtime_figures(bag: Path, seconds: float) -> Dict[str, float]:
    raw = read_raw(bag)
    odom: Dict[str, List[int]] = {}
    cmd: Dict[str, List[int]] = {}
    latency: List[float] = []
    for m in raw.messages:
        if m.topic.endswith('/odom') and not m.topic.startswith('/formation'):
            odom.setdefault(m.topic, []).append(stamp_of(m.data))
        elif m.topic.endswith('/cmd_vel') and not m.topic.startswith('/formation'):
            cmd.setdefault(m.topic, []).append(stamp_of(m.data))
            latency.append((m.log_time - stamp_of(m.data)) / 1e6)
    # samples per second of stamped time, over the span the robot published
    rates = np.array([(len(v) - 1) / ((max(v) - min(v)) / 1e9) for v in odom.values()])
    cmd_rates = np.array([(len(v) - 1) / ((max(v) - min(v)) / 1e9) for v in cmd.values()])
    lat = np.array(latency)
    return {'rate_min': float(rates.min()), 'rate_mean': float(rates.mean()),
            'cmd_rate_min': float(cmd_rates.min()),
            'missed_pct': float(100.0 * (1.0 - rates.mean() / 100.0)),
            'latency_p50_ms': float(np.percentile(lat, 50)),
            'latency_p99_ms': float(np.percentile(lat, 99))}


PUBLISH = {'objects': ('-p', 'serialized_publish:=false'), 'bytes': ()}


def main() -> None:
    # the project's runs measured with their compiled hot paths from the start: a process
    # otherwise loads them after 30 000 messages on the Python path (a first second or two)
    os.environ.setdefault('FORMATION_CONTROL_COMPILE_AFTER', '0')
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--lockstep-seconds', type=float, default=10.0)
    parser.add_argument('--realtime-seconds', type=float, default=20.0)
    parser.add_argument('--followers', type=int, nargs='+', default=[5, 20, 50])
    parser.add_argument('--skip-lockstep', action='store_true')
    parser.add_argument('--skip-realtime', action='store_true')
    parser.add_argument('--tf-every', type=int, default=0,
                        help="realtime: -p tf_every:=N on the robots (0: the robots' default); "
                        'the floor thins its TF the same way')
    parser.add_argument('--no-monitoring', action='store_true',
                        help='realtime: without the DDS deadline and liveliness lease '
                        '(-p qos_deadline:=0.0 -p qos_liveliness_lease:=0.0), run and floor')
    parser.add_argument('--per-node-all', action='store_true',
                        help='also run more than 5 followers with one process per node')
    parser.add_argument('--executors', action='store_true',
                        help='lockstep: also the single- and multi-threaded rclpy executors')
    parser.add_argument('--publish', choices=('both', 'bytes', 'objects'), default='both',
                        help='how the nodes publish: CDR bytes (serialized_publish:=true, '
                        'the default), rclpy message objects (the earlier path), or both, '
                        'objects first, with the ratio (default)')
    args = parser.parse_args()
    ways = ['objects', 'bytes'] if args.publish == 'both' else [args.publish]
    results: Dict[str, object] = {}
    sys.path.insert(0, str(ROOT / 'benchmarks'))
    with tempfile.TemporaryDirectory() as tmp:
        if not args.skip_lockstep:
            from floor import floor_factor
            floor = floor_factor(args.lockstep_seconds, 5, True)
            results['lockstep floor'] = floor
            print(f'lockstep, Example 2, {args.lockstep_seconds:g} s simulated; the floor '
                  f'(floor.py: the same messages, no work, one process): {floor:.2f}x real '
                  'time; real-time factor per way of publishing' + (
                      ' (bytes / objects)' if len(ways) > 1 else '') + ', [its ratio to the '
                  'floor]')
            layouts = [('process per node, events', ('--executor', 'events')),
                       ('one process, events', ('--single-process', '--executor', 'events')),
                       ('ground station + 2 robot processes, events',
                        ('--processes', '2', '--executor', 'events'))]
            if args.executors:
                layouts += [('process per node, single-threaded', ('--executor', 'single')),
                            ('one process, single-threaded',
                             ('--single-process', '--executor', 'single')),
                            ('one process, multi-threaded',
                             ('--single-process', '--executor', 'multi'))]
            for label, extra in layouts:
                factors = {}
                for way in ways:
                    out = Path(tmp) / f'ls_{len(results)}_{way}'
                    run(ROOT / 'config/example2_pentagon.yaml', out, '--lockstep', '--duration',
                        str(args.lockstep_seconds), *extra, *PUBLISH[way])
                    single = '--single-process' in extra or '--processes' in extra
                    log = out / 'logs' / ('formation.log' if single else 'lockstep_clock.log')
                    factors[way] = rtf(log)
                results[f'lockstep {label}'] = factors
                line = ', '.join(f'{way} {f:5.2f} [{f / floor:4.2f}]'
                                 for way, f in factors.items())
                ratio = (f'  ({factors["bytes"] / factors["objects"]:4.2f}x)'
                         if len(factors) > 1 else '')
                print(f'  {label:44s} {line}{ratio}', flush=True)
        for n in [] if args.skip_realtime else args.followers:
            config = Path(tmp) / f'ring{n}.yaml'
            subprocess.run([sys.executable, str(ROOT / 'scripts/ring_config.py'), str(n),
                            '--out', str(config)], check=True)
            print(f'realtime, ring of {n} followers, {args.realtime_seconds:g} s')
            layouts = [('process per node, events', ('--executor', 'events')),
                       ('one process, events', ('--single-process', '--executor', 'events')),
                       ('ground station + 1 robot process', ('--processes', '1'))]
            if n > 5 and not args.per_node_all:
                layouts = layouts[1:]   # 2n + 3 processes: discovery alone takes minutes
            from floor import realtime_floor
            floors = {label: realtime_floor(args.realtime_seconds, n,
                                            label == 'one process, events', args.tf_every,
                                            not args.no_monitoring)
                      for label, _ in layouts if not label.startswith('process per node')}
            for label, floor in floors.items():
                results[f'realtime {n} {label} floor'] = floor.rates
                print(f'  floor, {label:25s} odom {floor.mean:5.1f} Hz mean, '
                      f'{floor.slowest:5.1f} min; CPU per process '
                      + ', '.join(f'{c:.0f} %' for c in floor.cpu), flush=True)
            tf = ('-p', f'tf_every:={args.tf_every}') if args.tf_every else ()
            if args.no_monitoring:
                tf += ('-p', 'qos_deadline:=0.0', '-p', 'qos_liveliness_lease:=0.0')
            for label, extra in layouts:
                for way in ways:
                    out = Path(tmp) / f'rt_{n}_{label.replace(" ", "_").replace(",", "")}_{way}'
                    cpu = run(config, out, '--duration', str(args.realtime_seconds), *extra,
                              *PUBLISH[way], *tf, sample_cpu_at=args.realtime_seconds / 4)
                    fig = realtime_figures(out / 'bag', args.realtime_seconds)
                    results[f'realtime {n} {label} {way}'] = dict(fig, cpu=cpu)
                    top = sorted(cpu.items(), key=lambda kv: -kv[1])[:3]
                    ratio = (f' [{fig["rate_mean"] / floors[label].mean:4.2f} of the floor, '
                             f'slowest {fig["rate_min"] / floors[label].slowest:4.2f}]'
                             if label in floors else '')
                    print(f'  {label:32s} {way:7s} odom {fig["rate_mean"]:5.1f} Hz mean, '
                          f'{fig["rate_min"]:5.1f} min{ratio} ({fig["missed_pct"]:4.1f} % of '
                          f'the 100 Hz steps missed); cmd_vel {fig["cmd_rate_min"]:5.1f} Hz min; '
                          f'state->cmd latency p50 {fig["latency_p50_ms"]:.2f} ms, '
                          f'p99 {fig["latency_p99_ms"]:.2f} ms; CPU total '
                          f'{sum(cpu.values()):.0f} %, top: '
                          + ', '.join(f'{k} {v:.0f} %' for k, v in top), flush=True)
    print(json.dumps(results, indent=1, default=float))


if __name__ == '__main__':
    main()
