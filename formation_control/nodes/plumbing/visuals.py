"""What a run shows in RViz or Foxglove: TF (REP-105), the markers of the formation, thinned
robot paths. Message builders only; the nodes decide when to publish.

- ``/tf``: ``<robot>/odom -> <robot>/base_link`` at every odometry stamp (robot_sim), equal to
  the odometry pose; ``world -> leader/base_link`` (virtual_leader).
- ``/tf_static`` (transient local): ``world -> <robot>/odom`` from each follower's
  ``odom_origin`` (follower_controller).
- ``/formation/markers`` (visualization_msgs/MarkerArray, checker): slots, formation polygon,
  leader, each robot's body to scale, every w_max violation where it happened.
- ``/<robot>/path`` (nav_msgs/Path, robot_sim): every ``PATH_EVERY``-th pose, the last
  ``PATH_LENGTH``, every ``PATH_PERIOD`` steps.
"""
from __future__ import annotations

import math
from typing import Any, Iterable, List, Optional, Sequence, Tuple

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Point, PoseStamped, TransformStamped
from nav_msgs.msg import Path
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import ColorRGBA
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from formation_control.core.pose import Pose
from formation_control.presentation.colours import LEADER_COLOUR, PALETTE as PALETTE_RGB
from formation_control.core.inputs.stamps import to_ns, yaw_quaternion
from formation_control.nodes.plumbing.cdr_writers import PathWriter
from formation_control.nodes.plumbing.messages import time_msg

