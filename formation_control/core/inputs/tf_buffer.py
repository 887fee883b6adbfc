"""A small TF buffer: the transforms of /tf and /tf_static as a tree of frames, looked up along
the chain between two frames at a stamp (what tf2's ``Buffer.lookup_transform`` does, for the
follower and the leader relay; tf2 itself is not on the registries this package installs from).

Each frame has one parent. A dynamic edge keeps its samples in stamp order (the last
``cache_ns`` of them) and is read at a stamp by interpolating between the two samples around it
(translation linearly, rotation by slerp, as tf2 does); a stamp before the first or after the
last sample is served by the nearest one when it is within the lookup's ``timeout_ns``, else the
edge is stale. A static edge holds at every stamp. Frame names are taken without a leading
``/``, as tf2 takes them. Pure: no ROS import.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, List, NamedTuple, Optional, Tuple

from formation_control.core.pose import Pose
from formation_control.core.inputs.stamps import NS_PER_S, yaw_of, yaw_quaternion

#: How long a dynamic edge keeps its samples, behind its newest one [ns] (tf2's default: 10 s).
CACHE_NS = 10 * NS_PER_S

#: Most samples a dynamic edge keeps (a publisher at 1 kHz fills 10 s).
MAX_SAMPLES = 10_000
#: Most frames a tree may hold, and the deepest chain of parents a frame may have (a robot's
#: tree has tens and a depth under ten; a 1e5-frame chain made every new edge walk the whole
#: chain: 5e9 steps).
MAX_FRAMES = 10_000
MAX_DEPTH = 256


class TransformUnavailable(Exception):
    """No transform between two frames at a stamp: the sentence says why (no chain, a stale
    edge)."""


class Transform(NamedTuple):
    """A rigid transform parent -> child: the child's origin in the parent frame (x, y, z [m])
    and its orientation quaternion (qx, qy, qz, qw), normalised."""

    x: float
    y: float
    z: float
    qx: float
    qy: float
    qz: float
    qw: float

    @staticmethod
    def planar(x: float, y: float, yaw: float) -> 'Transform':
        """The transform of a pose in the plane: (x, y [m]) and a rotation by ``yaw`` [rad]."""
        qz, qw = yaw_quaternion(yaw)
        return Transform(x, y, 0.0, 0.0, 0.0, qz, qw)

    def pose(self) -> Pose:
        """(x [m], y [m], yaw [rad]): the transform seen in the parent's plane."""
        return self.x, self.y, yaw_of(self.qx, self.qy, self.qz, self.qw)

    def then(self, other: 'Transform') -> 'Transform':
        """``self`` (a -> b) followed by ``other`` (b -> c): a -> c."""
        x, y, z = _rotate(self, other.x, other.y, other.z)
        ax, ay, az, aw = self.qx, self.qy, self.qz, self.qw
        bx, by, bz, bw = other.qx, other.qy, other.qz, other.qw
        return Transform(self.x + x, self.y + y, self.z + z,
                         aw * bx + ax * bw + ay * bz - az * by,
                         aw * by - ax * bz + ay * bw + az * bx,
                         aw * bz + ax * by - ay * bx + az * bw,
                         aw * bw - ax * bx - ay * by - az * bz)

    def inverse(self) -> 'Transform':
        """b -> a for ``self`` = a -> b."""
        conjugate = Transform(0.0, 0.0, 0.0, -self.qx, -self.qy, -self.qz, self.qw)
        x, y, z = _rotate(conjugate, -self.x, -self.y, -self.z)
        return Transform(x, y, z, -self.qx, -self.qy, -self.qz, self.qw)


