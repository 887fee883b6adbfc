"""TF, markers, paths and the formation error in a lockstep Example 2 bag: what RViz or
Foxglove needs to place every robot (REP-105) and draw the formation."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from formation_control.bag.reader import iter_decoded
from formation_control.core.config.parser import load_scenario
from formation_control.core.control.slots import slot_goal
from conftest import EX2, LOCKSTEP_SECONDS

pytestmark = pytest.mark.untimed   # lockstep, refusals, CLIs: may share the machine

#: The states of each robot in the shared lockstep run (every 0.01 s, both ends).
STATES = round(100 * LOCKSTEP_SECONDS) + 1

ROOT = Path(__file__).resolve().parents[2]


def _messages(bag):
    out = {}
    for raw, msg in iter_decoded(bag):
        out.setdefault(raw.topic, []).append(msg)
    return out


@pytest.mark.xdist_group('example_runs')   # one worker builds the shared lockstep runs
def test_tf_equals_every_odometry_pose_and_static_frames_place_every_robot(ex2_run):
    proc, out, _ = ex2_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    msgs = _messages(out / 'bag')
    sc = load_scenario(EX2)
    tf = {}
    for m in msgs['/tf']:
        for t in m.transforms:
            key = (t.header.frame_id, t.child_frame_id, t.header.stamp.sec, t.header.stamp.nanosec)
            tf[key] = t.transform
    checked = 0
    for name in sc.follower_names:
        for odom in msgs[f'/{name}/odom']:
            t = tf[(f'{name}/odom', f'{name}/base_link', odom.header.stamp.sec,
                    odom.header.stamp.nanosec)]
            p, q = odom.pose.pose.position, odom.pose.pose.orientation
            assert (t.translation.x, t.translation.y) == (p.x, p.y)
            assert (t.rotation.z, t.rotation.w) == (q.z, q.w)
            checked += 1
    assert checked >= 5 * STATES
    for odom in msgs['/formation/leader/odom']:
        t = tf[('world', 'leader/base_link', odom.header.stamp.sec, odom.header.stamp.nanosec)]
        assert (t.translation.x, t.translation.y) == (odom.pose.pose.position.x,
                                                      odom.pose.pose.position.y)
    static = {(t.header.frame_id, t.child_frame_id): t.transform
              for m in msgs['/tf_static'] for t in m.transforms}
    for name in sc.follower_names:
        origin = static[('world', f'{name}/odom')]
        assert (origin.translation.x, origin.translation.y, origin.rotation.w) == (0, 0, 1)


def _stamp_of(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.mark.xdist_group('example_runs')   # one worker builds the shared lockstep runs
def test_markers_paths_and_formation_error(ex2_run):
    _, out, _ = ex2_run
    msgs = _messages(out / 'bag')
    sc = load_scenario(EX2)
    arrays = msgs['/formation/markers']
    assert len(arrays) >= STATES // 10            # every 10th leader state
    last = arrays[-1]
    by_ns = {}
    for m in last.markers:
        by_ns.setdefault(m.ns, []).append(m)
    assert len(by_ns['slots']) == len(by_ns['bodies']) == 5
    assert len(by_ns['formation'][0].points) == 6          # closed polygon
    assert all(m.header.frame_id == 'world' for m in last.markers)
    assert_allclose([m.scale.x for m in by_ns['bodies']], sc.robot.wheel_base)
    assert sorted(m.text for m in by_ns['names']) == sorted(sc.follower_names)
    # the slots are the slot goals of (36) around the leader at the markers' stamp
    stamp = (last.markers[0].header.stamp.sec, last.markers[0].header.stamp.nanosec)
    leader = next(o for o in msgs['/formation/leader/odom']
                  if (o.header.stamp.sec, o.header.stamp.nanosec) == stamp)
    yaw = 2 * math.atan2(leader.pose.pose.orientation.z, leader.pose.pose.orientation.w)
    for slot, marker in zip(sc.formation.slots, by_ns['slots']):
        gx, gy = slot_goal(leader.pose.pose.position.x, leader.pose.pose.position.y, yaw,
                           slot.radius, slot.angle)
        assert_allclose([marker.pose.position.x, marker.pose.position.y], [gx, gy], atol=1e-9)
    for name in sc.follower_names:
        path = msgs[f'/{name}/path'][-1]
        assert 100 <= len(path.poses) <= 126 and path.header.frame_id == f'{name}/odom'
        errors = msgs[f'/{name}/formation_error']
        assert len(errors) >= STATES // 10          # every errors_every = 10 states
        d = np.array([e.vector.z for e in errors])
        assert_allclose(d, np.hypot([e.vector.x for e in errors], [e.vector.y for e in errors]))
        assert d[-1] < d[0]                          # converging to its slot
        # lockstep: each error is e = B_des(t_k) - p(t_k), the leader pose and the robot's
        # odometry of the same stamp (an error never waits on a newer or older leader pose)
        leader_at = {_stamp_of(o): o.pose.pose for o in msgs['/formation/leader/odom']}
        own_at = {_stamp_of(o): o.pose.pose for o in msgs[f'/{name}/odom']}
        slot = sc.formation.slots[sc.follower_names.index(name)]
        for e in errors:
            lp, op = leader_at[_stamp_of(e)], own_at[_stamp_of(e)]
            lyaw = 2 * math.atan2(lp.orientation.z, lp.orientation.w)
            gx, gy = slot_goal(lp.position.x, lp.position.y, lyaw, slot.radius, slot.angle)
            assert_allclose([e.vector.x, e.vector.y], [gx - op.position.x, gy - op.position.y],
                            atol=1e-12)
        # one error per errors_every distinct states: t_0, t_10, ... on every run
        stamps = sorted(_stamp_of(e) for e in errors)
        assert stamps == [k * 100_000_000 for k in range(len(stamps))]
