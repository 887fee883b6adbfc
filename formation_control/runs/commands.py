"""The commands of ``python -m formation_control.runs`` (see its module): each takes the
script's arguments, prints what the script reads and returns the exit status."""
from __future__ import annotations

import datetime
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import List

from formation_control.core.config.errors import ParameterError, shortened
from formation_control.cli.common import parse_override
from formation_control.core.config import strict_yaml
from formation_control.core.config.parser import (SCHEMA_BY_NAME, as_rcl_reads, load_scenario,
                                                  read_params_file, scenario_from_parameters)
from formation_control.core.config.scenario import Scenario
from formation_control.core.config.schema import checked
from formation_control.runs import domain_lease, netns, verdict
from formation_control.runs.plan import default_out, hint, plan_launches, run_info, RunPlan
from formation_control.runs.progress import progress_line
from formation_control.runs.request import (parse, PROG, RequestError, RunRequest,
                                            positive_seconds, wall_timeout)
from formation_control.runs.shell import assignments, plan_variables

#: What a run writes into its output folder (all that --force replaces).
RUN_OUTPUTS = ('bag', 'logs', 'report', 'checker_summary.json', 'run.json')


def _commit(root: Path) -> str:
    """The checkout's commit, and whether it has uncommitted changes ('unknown' outside git)."""
    def git(*args: str) -> str:
        done = subprocess.run(['git', '-C', str(root), *args], capture_output=True, text=True)
        return done.stdout.strip() if done.returncode == 0 else ''
    commit = git('rev-parse', '--short', 'HEAD')
    if not commit:
        return 'unknown'
    return commit + (' (with uncommitted changes)' if git('status', '--porcelain', '-uno')
                     else '')


def _prepare_out(plan: RunPlan, force: bool) -> None:
    """The output folder: refused when it exists (unless --force, which replaces only what a
    run writes there)."""
    out = plan.out
    if out.exists() and not force:
        raise RequestError(f'{PROG}: --out {out} exists; name a new folder, or --force to '
                           'replace its run')
    for name in RUN_OUTPUTS if out.exists() else ():
        target = out / name
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        elif target.exists() or target.is_symlink():
            target.unlink()
    (out / 'logs').mkdir(parents=True, exist_ok=True)


def checked_scenario(request: RunRequest) -> Scenario:
    """The scenario the nodes will run, validated as they will validate it: the config with
    the scenario parameters of ``-p`` and the ``--duration``, and every node option of ``-p``
    against the option's own rules (a value some node would refuse: exit 2 before anything
    starts, not a node that dies after every other one started)."""
    try:
        params = read_params_file(request.config)
        for text in request.overrides:
            name, _, value = text.partition(':=')
            if name in SCHEMA_BY_NAME:
                params.update(parse_override(text))
                continue
            try:
                _check_node_option(name, value)
            except ParameterError as exc:
                raise RequestError(f'{PROG}: -p {shortened(text)}: {exc.rule}') from None
        if request.duration is not None:
            params['duration'] = request.duration
        return scenario_from_parameters(params)
    except ParameterError as exc:
        raise RequestError(f'{PROG}: invalid config: {exc}') from None


def _check_node_option(name: str, text: str) -> None:
    """``-p NAME:=VALUE`` of a node option: VALUE read as ros2 run reads it, and checked by
    every table that declares NAME (ParameterError naming the option and the rule)."""
    from formation_control.core.options.option_tables import TABLES
    from formation_control.core.options.shared_options import PROCESS
    if not text.strip():
        raise ParameterError(name, text, 'has no value: give one (NAME:=VALUE)')
    try:
        value = as_rcl_reads(strict_yaml.load(text))
    except strict_yaml.YamlRefused as exc:
        raise ParameterError(name, text, f'is not a valid value ({exc})') from None
    for options in list(TABLES.values()) + [PROCESS]:
        for option in options:
            if option.name == name:
                checked(option, value)


