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
from typing import Iterable, List, NamedTuple, Sequence, Tuple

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


#: Followers in config order take the colours the figures of ``analyze`` give the same robots
#: (:mod:`formation_control.presentation.colours`); the leader is dark grey.
PALETTE = PALETTE_RGB
LEADER_COLOR = LEADER_COLOUR
VIOLATION_COLOR = (1.0, 0.0, 0.0)


class MarkerSpec(NamedTuple):
    """One marker of the formation's array, as numbers: what :func:`formation_markers` turns
    into a Marker and :class:`~formation_control.nodes.plumbing.cdr_arrays.MarkerArrayWriter`
    packs into CDR bytes (action ADD, lifetime 0, in the array's frame)."""

    ns: str
    id: int
    kind: int                                   #: Marker.type
    x: float                                    #: pose.position [m]
    y: float
    qz: float                                   #: pose.orientation (a rotation about z)
    qw: float
    scale: Tuple[float, float, float]           #: [m]
    color: Tuple[float, float, float, float]    #: r, g, b, a
    points: Tuple[Tuple[float, float], ...] = ()     #: a line strip's points [m]
    text: str = ''


def marker_specs(leader: Pose, slots: Sequence[Tuple[float, float]],
                 robots: Sequence[Tuple[str, Pose]], body_diameter: float,
                 violations: Sequence[Tuple[str, float, float, float]]) -> List[MarkerSpec]:
    """The markers of one instant: ``slots`` (goal points [m], follower order), the formation
    polygon through them, the ``leader`` pose, each robot's body (a disc of ``body_diameter``
    [m], to scale, with a heading arrow and its name) where its pose is finite, and every
    violation (robot, x, y, peak |omega|)."""
    d = float(body_diameter)
    dark = (0.1, 0.1, 0.1, 1.0)
    out = [MarkerSpec('formation', 0, Marker.LINE_STRIP, 0.0, 0.0, 0.0, 1.0, (0.02, 0.0, 0.0),
                      (0.3, 0.3, 0.3, 0.6),
                      tuple((float(x), float(y)) for x, y in list(slots) + list(slots[:1])))]
    for i, (x, y) in enumerate(slots):
        out.append(MarkerSpec('slots', i, Marker.SPHERE, float(x), float(y), 0.0, 1.0,
                              (0.5 * d,) * 3, (*PALETTE[i % len(PALETTE)], 0.35)))
    qz, qw = yaw_quaternion(leader[2])
    out.append(MarkerSpec('leader', 0, Marker.ARROW, float(leader[0]), float(leader[1]), qz, qw,
                          (3.0 * d, d, d), (*LEADER_COLOR, 1.0)))
    for i, (name, (x, y, yaw)) in enumerate(robots):
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        x, y = float(x), float(y)
        qz, qw = yaw_quaternion(yaw)
        out += [MarkerSpec('bodies', i, Marker.CYLINDER, x, y, 0.0, 1.0, (d, d, 0.3 * d),
                           (*PALETTE[i % len(PALETTE)], 0.9)),
                MarkerSpec('headings', i, Marker.ARROW, x, y, qz, qw, (d, 0.2 * d, 0.2 * d),
                           dark),
                MarkerSpec('names', i, Marker.TEXT_VIEW_FACING, x, y + d, 0.0, 1.0,
                           (0.0, 0.0, d), dark, text=name)]
    for k, (name, x, y, peak) in enumerate(violations):
        out.append(MarkerSpec('violations', k, Marker.SPHERE, float(x), float(y), 0.0, 1.0,
                              (1.5 * d,) * 3, (*VIOLATION_COLOR, 0.8),
                              text=f'{name}: |omega_cmd| = {peak:.3g} rad/s'))
    return out


def formation_markers(stamp: TimeMsg, frame: str, leader: Pose,
                      slots: Sequence[Tuple[float, float]], robots: Sequence[Tuple[str, Pose]],
                      body_diameter: float,
                      violations: Sequence[Tuple[str, float, float, float]]) -> MarkerArray:
    """:func:`marker_specs` as a MarkerArray stamped ``stamp`` in ``frame`` (what the checker
    publishes on /formation/markers, as bytes packed by MarkerArrayWriter)."""
    out = []
    for spec in marker_specs(leader, slots, robots, body_diameter, violations):
        m = Marker()
        m.header.stamp = stamp
        m.header.frame_id = frame
        m.ns, m.id, m.type, m.action = spec.ns, spec.id, spec.kind, Marker.ADD
        m.pose.position.x, m.pose.position.y = spec.x, spec.y
        m.pose.orientation.z, m.pose.orientation.w = spec.qz, spec.qw
        m.scale.x, m.scale.y, m.scale.z = spec.scale
        m.color = ColorRGBA(r=spec.color[0], g=spec.color[1], b=spec.color[2], a=spec.color[3])
        m.lifetime = Duration(seconds=0).to_msg()
        m.frame_locked = False
        m.points = [Point(x=x, y=y) for x, y in spec.points]
        m.text = spec.text
        out.append(m)
    return MarkerArray(markers=out)
