"""TF and markers without a graph: tf2_msgs built here has Jazzy's type hash; the markers
packed to CDR are the bytes rclpy serialises."""
from __future__ import annotations

import json
from pathlib import Path


from formation_control.bag.schemas import definition

ROOT = Path(__file__).resolve().parents[2]


def test_tf2_msgs_built_here_has_jazzy_type_hash():
    built = json.loads((ROOT / 'install' / 'tf2_msgs' / 'share' / 'tf2_msgs' / 'msg' /
                        'TFMessage.json').read_text())
    hashes = {h['type_name']: h['hash_string'] for h in built['type_hashes']}
    assert hashes['tf2_msgs/msg/TFMessage'] == definition('tf2_msgs/msg/TFMessage')[1]


def test_the_marker_writer_packs_what_rclpy_serialises():
    """MarkerArrayWriter's bytes against rclpy's serialisation of formation_markers over 60
    instants in which the array changes shape (a robot without a pose, violations added,
    another frame), with the layout reused in between: rclpy reads them as the same message,
    and they are its bytes except in the alignment padding (zero here, uninitialised there)
    and the zeros that end ours on a 4-byte word."""
    import random
    from builtin_interfaces.msg import Time
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import MarkerArray
    from formation_control.nodes.plumbing.cdr_arrays import MarkerArrayWriter
    from formation_control.nodes.plumbing.visuals import formation_markers, marker_specs
    rng = random.Random(3)
    writer = MarkerArrayWriter()
    names = ['robot1', 'robot2', 'robot3']
    violations = []
    for k in range(60):
        leader = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-3, 3))
        slots = [(rng.uniform(-5, 5), rng.uniform(-5, 5)) for _ in names]
        robots = [(n, (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-3, 3)))
                  for n in names]
        if k % 7 == 3:                          # a robot without a pose yet
            robots[1] = ('robot2', (float('nan'), 0.0, 0.0))
        if k % 10 == 5:                         # a new violation: the array grows
            violations.append(('robot2', rng.uniform(-5, 5), rng.uniform(-5, 5), 250.0 + k))
        frame = 'map' if k % 13 == 4 else 'world'
        stamp_ns = 1_000_000_007 * k
        got = writer.encode(stamp_ns, frame, marker_specs(leader, slots, robots, 0.09,
                                                          list(violations)))
        want = formation_markers(Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame,
                                 leader, slots, robots, 0.09, list(violations))
        theirs = bytes(serialize_message(want))
        # the same message, colours as float32
        assert deserialize_message(got, MarkerArray) == deserialize_message(theirs,
                                                                            MarkerArray), k
        padding = {i for span in writer.padding for i in span}
        # ours ends on a 4-byte word, as Fast DDS pads a payload for another process
        assert len(got) == len(theirs) + (-len(theirs) % 4), k
        assert all(got[i] == 0 for i in padding) and not any(got[len(theirs):]), k
        assert [i for i in range(len(theirs))
                if i not in padding and got[i] != theirs[i]] == [], k
