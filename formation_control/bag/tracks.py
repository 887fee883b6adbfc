"""The formation's tracks of a recorded run: each robot's odometry, commands and wheel speeds as
numpy columns in stamp order, after the nodes' own input checks; stamps far from the run, pose
spikes and repeated stamps refused and counted; robots optionally placed through the recorded
TF tree.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from formation_control.core.inputs.received import pose_problem
from formation_control.core.inputs.stamps import NS_PER_S, to_ns
from formation_control.core.inputs.tf_buffer import (robot_frame, TransformBuffer,
                                                     TransformUnavailable)
from formation_control.bag.container import RawMessage
from formation_control.bag.decoding import _finite, _header_problem, _seconds, _yaw
from formation_control.core.topics import (robot_topic, DIAGNOSTICS_TOPIC, LEADER_CMD_TOPIC,
                                           LEADER_ODOM_TOPIC, REFERENCE_PATH_TOPIC)


LEADER = 'leader'


_ROBOT_TOPIC = re.compile(
    r'^/(?P<robot>[^/]+)/(?P<kind>odom|cmd_vel|joint_states|wheel_commands)$')


_LEADER_TOPICS = {LEADER_ODOM_TOPIC: 'odom', LEADER_CMD_TOPIC: 'cmd_vel'}


@dataclass
class RobotTrack:
    """Everything recorded about one robot, as arrays in time order.

    ``t`` [s], ``x``, ``y`` [m], ``theta`` [rad, wrapped] and the applied twist ``v`` [m/s],
    ``omega`` [rad/s] come from its odometry; ``cmd_t``, ``v_cmd``, ``omega_cmd`` from its
    ``cmd_vel`` (before the wheel clamp); ``wheel_t`` and the wheel speeds [rad/s] (applied and
    commanded) from ``joint_states``.
    """

    name: str
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    cmd_t: np.ndarray
    v_cmd: np.ndarray
    omega_cmd: np.ndarray
    wheel_t: np.ndarray
    wheel_right: np.ndarray
    wheel_left: np.ndarray
    wheel_right_cmd: np.ndarray
    wheel_left_cmd: np.ndarray


@dataclass(frozen=True)
class DiagnosticSample:
    """One status of one /diagnostics message."""

    t: float
    name: str
    level: int
    message: str
    values: Dict[str, str]


#: The fields of :class:`RobotTrack` that each kind of message fills, in the order of its rows.
ODOM_FIELDS = ('t', 'x', 'y', 'theta', 'v', 'omega')


CMD_FIELDS = ('cmd_t', 'v_cmd', 'omega_cmd')


WHEEL_FIELDS = ('wheel_t', 'wheel_right', 'wheel_left', 'wheel_right_cmd', 'wheel_left_cmd')


#: A track's stamps farther from its median stamp than this [s], or than twice the span of its
#: middle 80 % if that is more, are refused as not of this run (a run's own stamps are all
#: within 0.625 of that span of the median; a few foreign ones move neither).
STAMP_MARGIN = 60.0


#: A recorded pose farther than this [m] from the median of its five nearest samples in time
#: is refused: no robot of the formation goes there and back between two samples.
SPIKE_DISTANCE = 10.0


#: ... and so is one farther from that median than this speed [m/s] covers over the five
#: samples' time span (at least SPIKE_FLOOR [m]): a jump of 9 m in 0.04 s is no robot's.
SPIKE_SPEED = 50.0


SPIKE_FLOOR = 0.5


@dataclass(frozen=True)
class TfPlacement:
    """Robots placed through the recorded TF tree, as ``pose_source:=tf`` places them live:
    each follower's pose is that of its ``base_frame`` (a pattern, see
    :func:`formation_control.core.inputs.tf_buffer.robot_frame`) in ``world_frame`` at its
    odometry's stamp, each edge within ``transform_timeout`` [s] of it."""

    world_frame: str = 'world'
    base_frame: str = '{robot}/base_link'
    transform_timeout: float = 0.5


