"""Hostile bags for benchmarks/hostile_inputs.py: recorded data that is not what it claims, as
a foreign node, a broken disk or somebody else's config would make it (see
hostile_families.py for what a case expects)."""
from __future__ import annotations

import math
import random
from pathlib import Path
from typing import Dict, Iterator, List, Tuple

import yaml

from hostile_families import (_analyze, _clean_bag, _dump, _params, _tree, BOMB, Case, EX2,
                              MODULE)


def _bag_with(clean: Path, path: Path, extra: List[Tuple[str, int, bytes]],
              drop: Tuple[str, ...] = (), custom: Dict[str, str] | None = None,
              types: Dict[str, str] | None = None) -> Path:
    """``clean`` rewritten with ``extra`` messages, without the topics ``drop``, with
    ``custom`` as its custom data (default: the clean bag's)."""
    from formation_control.bag.reader import read_bag, read_raw
    from formation_control.bag.writer import BagWriter
    raw = read_raw(clean)
    writer = BagWriter(path, compression='none', chunk_size=1 << 20,
                       custom_data=read_bag(clean).custom_data if custom is None else custom)
    for topic, msgtype in {**raw.topic_types, **(types or {})}.items():
        writer.add_topic(topic, msgtype)
    messages = [(m.topic, m.log_time, m.data) for m in raw.messages if m.topic not in drop]
    for topic, log_time, data in sorted(messages + extra, key=lambda m: m[1]):
        writer.write(topic, log_time, data)
    writer.close()
    return path


def _mismatch(rng: random.Random, tree: Dict) -> str:
    """One recorded parameter changed from the data's; returns what changed."""
    params = _params(tree)
    kind = rng.choice(['radius', 'order', 'eta_v', 'pose', 'w_max', 'reference', 'angles'])
    if kind == 'radius':
        params['formation']['radius'] *= rng.choice([0.5, 1.5, 3.0])
    elif kind == 'order':
        params['formation']['followers'] = list(reversed(params['formation']['followers']))
    elif kind == 'eta_v':
        params['controller']['eta_v'] = rng.choice([1.0, 3.0, 30.0])
    elif kind == 'pose':
        i = rng.randrange(5)
        params['formation']['initial_poses'][3 * i] += rng.choice([-3.0, 2.0, 5.0])
    elif kind == 'w_max':
        params['robot']['max_wheel_speed'] *= rng.choice([0.3, 0.6])
    elif kind == 'reference':
        params['trajectory']['radius'] *= rng.choice([0.5, 2.0])
    else:
        angles = params['formation']['angles']
        params['formation']['angles'] = angles[1:] + angles[:1]
    return kind


