"""The TF tree as a node hears it on /tf and /tf_static (tf2 is not on the registries this
package installs from: formation_control.core.inputs.tf_buffer is its small, pure stand-in),
and poses looked up in the formation's world frame.

Used by ``follower_controller -p pose_source:=tf`` (its own pose, and with collision avoidance
its neighbours'), by the checker with the same option (every robot's pose), and by
``leader_relay -p source_frame:=...``. A robot's pose is that of its body frame at the stamp of
its odometry, through whatever chain the robot's TF tree has: ``map -> tb1/odom`` from a
localisation, ``tb1/odom -> tb1/base_footprint`` from the robot, a static ``tb1/base_footprint
-> tb1/base_link``. The odometry itself is a sample of ``<its frame_id> -> <its
child_frame_id>`` at its stamp, so the chain is exact at that stamp even when the robot's /tf
for it comes later (unless /tf gives that child another parent or a static transform: /tf is
the robot's word). A chain that is
missing, or has an edge whose nearest sample is further than ``transform_timeout`` from the
stamp, raises TransformUnavailable.
"""
from __future__ import annotations

from functools import partial
from typing import Callable, Dict, List, Optional, Tuple

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from tf2_msgs.msg import TFMessage

from formation_control.core.inputs.stamps import NS_PER_S
from formation_control.core.inputs.tf_buffer import frame_name, TransformBuffer
from formation_control.core.pose import Pose
from formation_control.nodes.plumbing.visuals import TF_STATIC_LISTEN_QOS
from formation_control.core.topics import TF_STATIC_TOPIC, TF_TOPIC

#: /tf as a listener takes it: best effort hears reliable and best-effort broadcasters alike.
TF_LISTEN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                           reliability=ReliabilityPolicy.BEST_EFFORT)

#: Called with the (child frame, stamp [ns]) of every dynamic transform a /tf message added.
OnTransforms = Callable[[List[Tuple[str, int]]], None]


class TfListener:
    """The TF tree as ``node`` hears it, poses looked up in ``world`` (``timeout`` [s])."""

    def __init__(self, node: Node, world: str, timeout: float,
                 on_transforms: Optional[OnTransforms] = None) -> None:
        self.world = frame_name(world)
        self.timeout_ns = int(round(timeout * NS_PER_S))
        self.buffer = TransformBuffer()
        self.on_transforms = on_transforms
        #: transforms not taken (a field not finite, a negative stamp, a loop), by why
        self.refused: Dict[str, int] = {}
        node.create_subscription(TFMessage, TF_TOPIC, partial(self._on_tf, False),
                                 TF_LISTEN_QOS)
        node.create_subscription(TFMessage, TF_STATIC_TOPIC, partial(self._on_tf, True),
                                 TF_STATIC_LISTEN_QOS)

    def _on_tf(self, static: bool, msg: TFMessage) -> None:
        taken, problems = self.buffer.add_message(msg.transforms, static)
        for problem in problems:
            self.refused[problem] = self.refused.get(problem, 0) + 1
        if taken and self.on_transforms is not None:
            self.on_transforms(taken)

    def pose(self, frame: str, stamp: int) -> Pose:
        """The pose (x, y [m], yaw [rad]) of ``frame`` in the world frame at ``stamp`` [ns];
        raises TransformUnavailable."""
        return self.buffer.lookup(self.world, frame, stamp, self.timeout_ns).pose()

    def chain(self, frame: str) -> List[str]:
        """``frame`` and its parents, up to the world frame or the root of its tree."""
        out = [frame_name(frame)]
        while out[-1] in self.buffer.edges and out[-1] != self.world and len(out) < 64:
            out.append(self.buffer.edges[out[-1]].parent)
        return out

    def pose_of(self, base_frame: str, odom_frame: str, child_frame: str, stamp: int,
                x: float, y: float, yaw: float) -> Pose:
        """The pose of ``base_frame`` in the world frame at ``stamp`` [ns], the odometry (x, y
        [m], yaw [rad] of ``child_frame`` in ``odom_frame``) taken into the tree first.
        Raises TransformUnavailable."""
        self.buffer.add_odometry(odom_frame, child_frame, stamp, x, y, yaw)
        return self.pose(base_frame, stamp)
