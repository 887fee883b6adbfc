"""The params-file parser: the examples, defaults and clear errors."""
import math
import re
import textwrap

import pytest
from numpy.testing import assert_allclose

from formation_control.core.config.parser import load_scenario, read_params_file
from formation_control.core.config.errors import ParameterError


def write(tmp_path, body):
    path = tmp_path / 'c.yaml'
    path.write_text(textwrap.dedent(body))
    return path


BASE = """
/**:
  ros__parameters:
    robot: {wheel_radius: 0.02, wheel_base: 0.09, max_wheel_speed: 52}
    controller: {eta_v: 10, eta_omega: 10, sample_time: 0.01, epsilon: 0.1, omega_margin: 7.9}
    trajectory: {type: circle, radius: 10.0, period: 200.0}
"""


def test_examples_load(example1, example2, example3):
    assert example1.formation is None and example1.leader_initial_pose == (0.0, -1.0, 0.5)
    assert example2.follower_names == ('robot1', 'robot2', 'robot3', 'robot4', 'robot5')
    assert_allclose([s.angle for s in example2.formation.slots],
                    [2 * math.pi * i / 5 for i in range(5)])
    assert example3.formation.size == 4.0 and example3.duration == 360.0


def test_defaults(tmp_path):
    sc = load_scenario(write(tmp_path, BASE))
    assert_allclose(sc.robot.v_max, 0.52)
    assert sc.duration == 200.0                       # one period of x_d
    assert sc.feasibility.delta_theta == 0.99 and sc.feasibility.zeta == 0.01
    assert sc.leader_initial_pose == (10.0, 0.0, 1.57)         # filled in: [x_d(0), y_d(0), 1.57]


def test_offsets_formation_and_default_poses(tmp_path):
    sc = load_scenario(write(tmp_path, BASE + "    formation: {offsets: [1.0, 0.0, 0.0, 1.0]}\n"))
    assert sc.follower_names == ('robot1', 'robot2')
    # default start: on the slot around the leader start (10, 0, 1.57)
    x, y, th = sc.formation.initial_poses[0]
    assert_allclose((x, y, th), (10 + math.cos(1.57), math.sin(1.57), 1.57))


@pytest.mark.parametrize('extra, name', [
    ("    duration: -1.0\n", 'duration'),
    ("    formation: {radius: 2.0}\n", 'formation.angles'),
    ("    formation: {radius: 2.0, angles: [0.0], offsets: [1.0, 0.0]}\n", 'formation.offsets'),
    ("    formation: {radius: 2.0, angles: [0.0, 1.0], followers: [a]}\n", 'formation.angles'),
    ("    leader: {initial_pose: [1.0, 2.0]}\n", 'leader.initial_pose'),
    ("    feasibility: {zeta: 1.5}\n", 'feasibility.zeta'),
])
def test_errors_name_the_parameter(tmp_path, extra, name):
    with pytest.raises(ParameterError) as info:
        load_scenario(write(tmp_path, BASE + extra))
    assert info.value.name == name
    assert name in str(info.value)


def test_missing_required(tmp_path):
    body = BASE.replace('wheel_base: 0.09, ', '')
    with pytest.raises(ParameterError, match='robot.wheel_base.*required'):
        load_scenario(write(tmp_path, body))


def test_unknown_key_in_section_refused(tmp_path):
    body = BASE.replace('eta_v: 10', 'eta_vv: 10')
    with pytest.raises(ParameterError, match='controller.eta_vv.*not a known'):
        load_scenario(write(tmp_path, body))


def test_wheel_limit_rule(tmp_path):
    body = BASE.replace('max_wheel_speed: 52', 'max_wheel_speed: 52, max_linear_speed: 0.6')
    with pytest.raises(ParameterError, match='max_linear_speed.*wheel limit'):
        load_scenario(write(tmp_path, body))


def test_not_a_params_file(tmp_path):
    with pytest.raises(ParameterError, match='ros__parameters'):
        read_params_file(write(tmp_path, "robot: {wheel_radius: 1}\n"))
    with pytest.raises(ParameterError, match='not valid YAML'):
        read_params_file(write(tmp_path, "a: [\n"))


