"""QoS profiles of the formation's topics and the QoS event options."""
from __future__ import annotations

from typing import Tuple

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from formation_control.core.inputs.stamps import NS_PER_S
from formation_control.core.time_mode import TimeMode


#: State and commands: reliable, keep last 50 (at 100 Hz this is 0.5 s of slack for a slow
#: subscriber), in both time modes: every state publisher offers it.
#: Goals sent to the leader (RViz, Foxglove): events, reliable, a few kept, volatile.
GOAL_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)


#: Paths and configuration: reliable + transient local, late joiners get the last one.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


#: /clock as the lockstep nodes listen to it: reliable, every tick.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)


#: realtime: how a control loop subscribes to the state it acts on (sensor-data style): best
#: effort, keep the last 5. Only the newest sample matters; a reliable reader would hold every
#: later sample back until a lost one is repaired, which on a lossy link took more than
#: leader_timeout (the followers stopped). It matches the reliable publishers; the checker and
#: the recorder stay reliable and see every message. Lockstep needs every sample: STATE_QOS.
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                         reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE)


#: realtime defaults of qos_deadline and qos_liveliness_lease [s] (lockstep: 0 = none)
REALTIME_DEADLINE = 0.5
REALTIME_LEASE = 1.0


#: lockstep: what state publishers offer, for now the realtime profile. A reliable writer drops
#: what a slow reader has not acknowledged once its history is full (two lockstep runs at once
#: on 2 cores once lost 31 commands of one robot in the bag); a depth of 1000 made realtime runs
#: drift and lockstep nodes hang at shutdown on a loaded machine.
LOCKSTEP_STATE_QOS = STATE_QOS


def control_qos(mode: TimeMode) -> QoSProfile:
    """What a control loop subscribes to state with: CONTROL_QOS (best effort) in realtime,
    else the lockstep state profile. State publishers offer STATE_QOS in both modes."""
    return CONTROL_QOS if mode.best_effort_control else LOCKSTEP_STATE_QOS


def qos_monitoring(deadline: float, lease: float, mode: TimeMode) -> Tuple[float, float]:
    """A node's ``qos_deadline`` and ``qos_liveliness_lease`` [s]: (deadline, lease), 0 =
    none. -1 (the default) means REALTIME_DEADLINE and REALTIME_LEASE in realtime and none in
    lockstep (a lockstep run may pause for a slow node; wall-clock deadlines mean nothing
    there)."""
    if deadline < 0:
        deadline = REALTIME_DEADLINE if mode.watches_deadlines else 0.0
    if lease < 0:
        lease = REALTIME_LEASE if mode.watches_deadlines else 0.0
    return float(deadline), float(lease)


def with_monitoring(profile: QoSProfile, deadline: float, lease: float) -> QoSProfile:
    """``profile`` with a DDS deadline and an automatic liveliness lease [s] (0 = none).

    A publisher offering them matches every subscriber (offered <= requested); a subscriber
    requesting them matches only publishers that offer at least as much.
    """
    out = QoSProfile(history=profile.history, depth=profile.depth,
                     reliability=profile.reliability, durability=profile.durability)
    if deadline > 0:
        out.deadline = Duration(nanoseconds=int(deadline * NS_PER_S))
    if lease > 0:
        out.liveliness = LivelinessPolicy.AUTOMATIC
        out.liveliness_lease_duration = Duration(nanoseconds=int(lease * NS_PER_S))
    return out
