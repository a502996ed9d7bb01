"""Recorder and player as real processes over real DDS (an isolated domain, every child
stopped by PID): what is published is what the independent readers decode; a SIGKILL leaves a
bag readable up to its last chunk that reindex repairs; replay keeps the recorded timing at
--rate 1 and runs 10x faster at --rate 10; record -> play -> record gives the same messages."""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from bag_oracles import mcap_ros2_messages, rosbags_messages, same
from ros_isolation import Processes, ros_env, use_isolated_ros_domain  # noqa: E402

pytestmark = pytest.mark.ros        # every test starts processes

BAG_CMD = str(Path(sys.executable).parent / 'bldc_bag')
N = 120


@pytest.fixture(scope='module')
def ros():
    use_isolated_ros_domain()
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bag_test_publisher', context=context)
    yield rclpy, node
    node.destroy_node()
    rclpy.shutdown(context=context)


@pytest.fixture(scope='module')
def procs():
    with Processes() as p:
        yield p


def wait_matched(rclpy, node, publishers, timeout=15.0):
    deadline = time.monotonic() + timeout
    while not all(p.get_subscription_count() > 0 for p in publishers):
        assert time.monotonic() < deadline, 'recorder never subscribed'
        time.sleep(0.02)


def stop_recorder(rec) -> None:
    rec.send_signal(signal.SIGINT)
    output, _ = rec.communicate(timeout=15)
    assert rec.returncode == 0, output


def start_recorder(procs, out: Path, *args: str):
    return procs.start([BAG_CMD, 'record', '-o', str(out), *args], env=ros_env())


def published_messages():
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
    rng = random.Random(7)
    out = []
    for i in range(N):
        js = JointState(name=['rotor'], position=[i * 0.1], velocity=[rng.random()], effort=[])
        js.header.stamp.sec, js.header.stamp.nanosec = i, 1000 * i
        tm = Float64MultiArray(data=[float(i), rng.random(), rng.random(),
                                     float(i) + 0.5, rng.random(), rng.random()])
        tm.layout.dim = [MultiArrayDimension(label='samples', size=2, stride=6),
                         MultiArrayDimension(label='t,ia,ib', size=3, stride=3)]
        out.append(('/test/joint_states', js))
        out.append(('/test/telemetry', tm))
        out.append(('/test/text', String(data=f'text {i} ' + 'x' * rng.randrange(40))))
    return out


