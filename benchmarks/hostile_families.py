"""The families of hostile input that benchmarks/hostile_inputs.py runs: each builder makes the
files of one case in a scratch folder and says what a correct tool does with it.

A case expects one of:

- ``refuse``: exit 2 with one line on stderr (naming ``words`` when given);
- ``answer``: exit 0 or 1, with ``words`` in its output or report (what it refused, named);
- ``either``: a clean refusal or an answer (naming ``words``), both in time.

A word ``a|b`` is found when either is.

Any other ending is a defect: a traceback, a hang (over the time limit), or ``silent`` (an
answer where a refusal was due, or an answer that does not name what it left out).
"""
from __future__ import annotations

import math
import os
import random
import socket
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, Iterator, List, Optional, Sequence, Tuple

import yaml

ROOT = Path(__file__).resolve().parents[1]
EX2 = ROOT / 'config' / 'example2_pentagon.yaml'
GOALS = ROOT / 'config' / 'goals_pentagon.yaml'
BOMB = ('a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n'
        + ''.join(f'{chr(98 + i)}: &{chr(98 + i)} [' + ', '.join([f'*{chr(97 + i)}'] * 9)
                  + ']\n' for i in range(8)))


@dataclass
class Case:
    """One hostile input: the command after ``python -m`` (or a script), what is due."""

    family: str
    tool: str
    args: List[str]
    expect: str                                   # refuse | answer | either
    words: Tuple[str, ...] = ()
    report: Optional[Path] = None                 # a report.md the words may be in
    script: bool = False                          # args[0] is a shell script, not a module
    before: Optional[Callable[[], None]] = field(default=None, repr=False)


MODULE = {t: f'formation_control.cli.{t}'
          for t in ('analyze', 'check_formation', 'simulate', 'sweep', 'foxglove_layout')}


def _tree(base: Path = EX2) -> Dict:
    return yaml.safe_load(base.read_text())


def _params(tree: Dict) -> Dict:
    return tree['/**']['ros__parameters']


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def _dump(folder: Path, name: str, tree: Dict) -> Path:
    return _write(folder, name, yaml.safe_dump(tree, sort_keys=False))


def config_tool_args(tool: str, config: Path, folder: Path, k: int,
                     extra: Sequence[str] = ()) -> Case:
    """How each config tool is called on ``config`` (expectation filled in by the family)."""
    out = str(folder / f'o{k}')
    module = MODULE.get(tool, '')
    args = {'check_formation': [module, str(config)],
            'simulate': [module, str(config), '--duration', '0.5', '--out', out],
            'sweep': [module, str(config), '--vary', 'controller.eta_v=5..10',
                      '--samples', '2', '--duration', '0.5', '--workers', '1', '--out', out],
            'foxglove_layout': [module, str(config), '--out', out + '.json'],
            'run_formation.sh': [str(ROOT / 'scripts' / 'run_formation.sh'), str(config),
                                 '--lockstep', '--duration', '0.5', '--no-analyze',
                                 '--out', out]}[tool]
    if tool in ('check_formation', 'simulate', 'sweep', 'run_formation.sh'):
        args = args + list(extra)
    return Case('', tool, args, 'either', script=tool == 'run_formation.sh')


CONFIG_TOOLS = ('check_formation', 'simulate', 'sweep', 'foxglove_layout', 'run_formation.sh')
SCENARIO_TOOLS = ('check_formation', 'simulate', 'sweep')
HOSTILE_VALUES = [math.nan, math.inf, -math.inf, 'abc', '', [1, 2], [[1]], None, {'a': 1},
                  'x' * 100_000, 10 ** 401]
EXTREME_VALUES = [1e308, -1e308, 0.0, -1.0, 1e-300, 2 ** 31, -2 ** 63, True, '1e5']