def bag_families(rng: random.Random, folder: Path, per_family: int) -> Iterator[Case]:
    """Every bag family, ``per_family`` cases each."""
    from bag_helpers import command_cdr, simulated_bag
    from messages import odometry_cdr
    from formation_control.bag.reader import read_bag
    from formation_control.bag.writer import BagWriter, run_custom_data
    from formation_control.core.config.parser import load_scenario, read_params_file
    clean = _clean_bag(folder)
    scenario = load_scenario(EX2)
    real = read_bag(clean)
    for k in range(per_family):
        tree = _tree()
        kind = _mismatch(rng, tree)
        claimed = _dump(folder, f'claimed{k}.yaml', tree)
        bag = simulated_bag(folder / f'mismatch{k}', scenario, 2.0, config=claimed)
        yield _analyze(f'recorded config not the data ({kind})', bag, folder, k, 'either',
                       ('does not reproduce|does not match|not valid here',))
        tree = _tree()
        kind = _mismatch(rng, tree)
        given = _dump(folder, f'given{k}.yaml', tree)
        yield _analyze(f'--config not the recorded ({kind})', clean, folder, k, 'refuse',
                       extra=['--config', str(given)])
        path = folder / f'noconfig{k}'
        writer = BagWriter(path, compression='none', chunk_size=1 << 16)
        writer.add_topic('/r1/cmd_vel', 'geometry_msgs/msg/TwistStamped')
        omega = rng.choice([50.0, 1e5, -1e5, 1e300])
        for j in range(rng.randrange(20, 200)):
            writer.write('/r1/cmd_vel', j * 10_000_000, command_cdr(j * 10_000_000, omega))
        foreign = k % 2 == 1
        if foreign:
            writer.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
            writer.write('/diagnostics', 5_000_000, _diagnostics(rng.choice(
                ['spoof', 'checker', 'checker: r1 (foreign)']), '1e308'))
        writer.close()
        yield _analyze('no w_max known', path, folder, k, 'answer', ('not judged',))
        stamp = rng.randrange(20, 180) * 10_000_000
        name = rng.choice(['robot1', 'robot2', 'robot3'])
        track = real.robots[name]
        j = int(round(stamp / 1e7))
        forged = odometry_cdr(stamp, x=float(track.x[j]) + rng.uniform(0.2, 2.0),
                              y=float(track.y[j]))
        bag = _bag_with(clean, folder / f'forged{k}', [(f'/{name}/odom', stamp - 1, forged)])
        yield _analyze('forged stamp', bag, folder, k, 'answer',
                       ('disagree|far from its neighbours',))
        value = rng.choice([-math.inf, math.inf, math.nan])
        bag = _bag_with(clean, folder / f'nonfinite{k}',
                        [(f'/{name}/cmd_vel', stamp + 1, command_cdr(stamp + 1, value))])
        yield _analyze('non-finite command', bag, folder, k, 'answer', ('non-finite',))
        jump = rng.uniform(6.0, 9.9)
        extra = [(f'/{name}/odom', int(round(float(track.t[i]) * 1e9)) - 1,
                  odometry_cdr(int(round(float(track.t[i]) * 1e9)),
                               x=float(track.x[i]) + jump, y=float(track.y[i])))
                 for i in range(5, track.t.size - 5, rng.choice([7, 10, 13]))]
        bag = _bag_with(clean, folder / f'jumps{k}', extra)
        yield _analyze('odometry jumps', bag, folder, k, 'answer', ('far from its neighbours',))
        far = rng.choice([10**14, 2 * 10**14, 2 * 10**18])
        lone = [('/formation/leader/odom', t, odometry_cdr(t, x=10.0, y=0.0))
                for t in (0, 10_000_000, 20_000_000, far)]
        bag = _bag_with(clean, folder / f'lone{k}', lone, drop=('/formation/leader/odom',))
        yield _analyze('stream beyond the run', bag, folder, k, 'answer', ('outside the run',))
        shift = rng.choice([10**12, 2 * 10**18, 992 * 10**9])
        moved = [(m_topic, t + shift, _shifted(data, shift))
                 for m_topic, t, data in _topic_messages(clean, f'/{name}/odom')]
        bag = _bag_with(clean, folder / f'shifted{k}', moved, drop=(f'/{name}/odom',))
        yield _analyze('follower stream far away', bag, folder, k, 'answer', ('outside',))
        bag = _bag_with(clean, folder / f'bombcfg{k}', [], custom={
            **real.custom_data, 'formation_control.scenario':
                EX2.read_text() + ''.join('    ' + line + '\n' for line in BOMB.splitlines())})
        yield _analyze('alias bomb in the recorded config', bag, folder, k, 'answer',
                       ('alias', 'not valid here'))
        bag = _bag_with(clean, folder / f'bombmeta{k}', [])
        meta = bag / 'metadata.yaml'
        meta.write_text(BOMB + meta.read_text())
        yield _analyze('alias bomb in metadata.yaml', bag, folder, k, 'refuse', ('alias',))
        bag = _bag_with(clean, folder / f'files{k}', [])
        meta = bag / 'metadata.yaml'
        document = yaml.safe_load(meta.read_text())
        info = document['rosbag2_bagfile_information']
        trick = rng.choice(['loop', 'nul', 'outside', 'missing'])
        if trick == 'loop':
            (bag / 'loop.mcap').symlink_to(bag / 'loop.mcap')
            info['relative_file_paths'] = ['loop.mcap']
        else:
            info['relative_file_paths'] = [{'nul': 'a\0b.mcap', 'outside': '../../etc/passwd',
                                            'missing': 'gone.mcap'}[trick]]
        meta.write_text(yaml.safe_dump(document))
        yield _analyze(f'metadata file list ({trick})', bag, folder, k, 'refuse')
        yield _analyze('chunk bomb', _chunk_bomb(folder / f'chunk{k}.mcap',
                                                 rng.choice([200, 800])), folder, k, 'either')
        robots = rng.choice([150, 300, 3000])
        path = folder / f'many{k}'
        writer = BagWriter(path, compression='none', chunk_size=1 << 22)
        for r in range(robots):
            writer.add_topic(f'/r{r}/odom', 'nav_msgs/msg/Odometry')
        for step in range(3):
            for r in range(robots):
                writer.write(f'/r{r}/odom', step * 10_000_000,
                             odometry_cdr(step * 10_000_000, x=float(r), y=0.0))
        writer.close()
        yield _analyze('many robots', path, folder, k, 'answer',
                       ('left out',) if robots > 200 else ())
        yield _tf_chain(folder, k, rng.choice([1000, 100_000]))
        cut = folder / f'cut{k}.mcap'
        whole = next(clean.glob('*.mcap')).read_bytes()
        cut.write_bytes(whole[:rng.randrange(len(whole) // 4, len(whole) - 10)])
        yield _analyze('truncated file', cut, folder, k, 'either')
        noise = folder / f'noise{k}.mcap'
        noise.write_bytes(rng.randbytes(rng.randrange(0, 100_000)))
        yield _analyze('random bytes', noise, folder, k, 'refuse')
    del read_params_file, run_custom_data


def _topic_messages(bag: Path, topic: str) -> List[Tuple[str, int, bytes]]:
    from formation_control.bag.reader import read_raw
    return [(m.topic, m.log_time, m.data) for m in read_raw(bag).messages if m.topic == topic]


def _shifted(data: bytes, shift: int) -> bytes:
    """An Odometry CDR with its header stamp moved by ``shift`` [ns]."""
    import struct
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    total = sec * 1_000_000_000 + nanosec + shift
    sec, nanosec = divmod(total, 1_000_000_000)
    sec = max(min(sec, 2**31 - 1), -2**31)
    return data[:4] + struct.pack('<iI', sec, nanosec) + data[12:]


def _diagnostics(name: str, omega_max: str) -> bytes:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message
    msg = DiagnosticArray()
    status = DiagnosticStatus(name=name, message='ok')
    status.values = [KeyValue(key='omega_max', value=omega_max)]
    msg.status = [status]
    return bytes(serialize_message(msg))


def _chunk_bomb(path: Path, megabytes: int) -> Path:
    from mcap.writer import CompressionType, Writer
    with path.open('wb') as handle:
        writer = Writer(handle, compression=CompressionType.ZSTD, chunk_size=1 << 31)
        writer.start()
        schema = writer.register_schema('std_msgs/msg/String', 'ros2msg', b'string data')
        channel = writer.register_channel('/x', 'cdr', schema)
        writer.add_message(channel, 0, bytes(megabytes << 20), 0)
        writer.finish()
    return path


def _tf_chain(folder: Path, k: int, frames: int) -> Case:
    """One /tf message chaining ``frames`` frames, under a robot's odometry (pose from TF)."""
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import serialize_message
    from tf2_msgs.msg import TFMessage
    from formation_control.bag.writer import BagWriter
    from messages import odometry_cdr
    msg = TFMessage()
    parent = 'world'
    for i in range(frames):
        t = TransformStamped()
        t.header.frame_id, t.child_frame_id = parent, f'f{i}'
        t.transform.rotation.w = 1.0
        msg.transforms.append(t)
        parent = f'f{i}'
    last = TransformStamped()
    last.header.frame_id, last.child_frame_id = parent, 'r1/base_link'
    last.transform.rotation.w = 1.0
    msg.transforms.append(last)
    path = folder / f'tfchain{k}'
    writer = BagWriter(path, compression='none', chunk_size=1 << 22)
    writer.add_topic('/tf', 'tf2_msgs/msg/TFMessage')
    writer.add_topic('/r1/odom', 'nav_msgs/msg/Odometry')
    writer.write('/tf', 0, bytes(serialize_message(msg)))
    for step in range(50):
        writer.write('/r1/odom', step * 10_000_000, odometry_cdr(step * 10_000_000))
    writer.close()
    return _analyze('TF chain', path, folder, k, 'either', extra=['--pose-source', 'tf'])


__all__ = ['bag_families', 'MODULE']
