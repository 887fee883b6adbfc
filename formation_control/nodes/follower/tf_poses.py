"""``pose_source:=tf``: a follower's pose (and with collision avoidance its neighbours') is the
pose of its body frame in the world frame, read from /tf and /tf_static
(formation_control.core.inputs.tf_buffer) at the stamp of its odometry, through whatever chain
the robot's TF tree has: ``map -> tb1/odom`` from a localisation, ``tb1/odom ->
tb1/base_footprint`` from the robot, a static ``tb1/base_footprint -> tb1/base_link``.

The odometry itself is a sample of ``<its frame_id> -> <its child_frame_id>`` at its stamp: the
chain is exact at that stamp even when the robot's /tf for it comes later. A chain that is
missing, or has an edge whose nearest sample is further than ``transform_timeout`` from the
stamp, gives no pose (the follower refuses it, counts it and logs it once per episode)."""
from __future__ import annotations

from functools import partial
from typing import Dict

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from tf2_msgs.msg import TFMessage

from formation_control.core.inputs.stamps import NS_PER_S, to_ns
from formation_control.core.inputs.tf_buffer import (frame_name, transform_of, Transform,
                                                     TransformBuffer)
from formation_control.core.pose import Pose
from formation_control.nodes.plumbing.visuals import (TF_STATIC_LISTEN_QOS, TF_STATIC_TOPIC,
                                                      TF_TOPIC)

#: /tf as a listener takes it: best effort hears reliable and best-effort broadcasters alike.
TF_LISTEN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                           reliability=ReliabilityPolicy.BEST_EFFORT)


def neighbour_base_frame(base_frame: str, own: str, other: str) -> str:
    """The body frame of neighbour ``other``: ``base_frame`` with the own robot's prefix
    ``<own>/`` replaced by ``<other>/`` (``tb1/base_footprint`` -> ``tb2/base_footprint``), else
    ``<other>/base_link``."""
    prefix = f'{own}/'
    if base_frame.lstrip('/').startswith(prefix):
        return f'{other}/{base_frame.lstrip("/")[len(prefix):]}'
    return f'{other}/base_link'


class TfPoses:
    """The TF tree as ``node`` hears it, and poses looked up in ``world`` (``timeout`` [s])."""

    def __init__(self, node: Node, world: str, timeout: float) -> None:
        self.world = world
        self.timeout_ns = int(round(timeout * NS_PER_S))
        self.buffer = TransformBuffer()
        #: transforms not taken (a field not finite, a loop, no frame name), by why
        self.refused: Dict[str, int] = {}
        node.create_subscription(TFMessage, TF_TOPIC, partial(self._on_tf, False),
                                 TF_LISTEN_QOS)
        node.create_subscription(TFMessage, TF_STATIC_TOPIC, partial(self._on_tf, True),
                                 TF_STATIC_LISTEN_QOS)

    def _on_tf(self, static: bool, msg: TFMessage) -> None:
        for tf in msg.transforms:
            t, r = tf.transform.translation, tf.transform.rotation
            value = transform_of(t.x, t.y, t.z, r.x, r.y, r.z, r.w)
            stamp = to_ns(tf.header.stamp.sec, tf.header.stamp.nanosec)
            problem = ('a field is not finite or the rotation is no unit quaternion'
                       if value is None else
                       self.buffer.add(tf.header.frame_id, tf.child_frame_id, stamp, value,
                                       static))
            if problem is not None:
                self.refused[problem] = self.refused.get(problem, 0) + 1

    def pose_of(self, base_frame: str, odom_frame: str, child_frame: str, stamp: int,
                x: float, y: float, yaw: float) -> Pose:
        """The pose (x, y [m], yaw [rad]) of ``base_frame`` in the world frame at ``stamp``
        [ns], the odometry (x, y, yaw in ``odom_frame``, of ``child_frame``) taken into the
        tree first. Raises TransformUnavailable."""
        edge = self.buffer.edges.get(frame_name(child_frame))
        if odom_frame and child_frame and (edge is None or (
                edge.parent == frame_name(odom_frame) and not edge.static)):
            # /tf says otherwise (another parent, a static edge): /tf is the robot's word
            self.buffer.add(odom_frame, child_frame, stamp, Transform.planar(x, y, yaw))
        return self.buffer.lookup(self.world, base_frame, stamp, self.timeout_ns).pose()