def config_families(rng: random.Random, folder: Path, per_family: int) -> Iterator[Case]:
    """Config files of every hostile shape, given to every tool that reads one."""
    text = EX2.read_text()
    sections = ['robot', 'controller', 'trajectory', 'formation', 'feasibility']
    for k in range(per_family):
        tool = CONFIG_TOOLS[k % len(CONFIG_TOOLS)]
        depth = rng.randrange(3, 9)
        bomb = BOMB.splitlines()[:depth + 1]
        path = _write(folder, f'bomb{k}.yaml',
                      text + ''.join('    ' + line + '\n' for line in bomb))
        yield _with(config_tool_args(tool, path, folder, k), 'alias bomb', 'refuse', ('alias',))
        params = _params(_tree())
        section = rng.choice(sections)
        key = rng.choice(list(params[section]))
        line = f'      {key}:'
        place = text.index(line)
        end = text.index('\n', place)
        twice = text[:end + 1] + text[place:end + 1] + text[end + 1:]
        kind = k % 3
        if kind == 1:
            twice = text + f'    {section}:\n      {key}: 1.0\n'
        elif kind == 2:
            twice = text + f'    {section}.{key}: 1.0\n'
        path = _write(folder, f'twice{k}.yaml', twice)
        yield _with(config_tool_args(tool, path, folder, k), 'duplicate key', 'refuse',
                    ('given twice',))
        nested = '/**:\n  ros__parameters:\n    robot: ' + '[' * rng.randrange(200, 5000)
        path = _write(folder, f'deep{k}.yaml', nested)
        yield _with(config_tool_args(tool, path, folder, k), 'deep nesting', 'refuse')
        tree = _tree()
        section = rng.choice(sections)
        key = rng.choice(list(_params(tree)[section]))
        _params(tree)[section][key] = rng.choice(HOSTILE_VALUES)
        path = _dump(folder, f'value{k}.yaml', tree)
        yield _with(config_tool_args(tool, path, folder, k), 'hostile value', 'refuse',
                    (key,))
        tree = _tree()
        section = rng.choice(sections)
        key = rng.choice(list(_params(tree)[section]))
        _params(tree)[section][key] = rng.choice(EXTREME_VALUES)
        path = _dump(folder, f'extreme{k}.yaml', tree)
        yield _with(config_tool_args(tool, path, folder, k), 'extreme value', 'either')


def size_families(rng: random.Random, folder: Path, per_family: int) -> Iterator[Case]:
    """Sizes and distances at and beyond the documented limits."""
    for k in range(per_family):
        tool = SCENARIO_TOOLS[k % len(SCENARIO_TOOLS)]
        tree = _tree(GOALS)
        distance = 10 ** rng.uniform(3.5, 6.0)
        angle = rng.uniform(0, 2 * math.pi)
        goal = [distance * math.cos(angle), distance * math.sin(angle)]
        _params(tree)['trajectory']['goals'] = goal
        path = _dump(folder, f'far{k}.yaml', tree)
        yield _with(config_tool_args(tool, path, folder, k), 'goal far away', 'either')
        tree = _tree(GOALS)
        count = rng.choice([5_000, 10_000])
        _params(tree)['trajectory']['goals'] = [
            float(v) for i in range(count)
            for v in (20 * math.cos(i * 0.7), 20 * math.sin(i * 0.7))]
        path = _dump(folder, f'goals{k}.yaml', tree)
        yield _with(config_tool_args(tool, path, folder, k), 'many goals', 'either')
        tree = _tree()
        count = rng.choice([10_000, 100_000])
        radius = 10.0 + count / 50.0
        _params(tree)['trajectory'] = {
            'type': 'waypoints', 'speed': 0.1,
            'waypoints': [float(v) for i in range(count)
                          for v in (radius * math.cos(2 * math.pi * i / count),
                                    radius * math.sin(2 * math.pi * i / count))]}
        path = _dump(folder, f'waypoints{k}.yaml', tree)
        yield _with(config_tool_args(tool, path, folder, k), 'many waypoints',
                    'refuse' if count > 10_000 else 'either')
        tree = _tree()
        count = rng.choice([2_000, 10_000])
        formation = _params(tree)['formation']
        formation['followers'] = [f'r{i}' for i in range(count)]
        formation['angles'] = [2 * math.pi * i / count for i in range(count)]
        formation['radius'] = count / 5.0
        formation['initial_poses'] = [float(v) for i in range(count)
                                      for v in (10 + count / 5.0 * math.cos(2 * math.pi * i
                                                                            / count),
                                                count / 5.0 * math.sin(2 * math.pi * i
                                                                       / count), 0.0)]
        path = _dump(folder, f'followers{k}.yaml', tree)
        yield _with(config_tool_args(tool, path, folder, k), 'many followers', 'either')


