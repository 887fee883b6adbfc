"""The rosbag2 MCAP writer: read back by rosbags (AnyReader) and by mcap with CRC checks."""
import pytest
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


@pytest.mark.parametrize('compression', ['zstd', 'none'])
@pytest.mark.parametrize('runs', [False, True])
def test_the_fast_message_path_writes_the_same_file_as_mcap(tmp_path, compression, runs):
    """add_message_fast (one message) and add_messages_fast (runs of 1 to 150 messages, which
    cross chunk boundaries inside a run) against mcap's own add_message: the same bytes, over
    several chunks and channels, with out-of-order log times."""
    import io
    import random
    from mcap.writer import CompressionType, Writer
    from formation_control.bag.writer import add_message_fast, add_messages_fast
    kinds = {'zstd': CompressionType.ZSTD, 'none': CompressionType.NONE}
    files = []
    for fast in (False, True):
        stream = io.BytesIO()
        writer = Writer(stream, chunk_size=4096, compression=kinds[compression])
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema(name='std_msgs/msg/String', encoding='ros2msg',
                                        data=b'string data')
        channels = [writer.register_channel(topic=f'/t{i}', message_encoding='cdr',
                                            schema_id=schema) for i in range(3)]
        rng = random.Random(7)
        messages = []
        for k in range(2000):
            channel = rng.choice(channels)
            log_time = 1_000_000 * k + rng.randrange(-5_000_000, 5_000_000) + 10**12
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 200)))
            messages.append((channel, log_time, data, log_time + 3, k))
        sizes = random.Random(3)
        while messages:
            if not fast:
                channel, log_time, data, publish_time, k = messages.pop(0)
                writer.add_message(channel_id=channel, log_time=log_time, data=data,
                                   publish_time=publish_time, sequence=k)
            elif runs:
                count = sizes.randrange(1, 150)
                add_messages_fast(writer, messages[:count])
                del messages[:count]
            else:
                add_message_fast(writer, *messages.pop(0))
        writer.finish()
        files.append(stream.getvalue())
    assert len(files[0]) > 50_000 and files[0] == files[1]


def test_every_closed_chunk_is_on_disk_before_the_bag_is_closed(tmp_path):
    """A run cut short (a crash, a SIGKILL) keeps every chunk closed so far: the writer flushes
    when a chunk closes (it learns that from the mcap writer's chunk count, not the file
    position), and not before."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader
    import io
    bag = tmp_path / 'cut'
    writer = BagWriter(bag, compression='zstd', chunk_size=1024)
    writer.add_topic('/formation/leader_pose', 'geometry_msgs/msg/PoseStamped')
    path = bag / 'cut_0.mcap'

    def chunks_on_disk():
        data = path.read_bytes()
        records = StreamReader(io.BytesIO(data), skip_magic=False, emit_chunks=True)
        found = 0
        try:
            for record in records.records:
                found += isinstance(record, Chunk)
        except Exception:   # noqa: BLE001 - the file ends mid-record: what a crash leaves
            pass
        return found
    stats = writer.files[-1].writer._Writer__statistics
    for i in range(300):
        writer.write('/formation/leader_pose', 1_000_000 * i, _pose_bytes(float(i)))
        assert chunks_on_disk() == stats.chunk_count     # every closed chunk, at once
    assert stats.chunk_count > 5
    writer.close()