IDENTITY = Transform(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


def _rotate(q: Transform, x: float, y: float, z: float) -> Tuple[float, float, float]:
    """The vector (x, y, z) rotated by the quaternion of ``q``."""
    qx, qy, qz, qw = q.qx, q.qy, q.qz, q.qw
    tx, ty, tz = 2.0 * (qy * z - qz * y), 2.0 * (qz * x - qx * z), 2.0 * (qx * y - qy * x)
    return (x + qw * tx + qy * tz - qz * ty, y + qw * ty + qz * tx - qx * tz,
            z + qw * tz + qx * ty - qy * tx)


def transform_of(x: float, y: float, z: float, qx: float, qy: float, qz: float,
                 qw: float) -> Optional[Transform]:
    """The transform of a message's fields, its quaternion normalised; None when a field is not
    finite or the quaternion is not a rotation (norm far from 1)."""
    values = (x, y, z, qx, qy, qz, qw)
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
        return None
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if abs(norm - 1.0) > 0.1:
        return None
    return Transform(float(x), float(y), float(z), qx / norm, qy / norm, qz / norm, qw / norm)


def interpolate(a: Transform, b: Transform, fraction: float) -> Transform:
    """The transform ``fraction`` (0: ``a``, 1: ``b``) of the way from ``a`` to ``b``:
    translation linearly, rotation by spherical linear interpolation."""
    dot = a.qx * b.qx + a.qy * b.qy + a.qz * b.qz + a.qw * b.qw
    sign = -1.0 if dot < 0.0 else 1.0                   # the shorter way round
    dot = abs(dot)
    if dot > 0.9995:
        wa, wb = 1.0 - fraction, fraction
    else:
        angle = math.acos(min(dot, 1.0))
        wa = math.sin((1.0 - fraction) * angle) / math.sin(angle)
        wb = math.sin(fraction * angle) / math.sin(angle)
    wb *= sign
    q = (wa * a.qx + wb * b.qx, wa * a.qy + wb * b.qy, wa * a.qz + wb * b.qz,
         wa * a.qw + wb * b.qw)
    norm = math.sqrt(sum(v * v for v in q))
    return Transform(a.x + fraction * (b.x - a.x), a.y + fraction * (b.y - a.y),
                     a.z + fraction * (b.z - a.z), q[0] / norm, q[1] / norm, q[2] / norm,
                     q[3] / norm)


def frame_name(frame: str) -> str:
    """A frame's name as tf2 takes it: without a leading ``/``."""
    return frame.lstrip('/')


@dataclass
class Edge:
    """The transform parent -> child over time (static: one value at every stamp)."""

    parent: str
    static: bool
    stamps: List[int] = field(default_factory=list)
    values: List[Transform] = field(default_factory=list)

    def add(self, stamp: int, value: Transform) -> None:
        """A sample at ``stamp`` [ns]; the same stamp again replaces it."""
        if self.static:
            self.stamps, self.values = [stamp], [value]
            return
        k = bisect.bisect_left(self.stamps, stamp)
        if k < len(self.stamps) and self.stamps[k] == stamp:
            self.values[k] = value
            return
        self.stamps.insert(k, stamp)
        self.values.insert(k, value)
        oldest = self.stamps[-1] - CACHE_NS
        cut = max(bisect.bisect_left(self.stamps, oldest), len(self.stamps) - MAX_SAMPLES)
        if cut > 0:
            del self.stamps[:cut], self.values[:cut]

    def at(self, stamp: int, timeout_ns: int) -> Tuple[Optional[Transform], int]:
        """The value at ``stamp`` [ns] and 0, or None and how far [ns] the nearest sample is
        from it (beyond ``timeout_ns``)."""
        if self.static:
            return self.values[0], 0
        stamps = self.stamps
        k = bisect.bisect_left(stamps, stamp)
        if k < len(stamps) and stamps[k] == stamp:
            return self.values[k], 0
        if 0 < k < len(stamps):
            fraction = (stamp - stamps[k - 1]) / (stamps[k] - stamps[k - 1])
            return interpolate(self.values[k - 1], self.values[k], fraction), 0
        nearest = 0 if k == 0 else len(stamps) - 1
        gap = abs(stamp - stamps[nearest])
        return (self.values[nearest], 0) if gap <= timeout_ns else (None, gap)


class TransformBuffer:
    """The frames of a TF tree and their transforms (see the module's docstring)."""

    def __init__(self) -> None:
        self.edges: Dict[str, Edge] = {}           # by child frame

    def add(self, parent: str, child: str, stamp: int, value: Transform,
            static: bool = False) -> Optional[str]:
        """The transform ``parent -> child`` at ``stamp`` [ns]; returns why it was not taken
        (a frame without a name, a frame its own parent, a loop), else None. A child given a
        new parent is moved there (tf2 does the same)."""
        parent, child = frame_name(parent), frame_name(child)
        if not parent or not child:
            return 'a transform needs a parent and a child frame'
        if parent == child:
            return f'{child!r} cannot be its own parent'
        if child not in self.edges and len(self.edges) >= MAX_FRAMES:
            return f'the TF tree holds {MAX_FRAMES} frames already (at most {MAX_FRAMES})'
        above = self._ancestors(parent)
        if child in above:
            return f'{parent} -> {child} would close a loop'
        if len(above) >= MAX_DEPTH:
            return f'{child} would hang {MAX_DEPTH} or more frames deep (at most {MAX_DEPTH})'
        edge = self.edges.get(child)
        if edge is None or edge.parent != parent or edge.static != static:
            edge = self.edges[child] = Edge(parent, static)
        edge.add(stamp, value)
        return None

    def add_message(self, transforms: Iterable[Any], static: bool = False) -> Tuple[
            List[Tuple[str, int]], List[str]]:
        """The transforms of a tf2_msgs/TFMessage (rclpy's or a bag reader's: anything with
        its fields); returns the (child frame, stamp [ns]) of the dynamic ones taken, and why
        each other was not (a field not finite, a rotation no unit quaternion, a negative
        stamp, a loop, a frame without a name)."""
        taken: List[Tuple[str, int]] = []
        problems: List[str] = []
        for tf in transforms:
            t, r = tf.transform.translation, tf.transform.rotation
            value = transform_of(t.x, t.y, t.z, r.x, r.y, r.z, r.w)
            stamp = int(tf.header.stamp.sec) * NS_PER_S + int(tf.header.stamp.nanosec)
            problem = ('a field is not finite or the rotation is no unit quaternion'
                       if value is None else 'negative stamp' if stamp < 0 else
                       self.add(tf.header.frame_id, tf.child_frame_id, stamp, value, static))
            if problem is not None:
                problems.append(problem)
            elif not static:
                taken.append((frame_name(tf.child_frame_id), stamp))
        return taken, problems

    def add_odometry(self, parent: str, child: str, stamp: int, x: float, y: float,
                     yaw: float) -> None:
        """An odometry message (pose x, y [m], yaw [rad] of ``child`` in ``parent`` at
        ``stamp`` [ns]) as a sample of that edge, so a chain through it is exact at its stamp
        even when the robot's /tf of it comes later; not where /tf gives ``child`` another
        parent or a static transform (/tf is the robot's word)."""
        parent, child = frame_name(parent), frame_name(child)
        edge = self.edges.get(child)
        if parent and child and (edge is None or (edge.parent == parent and not edge.static)):
            self.add(parent, child, stamp, Transform.planar(x, y, yaw))

    def _ancestors(self, frame: str) -> List[str]:
        """``frame`` and its parents up to the root of its tree."""
        chain = [frame]
        while chain[-1] in self.edges and len(chain) <= min(len(self.edges), MAX_DEPTH):
            chain.append(self.edges[chain[-1]].parent)
        return chain

    def lookup(self, target: str, source: str, stamp: int, timeout_ns: int) -> Transform:
        """The transform ``target -> source`` (the pose of ``source`` in ``target``) at
        ``stamp`` [ns]: each edge of the chain read at that stamp, within ``timeout_ns`` of a
        sample. Raises :class:`TransformUnavailable` with the reason."""
        target, source = frame_name(target), frame_name(source)
        up_target, up_source = self._ancestors(target), self._ancestors(source)
        in_target = set(up_target)
        common = next((f for f in up_source if f in in_target), None)
        if common is None:
            raise TransformUnavailable(
                f'no chain of transforms from {target} to {source} on /tf or /tf_static '
                f'({source} hangs from {up_source[-1]}, {target} from {up_target[-1]})')
        to_source = self._down(common, up_source, stamp, timeout_ns)
        to_target = self._down(common, up_target, stamp, timeout_ns)
        return to_target.inverse().then(to_source)

    def _down(self, root: str, chain: List[str], stamp: int, timeout_ns: int) -> Transform:
        """root -> chain[0], chain being chain[0]'s ancestors up to ``root``."""
        out = IDENTITY
        for child in reversed(chain[:chain.index(root)]):
            edge = self.edges[child]
            value, gap = edge.at(stamp, timeout_ns)
            if value is None:
                raise TransformUnavailable(
                    f'transform {edge.parent} -> {child} is {gap / NS_PER_S:.3f} s from the '
                    f'stamp {stamp / NS_PER_S:.3f} s (transform_timeout '
                    f'{timeout_ns / NS_PER_S:g} s)')
            out = out.then(value)
        return out


def robot_frame(pattern: str, robot: str, own: str = '') -> str:
    """The frame of ``robot`` that ``pattern`` names: ``{robot}`` in it is replaced by the
    robot's name (``{robot}/base_footprint``); a pattern without it is the frame of robot
    ``own`` itself, and of any other robot the same frame under that robot's prefix
    (``tb1/base_footprint`` -> ``tb2/base_footprint``)."""
    if '{robot}' in pattern:
        return frame_name(pattern.replace('{robot}', robot))
    if robot == own:
        return frame_name(pattern)
    head, slash, rest = frame_name(pattern).partition('/')
    return f'{robot}/{rest if slash else head}'