class _Placer:
    """The recorded /tf and /tf_static in log order, and odometry placed through them."""

    def __init__(self, placement: TfPlacement) -> None:
        self.placement = placement
        self.buffer = TransformBuffer()
        self.timeout_ns = int(round(placement.transform_timeout * NS_PER_S))

    def take(self, msg: Any, static: bool) -> List[str]:
        """A recorded TFMessage into the tree; why each transform it refused was (the live
        nodes refuse the same)."""
        return self.buffer.add_message(msg.transforms, static)[1]

    def place(self, robot: str, msg: Any, x: float, y: float, yaw: float) -> Tuple[
            float, float, float]:
        """The robot's pose in the world frame (raises TransformUnavailable)."""
        stamp = to_ns(int(msg.header.stamp.sec), int(msg.header.stamp.nanosec))
        self.buffer.add_odometry(msg.header.frame_id, msg.child_frame_id, stamp, x, y, yaw)
        frame = robot_frame(self.placement.base_frame, robot)
        return self.buffer.lookup(self.placement.world_frame, frame, stamp,
                                  self.timeout_ns).pose()


class _Tracks:
    """What :func:`read_bag` collects, message by message: rows per robot, the diagnostics and
    the reference path. Every message goes through the nodes' input checks first
    (:mod:`formation_control.core.inputs.received`); :meth:`add` says why one is refused."""

    def __init__(self, placement: Optional[TfPlacement] = None) -> None:
        self.placer = _Placer(placement) if placement is not None else None
        self.odom: Dict[str, List[Tuple[float, ...]]] = {}
        self.cmd: Dict[str, List[Tuple[float, ...]]] = {}
        self.wheel_rows: Dict[str, Dict[float, List[float]]] = {}   # stamp -> r, l, r cmd, l cmd
        self.diagnostics: List[DiagnosticSample] = []
        self.reference_start: Optional[float] = None
        self.reference_path = np.empty((0, 2))
        self.reference_plans: List[np.ndarray] = []
        self.refused: Dict[str, Dict[str, int]] = {}
        self.repeated: Dict[str, int] = {}
        self.conflicts: Dict[str, int] = {}
        #: the run's span [s] as the bulk of the states establishes it (None: too few)
        self.span: Optional[Tuple[float, float]] = None

    def add(self, m: RawMessage, msg: Any, robot: str, kind: str) -> Optional[str]:
        """One decoded message of ``robot``'s topic ``kind`` (or a formation-wide topic); why
        it is refused (None: taken)."""
        if hasattr(msg, 'header'):
            problem = _header_problem(msg.header)
            if problem is not None:
                return problem
        if m.topic == REFERENCE_PATH_TOPIC:
            return self._reference(msg)
        if m.topic == DIAGNOSTICS_TOPIC:
            t = _seconds(msg.header.stamp)
            for s in msg.status:
                self.diagnostics.append(DiagnosticSample(
                    t, s.name, int(s.level), s.message, {kv.key: kv.value for kv in s.values}))
            return None
        if kind == 'odom':
            return self._odometry(robot, msg)
        if kind == 'cmd_vel':
            twist = msg.twist if hasattr(msg, 'twist') else msg
            if not _finite(twist.linear.x, twist.angular.z):
                # the robot refuses it; its controller broke w_max: a violation, as the
                # checker counts it
                self.refuse(m.topic, 'command not finite (a w_max violation)')
            t = _seconds(msg.header.stamp) if hasattr(msg, 'header') else m.log_time * 1e-9
            self.cmd.setdefault(robot, []).append((t, twist.linear.x, twist.angular.z))
            return None
        return self._wheels(robot, kind, msg)

    def _odometry(self, robot: str, msg: Any) -> Optional[str]:
        p, tw = msg.pose.pose, msg.twist.twist
        q = p.orientation
        problem = pose_problem(p.position.x, p.position.y, q.x, q.y, q.z, q.w)
        if problem is None and not _finite(tw.linear.x, tw.angular.z):
            problem = 'twist not finite'
        if problem is not None:
            return problem
        x, y, yaw = p.position.x, p.position.y, _yaw(q)
        if self.placer is not None and robot != LEADER:
            try:
                x, y, yaw = self.placer.place(robot, msg, x, y, yaw)
            except TransformUnavailable:
                return (f'no transform into {self.placer.placement.world_frame} at its stamp '
                        '(pose_source tf)')
        self.odom.setdefault(robot, []).append((
            _seconds(msg.header.stamp), x, y, yaw, tw.linear.x, tw.angular.z))
        return None

    def _reference(self, msg: Any) -> Optional[str]:
        path = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses],
                        dtype=float).reshape(-1, 2)
        if not np.all(np.isfinite(path)):
            return 'reference path not finite'
        self.reference_start = _seconds(msg.header.stamp)
        self.reference_path = path
        stamps = np.array([_seconds(p.header.stamp) for p in msg.poses], dtype=float)
        if stamps.size and np.all(stamps > 0) and np.all(np.diff(stamps) >= 0):
            self.reference_plans.append(np.column_stack((stamps, path)))
        elif stamps.size > 1 and stamps[0] == 0.0 and np.all(np.diff(stamps[1:]) > 0):
            self.reference_plans.append(np.column_stack((stamps, path)))     # from t = 0
        return None

    def _wheels(self, robot: str, kind: str, msg: Any) -> Optional[str]:
        if not _finite(*msg.velocity):
            return 'wheel speed not finite'
        t = _seconds(msg.header.stamp)
        speeds = dict(zip(msg.name, msg.velocity))
        row = self.wheel_rows.setdefault(robot, {}).setdefault(t, [math.nan] * 4)
        if 'wheel_right_joint' in speeds:       # names as a URDF has them
            first = 0 if kind == 'joint_states' else 2
            row[first] = speeds['wheel_right_joint']
            row[first + 1] = speeds.get('wheel_left_joint', math.nan)
        elif kind == 'joint_states':            # older bags: applied r, l, commanded r, l
            vel = list(msg.velocity) + [math.nan] * 4
            row[:] = vel[:4]
        return None

    def refuse(self, topic: str, reason: str, count: int = 1) -> None:
        """Count ``count`` messages of ``topic`` not used, for ``reason``."""
        reasons = self.refused.setdefault(topic, {})
        reasons[reason] = reasons.get(reason, 0) + count

    def _spikes(self, topic: str, columns: List[np.ndarray]) -> List[np.ndarray]:
        """Odometry columns without the poses farther than :data:`SPIKE_DISTANCE` from the
        median of their five nearest samples in time (a foreign pose among the robot's own:
        the robot cannot have gone there and come back)."""
        t, x, y = columns[0], columns[1], columns[2]
        if x.size < 5:
            return columns
        pad = np.pad(np.stack([x, y]), ((0, 0), (2, 2)), mode='edge')
        windows = np.lib.stride_tricks.sliding_window_view(pad, 5, axis=1)
        middle = np.median(windows, axis=2)
        times = np.lib.stride_tricks.sliding_window_view(np.pad(t, 2, mode='edge'), 5)
        reach = np.clip(SPIKE_SPEED * (times[:, -1] - times[:, 0]), SPIKE_FLOOR, SPIKE_DISTANCE)
        far = np.hypot(x - middle[0], y - middle[1]) > reach
        if far.any():
            self.refuse(topic, 'pose far from its neighbours in time', int(far.sum()))
            columns = [c[~far] for c in columns]
        return columns

    def _track(self, topic: str, rows: List[Tuple[float, ...]], width: int) -> List[np.ndarray]:
        """The rows of one topic as columns in stamp order: stamps far from the rest refused,
        the first message of a repeated stamp kept (the others counted in ``repeated``)."""
        columns = _columns(rows, width)
        t = columns[0]
        if t.size >= 5:
            low, middle, high = np.percentile(t, [10.0, 50.0, 90.0])
            reach = max(STAMP_MARGIN, 2.0 * float(high - low))
            inside = np.abs(t - middle) <= reach
            if not inside.all():
                self.refuse(topic, 'stamp far outside the run', int((~inside).sum()))
                columns = [c[inside] for c in columns]
        if topic.endswith('/odom'):
            columns = self._spikes(topic, columns)
        kept = _dedupe(columns)
        if kept[0].size < columns[0].size:
            self.repeated[topic] = columns[0].size - kept[0].size
            conflicts = _conflicts(columns)
            if conflicts:
                self.conflicts[topic] = conflicts
        return kept

    def robots(self) -> Dict[str, RobotTrack]:
        """A :class:`RobotTrack` per robot, each array in stamp order (see :meth:`_track`)."""
        wheels = {robot: [(t, *row) for t, row in rows.items()]
                  for robot, rows in self.wheel_rows.items()}
        out = {}
        for name in sorted(set(self.odom) | set(self.cmd) | set(wheels)):
            columns: Dict[str, np.ndarray] = {}
            for fields_, rows, kind in ((ODOM_FIELDS, self.odom, 'odom'),
                                        (CMD_FIELDS, self.cmd, 'cmd_vel'),
                                        (WHEEL_FIELDS, wheels, 'joint_states')):
                topic = robot_topic(name, kind)
                columns.update(zip(fields_, self._track(topic, rows.get(name, []),
                                                        len(fields_))))
            out[name] = RobotTrack(name=name, **columns)
        return self._within_run(out)

    def _within_run(self, tracks: Dict[str, RobotTrack]) -> Dict[str, RobotTrack]:
        """Every robot's samples within the run's span as the majority of the recorded state
        streams establishes it: each odometry and command stream spans its 1st to 99th
        percentile stamp; of the spans that hold the most streams' median stamps (the
        tightest on a tie), the median start and end of the streams it holds, widened by
        STAMP_MARGIN or a tenth of the span, are the run's. A stream or a message
        stamped outside it (four leader states, the last 2e5 s on; a whole follower 2e9 s
        away) is refused and counted, not analysed nor simulated."""
        streams = [a for track in tracks.values() for a in (track.t, track.cmd_t) if a.size]
        if sum(a.size for a in streams) < 10:
            return tracks
        spans = [(float(np.percentile(a, 1.0)), float(np.percentile(a, 99.0)), a.size)
                 for a in streams]
        centres = [float(np.median(a)) for a in streams]

        def support(span: Tuple[float, float, int]) -> Tuple[int, float]:
            reach = max(STAMP_MARGIN, 0.1 * (span[1] - span[0]))
            inside = sum(span[0] - reach <= c <= span[1] + reach for c in centres)
            return inside, span[0] - span[1]          # on a tie, the tightest
        best = max(spans, key=support)
        reach = max(STAMP_MARGIN, 0.1 * (best[1] - best[0]))
        agreed = [s for s, c in zip(spans, centres) if best[0] - reach <= c <= best[1] + reach]
        low = float(np.median([s[0] for s in agreed]))
        high = float(np.median([s[1] for s in agreed]))
        reach = max(STAMP_MARGIN, 0.1 * (high - low))
        low, high = low - reach, high + reach
        self.span = (low, high)
        out = {}
        for name, track in tracks.items():
            fields_ = dict(track.__dict__)
            for time_key, keys, kind in (('t', ODOM_FIELDS, 'odom'),
                                         ('cmd_t', CMD_FIELDS, 'cmd_vel'),
                                         ('wheel_t', WHEEL_FIELDS, 'joint_states')):
                t = fields_[time_key]
                inside = (t >= low) & (t <= high)
                if not inside.all():
                    topic = robot_topic(name, kind)
                    self.refuse(topic, "stamp outside the run's span (the other streams')",
                                int((~inside).sum()))
                    for key in keys:
                        fields_[key] = fields_[key][inside]
            out[name] = RobotTrack(**fields_)
        return out


