"""The recorder as a process (SIGINT close, SIGKILL truncation, empty bag) and the bag reader /
analyze on odd bags (unknown types, corrupt files, split bags, a lone .mcap)."""
import signal
import subprocess
import time

import numpy as np
import rclpy
import pytest
import yaml
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.qos import QoSProfile

from formation_control.bag.reader import read_bag
from formation_control.cli import analyze
from formation_control.nodes.plumbing.qos import STATE_QOS

#: deep enough that a burst never overwrites an unacknowledged sample
QOS = QoSProfile(depth=5000, reliability=STATE_QOS.reliability)

ODOM = 'nav_msgs/msg/Odometry'


def start_recorder(env, out, *params):
    args = ['ros2', 'run', 'formation_control', 'recorder', '--ros-args', '-p',
            f'output:={out}']
    for p in params:
        args += ['-p', p]
    proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    return proc


def publish_odom(env, count, until_subscribed=20.0):
    """Publish ``count`` odometry messages on /robot1/odom (domain of ``env``)."""
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(env['ROS_DOMAIN_ID']))
    node = rclpy.create_node('odom_source', context=ctx)
    pub = node.create_publisher(Odometry, '/robot1/odom', QOS)
    try:
        deadline = time.monotonic() + until_subscribed
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pub.get_subscription_count() > 0, 'recorder never subscribed'
        time.sleep(0.3)
        for i in range(count):
            msg = Odometry()
            msg.header.stamp.sec = i // 100
            msg.header.stamp.nanosec = (i % 100) * 10_000_000
            msg.pose.pose.position.x = float(i)
            msg.pose.pose.orientation.w = 1.0
            pub.publish(msg)
            if i % 50 == 49:
                time.sleep(0.01)
        time.sleep(0.5)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_sigint_closes_the_bag_with_every_message(ros_env, tmp_path):
    out = tmp_path / 'bag'
    proc = start_recorder(ros_env, out, 'chunk_size:=4096')
    publish_odom(ros_env, 600)
    proc.send_signal(signal.SIGINT)
    log, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, log
    assert '600 messages written, 600 received' in log
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts['/robot1/odom'] == 600
    bag = read_bag(out)
    assert not bag.truncated
    np.testing.assert_allclose(bag.robots['robot1'].x, np.arange(600.0))


def test_sigkill_leaves_a_readable_truncated_bag(ros_env, tmp_path, capsys):
    out = tmp_path / 'bag'
    proc = start_recorder(ros_env, out, 'chunk_size:=2048', 'compression:=lz4')
    publish_odom(ros_env, 1500)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    assert not (out / 'metadata.yaml').exists()
    bag = read_bag(out)
    assert bag.truncated and bag.truncation_reason
    x = bag.robots['robot1'].x
    assert 100 < x.size <= 1500
    np.testing.assert_allclose(x, np.arange(float(x.size)))      # a prefix, nothing garbled
    assert analyze.main([str(out), '--out', str(tmp_path / 'report'), '--no-plots']) == 0
    assert 'truncated' in capsys.readouterr().err
    assert 'Truncated bag' in (tmp_path / 'report' / 'report.md').read_text()


def test_empty_bag(ros_env, tmp_path, capsys):
    out = tmp_path / 'bag'
    proc = start_recorder(ros_env, out)
    time.sleep(2.0)
    proc.send_signal(signal.SIGINT)
    log, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, log
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == 0
    bag = read_bag(out)
    assert bag.robots == {} and not bag.truncated
    with pytest.raises(SystemExit) as caught:
        analyze.main([str(out), '--out', str(tmp_path / 'report')])
    assert caught.value.code == 2 and 'no robot data' in capsys.readouterr().err


def test_recorder_refuses_existing_output(ros_env, tmp_path):
    proc = subprocess.run(['ros2', 'run', 'formation_control', 'recorder', '--ros-args', '-p',
                           f'output:={tmp_path}'], env=ros_env, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    assert 'output' in proc.stderr and 'exists' in proc.stderr
    assert 'Traceback' not in proc.stderr
