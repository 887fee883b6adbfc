"""Property-based fuzzing (hypothesis, pinned): the CDR readers, the config validator and the
bag reader on generated hostile input refuse cleanly or take the input, never anything else.
Examples are few and derandomized: a bounded, reproducible part of the unit tier."""
import math
import struct

from hypothesis import given, HealthCheck, settings, strategies as st

from formation_control.bag.reader import read_bag
from formation_control.bag.writer import BagWriter
from formation_control.core.config.errors import ParameterError
from formation_control.core.config.parser import (read_params_text, SCHEMA,
                                                  scenario_from_parameters)
from formation_control.nodes.plumbing.cdr_readers import (NotAMessage, odometry_pose, pose_stamped,
                                                          twist_stamped)
from messages import odometry_cdr

FUZZ = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(-2**63, 2**63), st.sampled_from([0.0, -0.0, 1e308, -1e308]))
VALUES = st.one_of(NUMBERS, st.text(max_size=20), st.booleans(), st.none(),
                   st.lists(NUMBERS, max_size=6), st.lists(st.text(max_size=5), max_size=4))


@FUZZ
@given(st.binary(max_size=300))
def test_cdr_readers_read_or_refuse_any_bytes(data):
    for read in (odometry_pose, pose_stamped, twist_stamped):
        try:
            value = read(data)
        except NotAMessage:
            continue
        assert isinstance(value[0], int)


@FUZZ
@given(st.dictionaries(st.sampled_from([s.name for s in SCHEMA]), VALUES, max_size=12))
def test_the_validator_gives_a_scenario_or_one_parameter_error(params):
    try:
        scenario = scenario_from_parameters(params)
    except ParameterError as exc:
        assert '\n' not in str(exc) and len(str(exc)) < 2000
        return
    assert scenario.controller.sample_time > 0 and math.isfinite(scenario.duration)


@FUZZ
@given(st.text(max_size=400))
def test_any_params_text_is_read_or_refused(text):
    try:
        read_params_text(text, 'fuzz.yaml')
    except ParameterError:
        pass


def _odometry(stamp, x, y, q):
    return odometry_cdr(0, x, y, q, sec=stamp[0], nanosec=stamp[1])


STAMPS = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))
POSES = st.tuples(STAMPS, NUMBERS.map(float), NUMBERS.map(float),
                  st.tuples(*[NUMBERS.map(float)] * 4))


@FUZZ
@given(st.lists(st.one_of(POSES.map(lambda p: _odometry(*p)), st.binary(max_size=80)),
                min_size=1, max_size=40))
def test_a_bag_of_hostile_odometry_is_read_and_every_message_accounted_for(tmp_path_factory,
                                                                           messages):
    path = tmp_path_factory.mktemp('fuzz') / 'bag'
    writer = BagWriter(path, compression='none', chunk_size=1 << 14)
    writer.add_topic('/r1/odom', 'nav_msgs/msg/Odometry')
    for k, data in enumerate(messages):
        writer.write('/r1/odom', k, data)
    writer.close()
    bag = read_bag(path)
    kept = bag.robots['r1'].t.size if 'r1' in bag.robots else 0
    refused = sum(bag.refused.get('/r1/odom', {}).values())
    assert kept + refused + bag.repeated.get('/r1/odom', 0) == len(messages)
    if kept:
        track = bag.robots['r1']
        assert all(math.isfinite(v) for v in track.x) and (track.t[1:] > track.t[:-1]).all()


def test_the_fuzzer_reaches_the_fast_path():
    """A well-formed message passes the readers (the properties above are not vacuous)."""
    data = _odometry((1, 2), 3.0, 4.0, (0.0, 0.0, 0.0, 1.0))
    assert odometry_pose(data)[:3] == (1_000_000_002, 3.0, 4.0)
    assert struct.unpack_from('<i', data, 4)[0] == 1
