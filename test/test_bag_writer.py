"""The rosbag2 MCAP writer: read back by rosbags (AnyReader) and by mcap with CRC checks."""
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from formation_control.bag.writer import BagWriter

STORE = get_typestore(Stores.ROS2_JAZZY)


def _pose_bytes(x):
    Pose = STORE.types['geometry_msgs/msg/PoseStamped']
    Header = STORE.types['std_msgs/msg/Header']
    Time = STORE.types['builtin_interfaces/msg/Time']
    P = STORE.types['geometry_msgs/msg/Pose']
    Point = STORE.types['geometry_msgs/msg/Point']
    Q = STORE.types['geometry_msgs/msg/Quaternion']
    msg = Pose(Header(Time(1, 0), 'world'), P(Point(x, 0.0, 0.0), Q(0.0, 0.0, 0.0, 1.0)))
    return bytes(STORE.serialize_cdr(msg, 'geometry_msgs/msg/PoseStamped'))


def test_write_and_read_back_by_two_readers(tmp_path):
    bag = tmp_path / 'run'
    writer = BagWriter(bag, compression='zstd', chunk_size=1024)
    writer.add_topic('/formation/leader_pose', 'geometry_msgs/msg/PoseStamped')
    writer.add_topic('/robot1/cmd_vel', 'geometry_msgs/msg/TwistStamped')
    for i in range(200):
        writer.write('/formation/leader_pose', 1_000_000 * i, _pose_bytes(float(i)))
    writer.close()
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'run_0.mcap']
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts == {'/formation/leader_pose': 200, '/robot1/cmd_vel': 0}
    assert meta['duration']['nanoseconds'] == 199_000_000
    with AnyReader([bag]) as reader:
        xs = [reader.deserialize(raw, c.msgtype).pose.position.x
              for c, _, raw in reader.messages()]
    assert xs == [float(i) for i in range(200)]
    with (bag / 'run_0.mcap').open('rb') as f:
        mreader = make_reader(f, validate_crcs=True)
        summary = mreader.get_summary()
        assert summary.statistics.chunk_count > 5
        assert sum(1 for _ in mreader.iter_messages()) == 200
        schema = next(iter(summary.schemas.values()))
        assert schema.encoding == 'ros2msg'


def test_split_by_size(tmp_path):
    bag = tmp_path / 'split'
    writer = BagWriter(bag, compression='lz4', chunk_size=512, max_bag_size=4096)
    writer.add_topic('/formation/leader_pose', 'geometry_msgs/msg/PoseStamped')
    for i in range(500):
        writer.write('/formation/leader_pose', 1000 * i, _pose_bytes(float(i)))
    writer.close()
    files = sorted(p.name for p in bag.glob('*.mcap'))
    assert len(files) > 1 and files[0] == 'split_0.mcap'
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) == 500
