"""The nodes' option tables (formation_control.core.options): the one check every value goes
through, and what --help and docs/reference.md are made of. No ROS graph."""
import math

import pytest

from formation_control.core.config.errors import ParameterError
from formation_control.core.config.schema import checked, help_text, Option
from formation_control.core.options.option_tables import (FOLLOWER_CONTROLLER, markdown_table,
                                                          NODE_OPTIONS, PROCESS, RECORDER, REPLAY,
                                                          ROBOT_SIM, rows, TABLES)


def _option(table, name):
    return next(o for o in table if o.name == name)


SLOT_RADIUS = _option(FOLLOWER_CONTROLLER, 'slot_radius')
SLOT_ANGLE = _option(FOLLOWER_CONTROLLER, 'slot_angle')
SLOT_OFFSET = _option(FOLLOWER_CONTROLLER, 'slot_offset')
TIMEOUT = _option(ROBOT_SIM, 'cmd_vel_timeout')
TF_EVERY = _option(ROBOT_SIM, 'tf_every')


@pytest.mark.parametrize('option, value, expected', [
    (TIMEOUT, 2, 2.0),                       # an integer for a double, as a user writes it
    (TIMEOUT, 0.25, 0.25),
    (TF_EVERY, 3, 3),
    (SLOT_OFFSET, [0, 2], [0.0, 2.0]),
    (SLOT_RADIUS, None, None),               # unset: the config's slot
    (_option(ROBOT_SIM, 'cmd_vel_source'), 'any', 'any'),
    (_option(RECORDER, 'topics'), ['/a', '', '/b'], ['/a', '/b']),
])
def test_accepted(option, value, expected):
    result = checked(option, value)
    assert result == expected and type(result) is type(expected)


@pytest.mark.parametrize('option, value, words', [
    (SLOT_RADIUS, -1.0, 'must be in [0, 1e6] m'),
    (SLOT_RADIUS, math.nan, 'must be in'),
    (SLOT_RADIUS, 'wide', 'must be a number'),
    (SLOT_ANGLE, 100.0, '[-4 pi, 4 pi] rad'),
    (SLOT_OFFSET, [1.0, 2.0, 3.0], 'must be 2 numbers (m)'),
    (SLOT_OFFSET, [1.0, math.inf], 'finite'),
    (TIMEOUT, True, 'must be a number'),     # a bool is no number
    (TIMEOUT, -0.5, 'must be in [0, 3600] s'),
    (TF_EVERY, 2.5, 'must be an integer'),
    (TF_EVERY, 0, 'must be in [1, 100000]'),
    (_option(ROBOT_SIM, 'cmd_vel_source'), 'every', 'must be one of answer, any'),
    (_option(ROBOT_SIM, 'cmd_vel_stamped'), 'yes', 'must be true or false'),
    (_option(RECORDER, 'output'), '', 'name the bag directory'),
    (_option(RECORDER, 'regex'), '(', 'not a regular expression'),
    (_option(REPLAY, 'topics_regex'), 5, 'must be a string'),
    (_option(RECORDER, 'topics'), ['/a', 3], 'list of strings'),
])
def test_refused_with_the_name_the_value_and_the_rule(option, value, words):
    with pytest.raises(ParameterError) as info:
        checked(option, value)
    assert str(info.value).startswith(f'{option.name} = ')
    assert words in str(info.value)


def test_a_table_default_must_pass_its_own_rules():
    with pytest.raises(ParameterError, match='must be in'):
        Option('bad', 'double', 5.0, 'out of its range', minimum=0.0, maximum=1.0)
    with pytest.raises(AssertionError):
        Option('bad', 'float', 5.0, 'no such kind')


def test_every_option_is_in_one_row_of_the_readme_table():
    names = [option.name for _, option in rows()]
    assert set(names) == NODE_OPTIONS
    table = markdown_table()
    for nodes, option in rows():
        assert f'| {nodes} | `{option.name}` |' in table
    # a shared option is one row naming every node that declares it
    qos = dict((o.name, n) for n, o in rows())['qos_deadline']
    assert qos == ('virtual_leader, leader_relay, robot_sim, follower_controller, checker, '
                   'replay')
    assert '\\|theta_d_hat\\|' in table                  # a | in a cell is escaped
    # shown as written: no emphasis from /robot*/*, no HTML tag swallowing <robot>
    assert '/robot\\*/\\*' in table and '/&lt;robot&gt;/formation_error' in table
    assert '<robot>' not in table


def test_help_lists_every_option_with_default_and_values():
    text = help_text(FOLLOWER_CONTROLLER + PROCESS)
    for option in FOLLOWER_CONTROLLER + PROCESS:
        assert f'  {option.name} (' in text
    assert 'leader_timeout (double, default 0.5 s; [0, 3600] s)' in text
    assert 'slot_radius (double, default from the config; [0, 1e6] m; settable at run time)' \
        in text


def test_tables_name_each_option_once_per_node():
    for node, table in TABLES.items():
        names = [option.name for option in table]
        assert len(names) == len(set(names)), node
