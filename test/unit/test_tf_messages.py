"""TF and markers without a graph: tf2_msgs built here has Jazzy's type hash; the marker cache
equals building the markers anew."""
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


def test_the_marker_cache_equals_building_the_markers_anew():
    import random
    from builtin_interfaces.msg import Time
    from formation_control.nodes.plumbing.visuals import MarkerCache, formation_markers
    rng = random.Random(3)
    cache = MarkerCache()
    names = ['robot1', 'robot2', 'robot3']
    violations = []
    for k in range(60):
        stamp = Time(sec=k, nanosec=10 * k)
        leader = (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-3, 3))
        slots = [(rng.uniform(-5, 5), rng.uniform(-5, 5)) for _ in names]
        robots = [(n, (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-3, 3)))
                  for n in names]
        if k % 7 == 3:                          # a robot without a pose yet
            robots[1] = ('robot2', (float('nan'), 0.0, 0.0))
        if k % 10 == 5:                         # a new violation: the array grows
            violations.append(('robot2', rng.uniform(-5, 5), rng.uniform(-5, 5), 250.0 + k))
        got = cache.markers(stamp, 'world', leader, slots, robots, 0.09, list(violations))
        assert got == formation_markers(stamp, 'world', leader, slots, robots, 0.09,
                                        list(violations)), k