def argument_families(rng: random.Random, folder: Path, per_family: int) -> Iterator[Case]:
    """``-p`` overrides and output paths of every bad shape."""
    names = ['controller.eta_v', 'safety.enabled', 'formation.radius', 'robot.wheel_base',
             'trajectory.period', 'controller.theta_d_rate_limit']
    for k in range(per_family):
        tool = ('check_formation', 'simulate', 'sweep', 'run_formation.sh')[k % 4]
        name = rng.choice(names)
        value = rng.choice(['', ' ', '~', 'null', 'nan', '.inf', '[*a]', '1' * 401])
        yield _with(config_tool_args(tool, EX2, folder, k, ['-p', f'{name}:={value}']),
                    'bad -p', 'refuse', (name,))
        form = rng.choice(['1e1', '10', '10.0', '1.0e+1', '1E1', '+10', '10.'])
        yield _with(config_tool_args('check_formation', EX2, folder, k,
                                     ['-p', f'controller.eta_v:={form}']),
                    'number forms', 'answer')
        if k % 4 == 3:
            option = rng.choice(['publish_markers:=maybe', 'qos_depth:=-4',
                                 'executor:=fastest', 'rate_limit:=1e999'])
            yield _with(config_tool_args(tool, EX2, folder, k, ['-p', option]),
                        'bad node option', 'refuse')
            yield _with(config_tool_args(tool, EX2, folder, k,
                                         ['--duration', rng.choice(['1e12', 'nan', '-1'])]),
                        'bad duration', 'refuse')
    targets = ['/tmp/' + 'x' * 5000, '/proc/formation', '/sys/kernel/formation', 'dir', 'fifo',
               '/tmp/' + '/'.join(['y' * 200] * 30)]
    for k in range(per_family):
        tool = ('check_formation', 'simulate', 'sweep', 'foxglove_layout', 'analyze')[k % 5]
        target = rng.choice(targets)
        out = _bad_target(folder / f'bad{k}', target, tool)
        if tool == 'check_formation':
            case = Case('', tool, [MODULE[tool], out], 'refuse')
        elif tool == 'analyze':
            case = Case('', tool, [MODULE[tool], str(_clean_bag(folder)), '--no-plots',
                                   '--no-offline', '--out', out], 'refuse')
        else:
            case = config_tool_args(tool, EX2, folder, k)
            outs = [i for i, a in enumerate(case.args) if a == '--out']
            case.args[outs[0] + 1] = out
        yield _with(case, 'bad path', 'refuse')


def _bad_target(folder: Path, target: str, tool: str) -> str:
    """An output (or input) path that cannot be used, made real where it must exist."""
    folder.mkdir(parents=True, exist_ok=True)
    if target not in ('dir', 'fifo'):
        return target
    name = {'analyze': 'summary.json', 'simulate': 'summary.json', 'sweep': 'results.csv',
            'foxglove_layout': 'layout.json', 'check_formation': 'in.yaml'}[tool]
    if target == 'dir':
        (folder / name).mkdir(exist_ok=True)
    else:
        os.mkfifo(folder / name)
    return str(folder / name) if tool in ('foxglove_layout', 'check_formation') else str(folder)


class Listener:
    """A TCP port that is not a Dask scheduler: it accepts and stays silent, or answers
    garbage, or closes at once."""

    def __init__(self, behaviour: str) -> None:
        self.sock = socket.socket()
        self.sock.bind(('127.0.0.1', 0))
        self.sock.listen(16)
        self.port = self.sock.getsockname()[1]
        self.behaviour = behaviour
        self.kept: List[socket.socket] = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            if self.behaviour == 'garbage':
                try:
                    conn.sendall(b'HTTP/1.1 200 OK\r\n\r\n' + bytes(range(256)) * 64)
                except OSError:
                    pass
            if self.behaviour == 'close':
                conn.close()
            else:
                self.kept.append(conn)


def scheduler_families(rng: random.Random, folder: Path, per_family: int) -> Iterator[Case]:
    """``sweep --scheduler`` at addresses that are not a Dask scheduler."""
    listeners = {b: Listener(b) for b in ('silent', 'garbage', 'close')}
    closed = socket.socket()
    closed.bind(('127.0.0.1', 0))
    closed_port = closed.getsockname()[1]
    closed.close()
    for k in range(per_family):
        kind = rng.choice(['silent', 'garbage', 'close', 'closed', 'bad scheme', 'bad port'])
        address = {'closed': f'tcp://127.0.0.1:{closed_port}',
                   'bad scheme': 'http://127.0.0.1:8786',
                   'bad port': 'tcp://127.0.0.1:99999'}.get(kind)
        if address is None:
            address = f'tcp://127.0.0.1:{listeners[kind].port}'
        yield Case('scheduler not Dask', 'sweep',
                   [MODULE['sweep'], str(EX2), '--vary', 'controller.eta_v=5..10',
                    '--samples', '2', '--duration', '0.5', '--scheduler', address,
                    '--out', str(folder / f'sched{k}')], 'refuse')


_CLEAN: Dict[str, Path] = {}


def _clean_bag(folder: Path) -> Path:
    """2 s of Example 2 as the nodes record it, with its config (made once)."""
    if 'bag' not in _CLEAN:
        from bag_helpers import simulated_bag
        from formation_control.core.config.parser import load_scenario
        _CLEAN['bag'] = simulated_bag(folder / 'clean', load_scenario(EX2), 2.0, config=EX2)
    return _CLEAN['bag']


def _analyze(family: str, bag: Path, folder: Path, k: int, expect: str,
             words: Tuple[str, ...] = (), extra: Sequence[str] = ()) -> Case:
    out = folder / f'{family.replace(" ", "_")}{k}_report'
    return Case(family, 'analyze', [MODULE['analyze'], str(bag), '--no-plots', '--out',
                                    str(out), *extra], expect, words, out / 'report.md')


def _with(case: Case, family: str, expect: str, words: Tuple[str, ...] = ()) -> Case:
    case.family, case.expect, case.words = family, expect, words
    return case
