"""Bags as input, without a graph: unknown and undecodable types are skipped, corrupt input is one
line and exit 2, a split bag and a lone .mcap are read."""
import functools
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.writer import Writer as McapWriter
from nav_msgs.msg import Odometry
from rosbags.highlevel import AnyReader

from formation_control.bag.reader import BagReadError, read_bag
from formation_control.bag.schemas import typestore
from formation_control.bag.writer import BagWriter
from formation_control.cli import analyze

ODOM = 'nav_msgs/msg/Odometry'


def _odom_bytes(x, t):
    store = typestore()
    msg = store.deserialize_cdr(_empty_odom(), ODOM)
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int(round((t % 1) * 1e9))
    msg.pose.pose.position.x = x
    msg.pose.pose.orientation.w = 1.0
    return bytes(store.serialize_cdr(msg, ODOM))


@functools.lru_cache(maxsize=1)
def _empty_odom():
    from rclpy.serialization import serialize_message
    return serialize_message(Odometry())


def test_unknown_and_undecodable_types_are_skipped_not_fatal(tmp_path, capsys):
    path = tmp_path / 'foreign.mcap'
    msgdef, _ = __import__('formation_control.bag.schemas', fromlist=['definition']) \
        .definition(ODOM)
    with path.open('wb') as f:
        w = McapWriter(f)
        w.start(profile='ros2', library='test')
        odom = w.register_schema(ODOM, 'ros2msg', msgdef.encode())
        blob = w.register_schema('acme_msgs/msg/Blob', 'ros2msg', b'uint8[] payload\nint32 a')
        junk = w.register_schema('acme_msgs/msg/Junk', 'ros2msg', b'%% not a message !!')
        nodef = w.register_schema('acme_msgs/msg/Opaque', 'ros2msg', b'')
        ch_odom = w.register_channel('/robot1/odom', 'cdr', odom)
        ch_blob = w.register_channel('/acme/blob', 'cdr', blob)
        ch_junk = w.register_channel('/robot2/odom', 'cdr', junk)
        ch_nodef = w.register_channel('/acme/opaque', 'cdr', nodef)
        for i in range(50):
            t = i * 10_000_000
            w.add_message(ch_odom, log_time=t, publish_time=t, data=_odom_bytes(float(i), t / 1e9))
            w.add_message(ch_blob, log_time=t, publish_time=t, data=b'\x00\x01\x00\x00' * 3)
            w.add_message(ch_junk, log_time=t, publish_time=t, data=b'\x00\x01\x00\x00xx')
            w.add_message(ch_nodef, log_time=t, publish_time=t, data=b'\x00\x01\x00\x00')
        w.finish()
    bag = read_bag(path)
    assert bag.topics['/acme/blob'].count == 50 and bag.topics['/acme/opaque'].count == 50
    assert '/robot2/odom' in bag.skipped
    assert list(bag.robots) == ['robot1']
    np.testing.assert_allclose(bag.robots['robot1'].x, np.arange(50.0))
    assert analyze.main([str(path), '--out', str(tmp_path / 'r'), '--no-plots']) == 0
    assert '/robot2/odom' in (tmp_path / 'r' / 'report.md').read_text()


@pytest.mark.parametrize('kind', ['garbage_file', 'garbage_in_bag', 'bad_metadata',
                                  'empty_dir', 'missing', 'not_mcap'])
def test_corrupt_input_exit_2_one_line_no_traceback(tmp_path, kind):
    target = tmp_path / 'bag'
    if kind == 'garbage_file':
        target = tmp_path / 'x.mcap'
        target.write_bytes(os.urandom(5000))
    elif kind == 'garbage_in_bag':
        target.mkdir()
        (target / 'bag_0.mcap').write_bytes(b'\x89MCAP0\r\n' + os.urandom(3000))
    elif kind == 'bad_metadata':
        target.mkdir()
        (target / 'metadata.yaml').write_text('rosbag2_bagfile_information: [1, 2\n')
        (target / 'bag_0.mcap').write_bytes(b'')
    elif kind == 'empty_dir':
        target.mkdir()
    elif kind == 'not_mcap':
        target = tmp_path / 'run.db3'
        target.write_bytes(b'SQLite format 3\x00')
    proc = subprocess.run([sys.executable, '-m', 'formation_control.cli.analyze', str(target),
                           '--out', str(tmp_path / 'out')], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith('analyze: '), proc.stderr
    assert 'Traceback' not in proc.stderr
    with pytest.raises(BagReadError):
        read_bag(target)


def test_split_bag_and_lone_mcap(tmp_path):
    bag_dir = tmp_path / 'split'
    writer = BagWriter(bag_dir, compression='zstd', chunk_size=1024, max_bag_size=20_000)
    writer.add_topic('/robot1/odom', ODOM)
    for i in range(600):
        writer.write('/robot1/odom', i * 10_000_000, _odom_bytes(float(i), i * 0.01))
    writer.close()
    files = sorted(bag_dir.glob('*.mcap'))
    assert len(files) > 1
    meta = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['relative_file_paths'] == [f.name for f in sorted(files, key=lambda p: int(
        p.stem.rsplit('_', 1)[1]))]
    with AnyReader([bag_dir]) as reader:
        assert sum(1 for _ in reader.messages()) == 600
    np.testing.assert_allclose(read_bag(bag_dir).robots['robot1'].x, np.arange(600.0))
    lone = read_bag(Path(bag_dir / f'{bag_dir.name}_0.mcap'))
    assert not lone.truncated
    n = lone.robots['robot1'].x.size
    assert 0 < n < 600
    np.testing.assert_allclose(lone.robots['robot1'].x, np.arange(float(n)))