def plan(argv: List[str]) -> int:
    """``plan [--check] ROOT ARGS...``: check the arguments and the config; without
    ``--check`` also make the output folder, write run.json and print the plan."""
    check = bool(argv) and argv[0] == '--check'
    root, args = Path(argv[int(check)]), argv[int(check) + 1:]
    try:
        request = parse(args, root)
        scenario = checked_scenario(request)
        duration_text = request.duration_text or str(scenario.duration)
        duration = request.duration if request.duration is not None else scenario.duration
        stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
        out = Path(os.path.abspath(request.out or default_out(root, request, stamp)))
        run = RunPlan(request, scenario.follower_names, duration, duration_text,
                      wall_timeout(request, duration), out)
        if check:
            return 0
        _prepare_out(run, request.force)
    except RequestError as exc:
        print(exc, file=sys.stderr)
        return 2
    except OSError as exc:
        print(f'{PROG}: cannot write the output folder: {exc}', file=sys.stderr)
        return 1
    info = run_info(run, _commit(root),
                    datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%dT%H:%M:%SZ'),
                    os.environ.get('ROS_DOMAIN_ID', ''))
    (run.out / 'run.json').write_text(info + '\n')
    plan_launches(run, info)
    variables = plan_variables(run)
    variables['ANNOUNCE'] = _announce(run)
    sys.stdout.write(assignments(variables))
    return 0


def _announce(run: RunPlan) -> List[str]:
    """The run's first lines (the script prints them: stdout here is the plan it evaluates);
    the hint on many processes goes to stderr at once."""
    note = hint(run, os.cpu_count() or 1)
    if note:
        print(note, file=sys.stderr)
    lines = [f'run_formation: {run.request.config.name}, {run.request.mode.name}, '
             f'{run.duration_text} s, {run.layout}, followers: '
             f'{",".join(run.followers) or "none"}',
             f'run_formation: output in {run.out} (ROS_DOMAIN_ID='
             f'{os.environ.get("ROS_DOMAIN_ID", "")})']
    if run.groups:
        lines.append('run_formation: ground station + {} robot processes: {}'.format(
            len(run.groups), ' '.join(f'[{g}]' for g in run.groups)))
    return lines


def lease(argv: List[str]) -> int:
    """``lease PROG PID``."""
    return domain_lease.main(argv[0], argv[1])


def progress(argv: List[str]) -> int:
    """``progress STEPPED DURATION WALL CLOCK_LOG CHECKER_LOG [final]``."""
    stepped, duration, wall, clock_log, checker_log = argv[:5]
    print(progress_line(stepped == '1', duration, int(wall), Path(clock_log), Path(checker_log),
                        final=argv[5:] == ['final']))
    return 0


def finish(argv: List[str]) -> int:
    """``finish OUT STEPPED FOLLOWERS RECORD ANALYZE INTERRUPTED [--exit NAME=CODE ...]
    [--failure TEXT ...]``: the run's end and its last line; the script's exit status."""
    out, stepped, followers, record, analyze, interrupted = argv[:6]
    codes: List[str] = []
    failures: List[str] = []
    rest = argv[6:]
    for flag, value in zip(rest[::2], rest[1::2]):
        (codes if flag == '--exit' else failures).append(value)
    end = verdict.RunEnd(Path(out), stepped == '1', [f for f in followers.split(',') if f],
                         record == '1', analyze in ('1', '2'), interrupted == '1',
                         verdict.parse_exit_codes(codes), failures, plots=analyze != '2')
    return verdict.finish(end)


def config(argv: List[str]) -> int:
    """``config PROG CONFIG``: ``FOLLOWERS DURATION`` (followers as a comma list, ``-`` for
    none); a bad config is one line and exit 2."""
    prog, path = argv
    try:
        scenario = load_scenario(path)
    except ParameterError as exc:
        print(f'{prog}: invalid config: {exc}', file=sys.stderr)
        return 2
    print(','.join(scenario.follower_names) or '-', scenario.duration)
    return 0


def probability(argv: List[str]) -> int:
    """``probability P``: exit 0 when P is in [0, 1), and prints 1 when it is > 0."""
    try:
        value = netns.probability(argv[0])
    except ValueError:
        return 1
    print(int(value > 0))
    return 0


def positive(argv: List[str]) -> int:
    """``positive S``: exit 0 when S is a finite number > 0."""
    try:
        positive_seconds('', argv[0])
    except RequestError:
        return 1
    return 0


def dropped(argv: List[str]) -> int:
    """``dropped NAMESPACE DROPPED RECEIVED``."""
    print(netns.dropped_line(*argv[:3]))
    return 0


def netns_verdict(argv: List[str]) -> int:
    """``netns-verdict CHECKER_SUMMARY REPORT_SUMMARY FOLLOWERS RUN``."""
    ok, lines = netns.run_verdict_files(Path(argv[0]), Path(argv[1]), argv[2], argv[3])
    for line in lines:
        print(line)
    return 0 if ok else 1