def test_readme_layout_names_every_module(root):
    """The Layout section of docs/design.md lists every module of the package."""
    text = (root / 'docs' / 'design.md').read_text()
    layout = text[text.index('## Layout'):text.index('## ', text.index('## Layout') + 3)]
    words = set(re.findall(r'[A-Za-z_][A-Za-z0-9_]*', layout))
    modules = (root / 'formation_control').rglob('*.py')
    missing = sorted(f'{p.parent.name}/{p.stem}' for p in modules
                     if p.stem != '__init__' and p.stem not in words)
    assert not missing, missing


def test_readme_option_table_is_the_generated_one(root):
    """The node option table of docs/reference.md is what the nodes' option tables make of it
    (``scripts/option_table.py`` writes it): no option missing, none left over, the same
    defaults and ranges."""
    from formation_control.core.options.option_tables import markdown_table
    text = (root / 'docs' / 'reference.md').read_text()
    begin, end = '<!-- node options: begin -->\n', '<!-- node options: end -->\n'
    table = text[text.index(begin) + len(begin):text.index(end)]
    assert table == markdown_table(), 'stale: run scripts/option_table.py'


def test_readme_is_short_and_every_link_and_picture_is_there(root):
    """The README stays a newcomer's page (at most 350 lines): the reference lives in docs/,
    and every relative link and image of the README and the docs pages exists."""
    readme = root / 'README.md'
    assert len(readme.read_text().splitlines()) <= 350
    pages = [readme] + sorted((root / 'docs').glob('*.md'))
    for page in pages:
        for target in re.findall(r'\]\(([^)#\s]+)(?:#[^)]*)?\)', page.read_text()):
            if '://' in target:
                continue
            assert (page.parent / target).exists(), f'{page.name}: {target}'
    linked = set(re.findall(r'\]\(docs/([^)#]+\.md)', readme.read_text()))
    assert linked == {p.name for p in pages[1:]}, linked


def test_one_pose_type_for_the_package(root):
    """(x, y, theta) is core.pose.Pose everywhere: no module defines a pose alias of its own."""
    package = root / 'formation_control'
    own = [str(p.relative_to(package)) for p in sorted(package.rglob('*.py'))
           if p.name != 'pose.py' and re.search(r'(?m)^Pose\s*=', p.read_text())]
    assert not own, own


def test_run_formation_has_one_synopsis_and_the_docs_use_it(root):
    """The synopsis of docs/running.md is the one ``run_formation.sh --help`` prints (its
    first lines, up to the blank one), and no other page spells the options out again."""
    import subprocess
    done = subprocess.run(['bash', str(root / 'scripts' / 'run_formation.sh'), '--help'],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    import textwrap
    synopsis = textwrap.dedent('\n'.join(lines[2:lines.index('', 2)])).strip()
    assert synopsis.startswith('scripts/run_formation.sh [CONFIG] [--lockstep]'), synopsis
    text = (root / 'docs' / 'running.md').read_text()
    begin = text.index('<!-- synopsis: begin')
    start = text.index('```\n', begin) + 4
    block = text[start:text.index('\n```', start)]
    assert block.strip() == synopsis
    pages = [root / 'README.md'] + sorted((root / 'docs').glob('*.md'))
    again = [p.name for p in pages for line in p.read_text().splitlines()
             if 'run_formation.sh [CONFIG] [--lockstep]' in line and p.name != 'running.md']
    assert again == []


def test_reference_config_table_is_the_generated_one(root):
    """The config table of docs/reference.md is the scenario schema's (scripts/option_table.py
    writes it): a key added, removed or given another range shows here at once."""
    from formation_control.core.config.scenario_keys import config_table, SCHEMA
    text = (root / 'docs' / 'reference.md').read_text()
    begin, end = '<!-- config keys: begin -->\n', '<!-- config keys: end -->'
    table = text[text.index(begin) + len(begin):text.index(end)]
    assert table == config_table(), 'stale: run scripts/option_table.py'
    assert all(f'| `{option.name}` |' in table for option in SCHEMA)