def _robot_topic(topic: str) -> Tuple[Optional[str], str]:
    if topic in _LEADER_TOPICS:
        return LEADER, _LEADER_TOPICS[topic]
    match = _ROBOT_TOPIC.match(topic)
    if match and match.group('robot') != 'formation':
        return match.group('robot'), match.group('kind')
    return None, ''


def _columns(rows: List[Tuple[float, ...]], width: int) -> List[np.ndarray]:
    if not rows:
        return [np.empty(0) for _ in range(width)]
    array = np.asarray(sorted(rows, key=lambda r: r[0]), dtype=float)
    return [array[:, i].copy() for i in range(width)]


def _conflicts(cols: List[np.ndarray]) -> int:
    """How many stamps of ``cols`` (stamp order, arrival order within a stamp) have a message
    that differs from the first of that stamp (a resend is the same message again)."""
    t = cols[0]
    keep = np.concatenate([[True], np.diff(t) > 0])
    first = np.flatnonzero(keep)[np.cumsum(keep) - 1]
    differs = np.zeros(t.size, dtype=bool)
    for column in cols[1:]:
        a, b = column, column[first]
        differs |= ~((a == b) | (np.isnan(a) & np.isnan(b)))
    return int(np.unique(first[differs]).size)


def _dedupe(cols: List[np.ndarray]) -> List[np.ndarray]:
    """Drop repeated samples of the same stamp (lockstep resends on a repeated tick)."""
    t = cols[0]
    if t.size < 2:
        return cols
    keep = np.concatenate([[True], np.diff(t) > 0])
    return [c[keep] for c in cols]