@pytest.fixture(scope='module')
def recorded(ros, procs, tmp_path_factory):
    """A live recording of N messages on each of three topics, published at irregular
    intervals; (bag path, published messages)."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, String
    rclpy, node = ros
    out = tmp_path_factory.mktemp('rec') / 'live'
    rec = start_recorder(procs, out, '-e', '^/test/')
    # Deep histories, and every message acknowledged before the recorder stops: what is
    # published is what must be in the bag, however slow a loaded machine makes the recorder.
    pubs = {'/test/joint_states': node.create_publisher(JointState, '/test/joint_states', 1000),
            '/test/telemetry': node.create_publisher(Float64MultiArray, '/test/telemetry', 1000),
            '/test/text': node.create_publisher(String, '/test/text', 1000)}
    wait_matched(rclpy, node, pubs.values())
    messages = published_messages()
    rng = random.Random(3)
    for k, (topic, msg) in enumerate(messages):
        pubs[topic].publish(msg)
        if k % 3 == 2:
            time.sleep(rng.uniform(0.002, 0.012))
    from rclpy.duration import Duration
    for pub in pubs.values():
        assert pub.wait_for_all_acked(Duration(seconds=30)), 'the recorder never acknowledged'
    time.sleep(0.5)
    stop_recorder(rec)
    return out, messages


def test_recording_is_decoded_by_both_readers(recorded):
    bag, messages = recorded
    for reader in (rosbags_messages, mcap_ros2_messages):
        got = reader(bag)
        assert len(got) == len(messages)
        for topic in {t for t, _ in messages}:
            sent = [m for t, m in messages if t == topic]
            back = [d for t, _, d in got if t == topic]
            assert len(back) == len(sent) == N
            assert all(same(d, m) for d, m in zip(back, sent, strict=True)), topic
    info = subprocess.run([BAG_CMD, 'info', str(bag)], capture_output=True, text=True)
    assert info.returncode == 0, info.stderr
    assert 'Complete:     yes' in info.stdout and 'Lossless:     yes' in info.stdout
    check = subprocess.run([BAG_CMD, 'check', str(bag)], capture_output=True, text=True)
    assert check.returncode == 0, check.stderr


def test_sigkill_leaves_a_readable_bag_that_reindex_repairs(ros, procs, tmp_path):
    from std_msgs.msg import String

    from bldc_sim_pkg.bag import open_bag
    rclpy, node = ros
    out = tmp_path / 'killed'
    rec = start_recorder(procs, out, '--topics', '/test/kill', '--chunk-size', '2000',
                         '--flush-interval', '0')
    pub = node.create_publisher(String, '/test/kill', 10)
    wait_matched(rclpy, node, [pub])
    for i in range(1000):
        pub.publish(String(data=f'message {i:05d}'))
        if i % 50 == 49:
            time.sleep(0.005)
    time.sleep(0.5)
    rec.send_signal(signal.SIGKILL)
    rec.wait()
    assert not (out / 'metadata.yaml').exists()
    info = subprocess.run([BAG_CMD, 'info', str(out)], capture_output=True, text=True)
    assert info.returncode == 2 and 'reindex' in info.stderr
    kept = [m.data for m in open_bag(out).messages()]
    assert 500 < len(kept) < 1000                 # everything but the last open chunk
    fix = subprocess.run([BAG_CMD, 'reindex', str(out)], capture_output=True, text=True)
    assert fix.returncode == 0, fix.stderr
    got = rosbags_messages(out)
    assert [d.data for _, _, d in got] == [f'message {i:05d}' for i in range(len(kept))]
    check = subprocess.run([BAG_CMD, 'check', str(out)], capture_output=True, text=True)
    assert check.returncode == 0, check.stderr


def replay(procs, bag: Path, out: Path, *args: str) -> None:
    rec = start_recorder(procs, out, '-e', '^/test/')
    # A publisher that sees its reader may still be seen by it a moment later (discovery is
    # two-sided): give both sides time at the start, and the last messages time at the end.
    player = procs.start([BAG_CMD, 'play', str(bag), '--wait-for-subscribers', '--delay', '0.5',
                          *args], env=ros_env())
    try:
        output, _ = player.communicate(timeout=30)
    finally:
        Processes.stop(player)
    assert player.returncode == 0, output
    time.sleep(1.0)
    stop_recorder(rec)


def log_times(bag: Path) -> np.ndarray:
    return np.array([t for _, t, _ in mcap_ros2_messages(bag)], dtype=np.int64)


def pace(recorded: np.ndarray, replayed: np.ndarray) -> float:
    """The Theil-Sen slope of replayed against recorded log times."""
    i, j = np.triu_indices(len(recorded), k=1)
    dt = (recorded[j] - recorded[i]).astype(float)
    keep = dt > 0
    return float(np.median((replayed[j] - replayed[i])[keep] / dt[keep]))


def test_replay_round_trip_and_timing(recorded, procs, tmp_path):
    bag, messages = recorded
    again = tmp_path / 'again'
    replay(procs, bag, again)
    got = rosbags_messages(again)
    assert len(got) == len(messages)
    for topic in {t for t, _ in messages}:
        sent = [m for t, m in messages if t == topic]
        back = [d for t, _, d in got if t == topic]
        assert all(same(d, m) for d, m in zip(back, sent, strict=True)), topic
    # Timing on a shared machine: the pace is the median slope between pairs of messages
    # (received time against recorded time), so a message delivered late, which a loaded machine
    # does (the first one most of all), moves it little. A message is never sent before its
    # time, and a faster rate makes the replay proportionally faster.
    recorded_times = log_times(bag)
    assert pace(recorded_times, log_times(again)) >= 0.9
    fast = tmp_path / 'fast'
    replay(procs, bag, fast, '--rate', '10')
    assert 0.09 <= pace(recorded_times, log_times(fast)) < 0.5