#: /tf as tf2's broadcaster offers it: reliable, keep last 100, volatile.
TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
#: /tf_static as tf2's static broadcaster offers it: reliable, transient local, depth 1.
TF_STATIC_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /tf_static as one listener of many static broadcasters (a follower learning every other
#: robot's odom frame): transient local, deep enough for one latched message per publisher.
TF_STATIC_LISTEN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                                  reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: A robot path keeps every PATH_EVERY-th pose, the last PATH_LENGTH of them (100 s at
#: tau = 0.01 s): serialising a Path costs about 5 us a pose in the robot's own control loop,
#: so it stays short.
PATH_EVERY = 20
PATH_LENGTH = 500
#: robot_sim publishes its path every PATH_PERIOD steps (2 s at tau = 0.01 s).
PATH_PERIOD = 200


def transform(parent: str, child: str, stamp: TimeMsg, x: float, y: float,
              yaw: float) -> TransformStamped:
    """``parent -> child``: the planar pose (x, y [m], yaw [rad]) of ``child`` in ``parent``."""
    out = TransformStamped()
    out.header.stamp = stamp
    out.header.frame_id = parent
    out.child_frame_id = child
    out.transform.translation.x = float(x)
    out.transform.translation.y = float(y)
    out.transform.rotation.z, out.transform.rotation.w = yaw_quaternion(yaw)
    return out


def tf_message(transforms: Iterable[TransformStamped]) -> TFMessage:
    """A tf2_msgs/TFMessage of ``transforms``."""
    return TFMessage(transforms=list(transforms))


class PathBuffer:
    """The thinned path of one robot (see PATH_EVERY, PATH_LENGTH)."""

    def __init__(self, frame: str) -> None:
        self.msg = Path()
        self.msg.header.frame_id = frame
        self.count = 0
        #: the kept poses as (stamp [ns], x, y, qz, qw), for :meth:`cdr`
        self.kept: List[Tuple[int, float, float, float, float]] = []
        self.writer = PathWriter(frame)

    def cdr(self) -> bytes:
        """The path as serialized bytes (the same content as ``msg``): rclpy serialises a path
        of 500 poses in 2.6 ms, this packs it in a tenth of that."""
        stamp = self.msg.header.stamp
        return self.writer.encode(to_ns(stamp.sec, stamp.nanosec), self.kept)

    def add_at(self, ns: int, x: float, y: float, yaw: float) -> None:
        """Offer one pose stamped ``ns`` [ns]; every PATH_EVERY-th is kept."""
        if self.count % PATH_EVERY:
            self.count += 1
            return
        self.add(time_msg(ns), x, y, yaw)

    def add(self, stamp: TimeMsg, x: float, y: float, yaw: float) -> None:
        """Offer one pose; every PATH_EVERY-th is kept."""
        self.count += 1
        if (self.count - 1) % PATH_EVERY:
            return
        pose = PoseStamped()
        pose.header.stamp = stamp
        pose.header.frame_id = self.msg.header.frame_id
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.z, pose.pose.orientation.w = yaw_quaternion(yaw)
        self.msg.poses.append(pose)
        o = pose.pose.orientation
        self.kept.append((to_ns(stamp.sec, stamp.nanosec), pose.pose.position.x,
                          pose.pose.position.y, o.z, o.w))
        if len(self.msg.poses) > PATH_LENGTH:
            del self.msg.poses[:len(self.msg.poses) - PATH_LENGTH]
            del self.kept[:len(self.kept) - PATH_LENGTH]
        self.msg.header.stamp = stamp


def _color(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=r, g=g, b=b, a=a)


#: Followers in config order take the colours the figures of ``analyze`` give the same robots
#: (:mod:`formation_control.presentation.colours`); the leader is dark grey.
PALETTE = PALETTE_RGB
LEADER_COLOR = LEADER_COLOUR
VIOLATION_COLOR = (1.0, 0.0, 0.0)


def _new_marker(ns: str, marker_id: int, kind: int, stamp: TimeMsg, frame: str) -> Marker:
    m = Marker()
    m.header.stamp = stamp
    m.header.frame_id = frame
    m.ns = ns
    m.id = marker_id
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.frame_locked = False
    m.lifetime = Duration(seconds=0).to_msg()
    return m


def formation_markers(stamp: TimeMsg, frame: str, leader: Pose,
                      slots: Sequence[Tuple[float, float]], robots: Sequence[Tuple[str, Pose]],
                      body_diameter: float,
                      violations: Sequence[Tuple[str, float, float, float]],
                      reuse: Optional[MarkerArray] = None) -> MarkerArray:
    """The markers of one instant: ``slots`` (goal points [m], follower order), the formation
    polygon through them, the ``leader`` pose, each robot's body (a disc of ``body_diameter``
    [m], to scale, with a heading arrow) and every violation (robot, x, y, peak |omega|).

    ``reuse``: an array this function returned before for the same frame, robots with a pose,
    number of slots and violations; its markers are filled in again instead of built (building
    ~25 Marker objects took 2.4 ms of a lockstep step every ``markers_every`` steps)."""
    out: List[Marker] = []
    pool = iter(reuse.markers) if reuse is not None else None

    def _marker(ns: str, marker_id: int, kind: int, stamp: TimeMsg, frame: str) -> Marker:
        if pool is None:
            return _new_marker(ns, marker_id, kind, stamp, frame)
        m = next(pool)                  # the same ns, id, type and frame as when built
        m.header.stamp = stamp
        return m

    polygon = _marker('formation', 0, Marker.LINE_STRIP, stamp, frame)
    polygon.scale.x = 0.02
    polygon.color = _color(0.3, 0.3, 0.3, 0.6)
    polygon.points = [Point(x=float(x), y=float(y)) for x, y in list(slots) + list(slots[:1])]
    out.append(polygon)
    for i, (x, y) in enumerate(slots):
        slot = _marker('slots', i, Marker.SPHERE, stamp, frame)
        slot.pose.position.x, slot.pose.position.y = float(x), float(y)
        slot.scale.x = slot.scale.y = slot.scale.z = 0.5 * body_diameter
        slot.color = _color(*PALETTE[i % len(PALETTE)], 0.35)
        out.append(slot)
    lead = _marker('leader', 0, Marker.ARROW, stamp, frame)
    lead.pose.position.x, lead.pose.position.y = leader[0], leader[1]
    lead.pose.orientation.z, lead.pose.orientation.w = yaw_quaternion(leader[2])
    lead.scale.x, lead.scale.y, lead.scale.z = 3.0 * body_diameter, body_diameter, body_diameter
    lead.color = _color(*LEADER_COLOR)
    out.append(lead)
    for i, (name, (x, y, yaw)) in enumerate(robots):
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        body = _marker('bodies', i, Marker.CYLINDER, stamp, frame)
        body.pose.position.x, body.pose.position.y = x, y
        body.scale.x = body.scale.y = body_diameter
        body.scale.z = 0.3 * body_diameter
        body.color = _color(*PALETTE[i % len(PALETTE)], 0.9)
        out.append(body)
        heading = _marker('headings', i, Marker.ARROW, stamp, frame)
        heading.pose.position.x, heading.pose.position.y = x, y
        heading.pose.orientation.z, heading.pose.orientation.w = yaw_quaternion(yaw)
        heading.scale.x, heading.scale.y = body_diameter, 0.2 * body_diameter
        heading.scale.z = 0.2 * body_diameter
        heading.color = _color(0.1, 0.1, 0.1)
        out.append(heading)
        label = _marker('names', i, Marker.TEXT_VIEW_FACING, stamp, frame)
        label.pose.position.x, label.pose.position.y = x, y + body_diameter
        label.scale.z = body_diameter
        label.color = _color(0.1, 0.1, 0.1)
        label.text = name
        out.append(label)
    for k, (name, x, y, peak) in enumerate(violations):
        mark = _marker('violations', k, Marker.SPHERE, stamp, frame)
        mark.pose.position.x, mark.pose.position.y = float(x), float(y)
        mark.scale.x = mark.scale.y = mark.scale.z = 1.5 * body_diameter
        mark.color = _color(*VIOLATION_COLOR, 0.8)
        mark.text = f'{name}: |omega_cmd| = {peak:.3g} rad/s'
        out.append(mark)
    return reuse if reuse is not None else MarkerArray(markers=out)


class MarkerCache:
    """:func:`formation_markers`, its array built once and then filled in again: the same
    messages at a fraction of the cost. Built anew whenever what the array holds changes (the
    frame, the robots with a finite pose, the number of slots or violations)."""

    def __init__(self) -> None:
        self.array: Optional[MarkerArray] = None
        self.key: Optional[Tuple[Any, ...]] = None

    def markers(self, stamp: TimeMsg, frame: str, leader: Pose,
                slots: Sequence[Tuple[float, float]], robots: Sequence[Tuple[str, Pose]],
                body_diameter: float,
                violations: Sequence[Tuple[str, float, float, float]]) -> MarkerArray:
        """What ``formation_markers`` with the same arguments returns."""
        shown = tuple(name for name, (x, y, _) in robots
                      if math.isfinite(x) and math.isfinite(y))
        key = (frame, len(slots), shown, len(violations), body_diameter)
        reuse = self.array if key == self.key else None
        self.array = formation_markers(stamp, frame, leader, slots, robots, body_diameter,
                                       violations, reuse)
        self.key = key
        return self.array
