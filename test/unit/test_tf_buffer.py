"""The core TF buffer: composition, inversion, interpolation, chains, stale and missing edges."""
import math

import pytest
from hypothesis import given, settings, strategies as st
from numpy.testing import assert_allclose

from formation_control.core.inputs.tf_buffer import (CACHE_NS, IDENTITY, interpolate, Transform,
                                                     transform_of, TransformBuffer,
                                                     TransformUnavailable)

S = 1_000_000_000
TIMEOUT = S // 2


def _roll(angle, x=0.0, y=0.0, z=0.0):
    return Transform(x, y, z, math.sin(angle / 2), 0.0, 0.0, math.cos(angle / 2))


def test_planar_transforms_compose_as_poses_do():
    a = Transform.planar(1.0, 2.0, math.pi / 2)
    b = Transform.planar(3.0, 0.0, 0.5)
    assert_allclose(a.then(b).pose(), (1.0, 5.0, math.pi / 2 + 0.5), atol=1e-12)
    assert_allclose(a.then(a.inverse()), IDENTITY, atol=1e-12)


def test_a_rolled_frame_turns_its_childs_offset():
    # a frame rolled by 90 degrees about x: the child's +y lies along the parent's +z
    rolled = _roll(math.pi / 2)
    child = Transform(0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    assert_allclose(rolled.then(child)[:3], (0.0, 0.0, 1.0), atol=1e-12)


ANGLES = st.floats(-math.pi, math.pi)
COORDS = st.floats(-100.0, 100.0)


@settings(max_examples=50, deadline=None, derandomize=True, database=None)
@given(COORDS, COORDS, COORDS, ANGLES, ANGLES)
def test_a_transform_then_its_inverse_is_the_identity(x, y, z, yaw, roll):
    t = Transform.planar(x, y, yaw).then(_roll(roll, 0.0, 0.0, z))
    assert_allclose(t.then(t.inverse()), IDENTITY, atol=1e-9)
    assert_allclose(t.inverse().then(t), IDENTITY, atol=1e-9)


def test_interpolation_halfway_turns_halfway_and_the_short_way():
    a, b = Transform.planar(0.0, 0.0, 0.2), Transform.planar(2.0, 4.0, 0.6)
    assert_allclose(interpolate(a, b, 0.5).pose(), (1.0, 2.0, 0.4), atol=1e-12)
    near_pi = interpolate(Transform.planar(0, 0, 3.0), Transform.planar(0, 0, -3.0), 0.5)
    assert abs(abs(near_pi.pose()[2]) - math.pi) < 1e-9


def test_message_fields_are_checked_and_normalised():
    assert transform_of(0, 0, 0, 0, 0, 0, 1.05) == Transform(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    assert transform_of(math.nan, 0, 0, 0, 0, 0, 1) is None
    assert transform_of(0, 0, 0, 0, 0, 0, 0) is None


def _localised_robot():
    """map -> tb1/odom (localisation) -> tb1/base_footprint (odometry) -> tb1/base_link."""
    tf = TransformBuffer()
    tf.add('map', 'tb1/odom', 1 * S, Transform.planar(1.0, 0.0, 0.0))
    tf.add('map', 'tb1/odom', 2 * S, Transform.planar(2.0, 0.0, 0.0))
    tf.add('tb1/odom', 'tb1/base_footprint', 1 * S, Transform.planar(0.0, 1.0, math.pi / 2))
    tf.add('tb1/odom', 'tb1/base_footprint', 2 * S, Transform.planar(0.0, 2.0, math.pi / 2))
    tf.add('tb1/base_footprint', 'tb1/base_link', 0, Transform(0.1, 0, 0.05, 0, 0, 0, 1),
           static=True)
    return tf


def test_a_chain_is_composed_and_interpolated_at_the_stamp():
    tf = _localised_robot()
    pose = tf.lookup('map', 'tb1/base_link', 3 * S // 2, TIMEOUT).pose()
    # odom at x = 1.5; the robot at (0, 1.5) in odom facing +y; base_link 0.1 m ahead
    assert_allclose(pose, (1.5, 1.6, math.pi / 2), atol=1e-12)
    # and the other way: map in the robot's frame
    inverse = tf.lookup('tb1/base_link', 'map', 3 * S // 2, TIMEOUT)
    assert_allclose(inverse.then(tf.lookup('map', 'tb1/base_link', 3 * S // 2, TIMEOUT)),
                    IDENTITY, atol=1e-12)


def test_between_two_robots_through_their_common_parent():
    tf = _localised_robot()
    tf.add('map', 'tb2/base_link', 1 * S, Transform.planar(5.0, 5.0, 0.0))
    tf.add('map', 'tb2/base_link', 2 * S, Transform.planar(5.0, 5.0, 0.0))
    seen = tf.lookup('tb1/base_link', 'tb2/base_link', 2 * S, TIMEOUT).pose()
    # tb1/base_link at (2, 2.1) facing +y: tb2 is 2.9 ahead and 3 to its right
    assert_allclose(seen, (2.9, -3.0, -math.pi / 2), atol=1e-12)


def test_a_sample_within_the_timeout_holds_beyond_it_the_edge_is_stale():
    tf = _localised_robot()
    tf.add('tb1/odom', 'tb1/base_footprint', 3 * S, Transform.planar(0.0, 3.0, math.pi / 2))
    held = tf.lookup('map', 'tb1/base_footprint', 2 * S + TIMEOUT, TIMEOUT).pose()
    assert_allclose(held, (2.0, 2.5, math.pi / 2), atol=1e-12)
    with pytest.raises(TransformUnavailable, match=r'map -> tb1/odom is 0\.800 s from'):
        tf.lookup('map', 'tb1/base_footprint', 2 * S + 8 * S // 10, TIMEOUT)
    with pytest.raises(TransformUnavailable, match='map -> tb1/odom'):
        tf.lookup('map', 'tb1/base_footprint', 0, TIMEOUT)     # before every sample


def test_a_missing_chain_names_both_trees():
    tf = _localised_robot()
    tf.add('world', 'tb3/odom', 0, IDENTITY, static=True)
    with pytest.raises(TransformUnavailable, match='tb3/odom hangs from world, map from map'):
        tf.lookup('map', 'tb3/odom', S, TIMEOUT)
    with pytest.raises(TransformUnavailable, match='no chain'):
        tf.lookup('map', 'nobody', S, TIMEOUT)


def test_loops_self_parents_and_nameless_frames_are_refused_and_a_child_can_move():
    tf = _localised_robot()
    assert 'loop' in tf.add('tb1/base_link', 'map', S, IDENTITY)
    assert 'own parent' in tf.add('a', 'a', S, IDENTITY)
    assert tf.add('', 'a', S, IDENTITY) is not None
    assert tf.add('/world', '/map', 0, IDENTITY, static=True) is None    # leading '/' dropped
    assert_allclose(tf.lookup('world', 'tb1/odom', S, TIMEOUT).pose(), (1.0, 0.0, 0.0))
    assert tf.add('world', 'tb1/odom', 0, Transform.planar(7.0, 0.0, 0.0), static=True) is None
    assert_allclose(tf.lookup('map', 'tb1/odom', 5 * S, TIMEOUT).pose(), (7.0, 0.0, 0.0))


def test_old_samples_are_dropped_behind_the_newest():
    tf = TransformBuffer()
    for k in range(30):
        tf.add('map', 'odom', k * S, Transform.planar(float(k), 0.0, 0.0))
    edge = tf.edges['odom']
    assert edge.stamps[0] == 29 * S - CACHE_NS and len(edge.stamps) == 11
    tf.add('map', 'odom', 29 * S, Transform.planar(-1.0, 0.0, 0.0))       # replaces
    assert len(edge.stamps) == 11 and edge.values[-1].x == -1.0


def test_a_frame_pattern_names_each_robots_frame():
    from formation_control.core.inputs.tf_buffer import robot_frame
    assert robot_frame('{robot}/base_link', 'tb2') == 'tb2/base_link'
    assert robot_frame('tb1/base_footprint', 'tb1', own='tb1') == 'tb1/base_footprint'
    assert robot_frame('tb1/base_footprint', 'tb2', own='tb1') == 'tb2/base_footprint'
    assert robot_frame('/base_footprint', 'tb1', own='tb1') == 'base_footprint'
    assert robot_frame('base_footprint', 'alpha') == 'alpha/base_footprint'


def _tf_message_transform(parent, child, sec, x, qw=1.0):
    from types import SimpleNamespace as NS
    return NS(header=NS(frame_id=parent, stamp=NS(sec=sec, nanosec=0)), child_frame_id=child,
              transform=NS(translation=NS(x=x, y=0.0, z=0.0),
                           rotation=NS(x=0.0, y=0.0, z=0.0, w=qw)))


def test_a_tf_message_is_taken_transform_by_transform():
    tf = TransformBuffer()
    taken, problems = tf.add_message([_tf_message_transform('map', 'odom', 1, 1.0),
                                      _tf_message_transform('map', 'bad', 1, math.nan),
                                      _tf_message_transform('map', 'zero', 1, 0.0, qw=0.0),
                                      _tf_message_transform('map', 'early', -1, 0.0)])
    assert taken == [('odom', S)] and len(problems) == 3
    assert tf.add_message([_tf_message_transform('/map', 'base', 0, 0.0)], static=True) == (
        [], [])


def test_odometry_joins_the_tree_unless_tf_says_otherwise():
    tf = TransformBuffer()
    tf.add_odometry('tb1/odom', 'tb1/base_footprint', S, 1.0, 0.0, 0.0)
    assert tf.edges['tb1/base_footprint'].parent == 'tb1/odom'
    tf.add('other', 'tb1/base_footprint', 2 * S, IDENTITY)          # /tf: another parent
    tf.add_odometry('tb1/odom', 'tb1/base_footprint', 3 * S, 5.0, 0.0, 0.0)
    assert tf.edges['tb1/base_footprint'].parent == 'other'
    tf.add('tb1/odom', 'fixed', 0, IDENTITY, static=True)
    tf.add_odometry('tb1/odom', 'fixed', S, 5.0, 0.0, 0.0)
    assert tf.edges['fixed'].static and tf.edges['fixed'].values == [IDENTITY]
    tf.add_odometry('', 'nameless', S, 0.0, 0.0, 0.0)
    assert 'nameless' not in tf.edges


def test_a_chain_of_100_000_frames_is_bounded_not_walked_quadratically():
    """A 1e5-frame chain on /tf: every edge walked the chain above it (5e9 steps). Depth and
    size are bounded, what is refused is said, and it all takes under a second."""
    import time
    from formation_control.core.inputs.tf_buffer import MAX_DEPTH, MAX_FRAMES, Transform
    buffer = TransformBuffer()
    start = time.process_time()
    problems = [buffer.add(f'f{k}', f'f{k + 1}', 0, Transform.planar(1.0, 0.0, 0.0))
                for k in range(100_000)]
    assert time.process_time() - start < 5.0
    assert len(buffer.edges) == MAX_FRAMES
    assert f'f{MAX_DEPTH} would hang {MAX_DEPTH} or more frames deep' in problems[MAX_DEPTH - 1]
    assert any(p and 'holds 10000 frames already' in p for p in problems)
    assert buffer.lookup('f0', 'f200', 0, 0).x == 200.0
