"""The recorder's and player's options as real processes (an isolated domain, every child
stopped by PID): player -m/--remap, --start-offset and -d/--delay under a recorder's -e/-x,
--topics and --loop, --clock (a use_sim_time node follows the bag time; a --use-sim-time
recorder stamps with it), --start-paused then resume; recorder --start-paused then resume by
SIGUSR1 and by ~/resume, --storage-preset-profile zstd_fast, -b/--max-bag-size and
-d/--max-bag-duration splitting a live recording, and the old spellings of those flags."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import pytest
from bag_oracles import mcap_ros2_messages, rosbags_messages
from ros_isolation import Processes, ros_env, use_isolated_ros_domain  # noqa: E402

pytestmark = pytest.mark.ros        # every test starts processes

BAG_CMD = str(Path(sys.executable).parent / 'bldc_bag')
T0 = 1000 * 10**9                  # bag time of the source bags' first message
STEP = 20 * 10**6                  # 20 ms between messages of one topic
N = 50


@pytest.fixture(scope='module')
def ros():
    use_isolated_ros_domain()
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bag_options_test', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    yield rclpy, context, node, executor
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)


@pytest.fixture
def procs():
    with Processes() as p:
        yield p


@pytest.fixture(scope='module')
def source(tmp_path_factory) -> Path:
    """Topics /opt/a and /opt/b, N String messages each, STEP apart from bag time T0."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from bldc_sim_pkg.bag import BagWriter
    path = tmp_path_factory.mktemp('src') / 'source'
    with BagWriter(path) as writer:
        writer.add_topic('/opt/a', 'std_msgs/msg/String')
        writer.add_topic('/opt/b', 'std_msgs/msg/String')
        for i in range(N):
            writer.write('/opt/a', serialize_message(String(data=f'a{i}')), T0 + i * STEP)
            writer.write('/opt/b', serialize_message(String(data=f'b{i}')), T0 + i * STEP + 1)
    return path


def spin_for(executor, seconds: float, until=lambda: False) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not until():
        executor.spin_once(timeout_sec=0.01)


def record(procs, out: Path, *args: str):
    return procs.start([BAG_CMD, 'record', '-o', str(out), *args], env=ros_env())


def finish(child) -> str:
    child.send_signal(signal.SIGINT)
    output, _ = child.communicate(timeout=15)
    assert child.returncode == 0, output
    return output


def play(procs, *args: str):
    return procs.start([BAG_CMD, 'play', *args], env=ros_env())


def texts(bag: Path) -> list[tuple[str, str]]:
    return [(topic, msg.data) for topic, _, msg in rosbags_messages(bag)]


def wait_subscribed(node, topic: str, timeout: float = 15.0) -> None:
    deadline = time.monotonic() + timeout
    while not node.get_subscriptions_info_by_topic(topic):
        assert time.monotonic() < deadline, f'nobody subscribed to {topic}'
        time.sleep(0.02)


def test_player_remap_and_start_offset_under_an_exclude_regex(ros, source, procs, tmp_path):
    rclpy, context, node, executor = ros
    from std_msgs.msg import String
    out = tmp_path / 'again'
    # Both topics are played and both match -e; -x keeps /opt/b out of the bag. The player
    # waits for a subscriber on each: the recorder's on /opt/renamed, this one on /opt/b.
    rec = record(procs, out, '-e', '^/opt/', '-x', '^/opt/b$')
    listener = rclpy.create_node('opt_b_listener', context=context)
    listener.create_subscription(String, '/opt/b', lambda msg: None, 100)
    try:
        player = play(procs, str(source), '-m', '/opt/a:=/opt/renamed', '--start-offset',
                      '0.5', '--wait-for-subscribers', '-d', '0.3')
        output, _ = player.communicate(timeout=30)
        assert player.returncode == 0, output
    finally:
        listener.destroy_node()
    time.sleep(0.3)
    finish(rec)
    got = texts(out)
    assert {t for t, _ in got} == {'/opt/renamed'}
    assert [d for _, d in got] == [f'a{i}' for i in range(25, N)]    # 0.5 s = 25 steps


def wait_published(node, topic: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not node.get_publishers_info_by_topic(topic):
        assert time.monotonic() < deadline, f'nobody publishes {topic}'
        time.sleep(0.02)


def test_player_loop_plays_again(ros, source, procs, tmp_path):
    rclpy, context, node, executor = ros
    out = tmp_path / 'looped'
    rec = record(procs, out, '--topics', '/opt/b')
    player = play(procs, str(source), '--topics', '/opt/b', '--loop', '--rate', '10',
                  '--wait-for-subscribers', '--delay', '0.3')
    # Both up (a loaded machine can take seconds to start them), then a few passes.
    wait_subscribed(node, '/opt/b', timeout=30.0)
    wait_published(node, '/opt/b')
    time.sleep(3.0)                        # the bag lasts 0.1 s at rate 10
    finish(player)
    time.sleep(0.3)
    finish(rec)
    got = [d for _, d in texts(out)]
    assert len(got) > 3 * N
    first = got.index('b0')
    assert got[first:first + 2 * N] == [f'b{i}' for i in range(N)] * 2


def test_player_clock_drives_sim_time_nodes_and_the_recorder(ros, source, procs, tmp_path):
    rclpy, context, node, executor = ros
    from rclpy.parameter import Parameter
    listener = rclpy.create_node('sim_listener', context=context, parameter_overrides=[
        Parameter('use_sim_time', value=True)])
    executor.add_node(listener)
    try:
        out = tmp_path / 'simtime'
        rec = record(procs, out, '--topics', '/opt/a', '--use-sim-time')
        player = play(procs, str(source), '--topics', '/opt/a', '--clock', '50',
                      '--wait-for-subscribers', '--start-paused')
        # Resumed only once this process sees the player's /clock and the recorder's /opt/a
        # (discovery is two-sided: a moment more for the other side), so how fast discovery
        # is on this machine does not decide how much of the replay the listener sees.
        spin_for(executor, 20, until=lambda: listener.count_publishers('/clock') > 0 and bool(
            node.get_subscriptions_info_by_topic('/opt/a')))
        assert listener.count_publishers('/clock') > 0
        spin_for(executor, 0.5)
        player.send_signal(signal.SIGUSR1)
        seen: list[int] = []
        deadline = time.monotonic() + 20
        while player.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
            now = listener.get_clock().now().nanoseconds
            if now:
                seen.append(now)
        output, _ = player.communicate(timeout=10)
        assert player.returncode == 0, output
        time.sleep(0.3)
        finish(rec)
    finally:
        executor.remove_node(listener)
        listener.destroy_node()
    # The listener's clock followed the bag time: inside it, moving forward, most of it seen.
    assert len(seen) > 20
    assert all(T0 <= t <= T0 + N * STEP for t in seen)
    assert seen == sorted(seen) and seen[-1] - seen[0] > 0.6 * (N - 1) * STEP
    # The recorder stamped with /clock: log_time is bag time, not wall time.
    times = [t for _, t, _ in mcap_ros2_messages(out)]
    assert len(times) == N
    assert all(T0 - STEP <= t <= T0 + N * STEP for t in times)
    assert times[-1] - times[0] > 0.6 * (N - 1) * STEP


def test_player_start_paused_then_resumed(ros, source, procs):
    rclpy, context, node, executor = ros
    from std_msgs.msg import String
    got: list[str] = []
    sub = node.create_subscription(String, '/opt/a', lambda m: got.append(m.data), 100)
    try:
        player = play(procs, str(source), '--topics', '/opt/a', '--start-paused')
        spin_for(executor, 15, until=lambda: sub.get_publisher_count() > 0)
        assert sub.get_publisher_count() > 0
        spin_for(executor, 1.5)
        assert got == []                                  # paused: nothing published
        player.send_signal(signal.SIGUSR1)
        spin_for(executor, 10, until=lambda: len(got) == N)
        assert got == [f'a{i}' for i in range(N)]
        output, _ = player.communicate(timeout=10)
        assert player.returncode == 0, output
    finally:
        node.destroy_subscription(sub)


def call_trigger(rclpy, node, executor, service: str) -> None:
    from std_srvs.srv import Trigger
    client = node.create_client(Trigger, service)
    try:
        spin_for(executor, 15, until=client.service_is_ready)
        assert client.service_is_ready(), f'{service} never appeared'
        future = client.call_async(Trigger.Request())
        spin_for(executor, 10, until=future.done)
        assert future.done() and future.result().success
    finally:
        node.destroy_client(client)


def test_recorder_start_paused_resumed_by_signal_and_service(ros, procs, tmp_path):
    rclpy, context, node, executor = ros
    from std_msgs.msg import String
    by_signal, by_service = tmp_path / 'by_signal', tmp_path / 'by_service'
    rec_signal = record(procs, by_signal, '--topics', '/opt/paused', '--start-paused')
    rec_service = record(procs, by_service, '--topics', '/opt/paused', '--start-paused',
                         '--ros-args', '-r', '__node:=rec_service')
    pub = node.create_publisher(String, '/opt/paused', 100)
    try:
        spin_for(executor, 15, until=lambda: pub.get_subscription_count() >= 2)
        assert pub.get_subscription_count() >= 2
        time.sleep(0.5)
        for i in range(20):
            pub.publish(String(data=f'before {i}'))
            time.sleep(0.01)
        time.sleep(0.5)
        rec_signal.send_signal(signal.SIGUSR1)
        call_trigger(rclpy, node, executor, '/rec_service/resume')
        time.sleep(0.5)
        for i in range(20):
            pub.publish(String(data=f'after {i}'))
            time.sleep(0.01)
        time.sleep(0.5)
    finally:
        node.destroy_publisher(pub)
    finish(rec_signal)
    finish(rec_service)
    for bag in (by_signal, by_service):
        assert [d for _, d in texts(bag)] == [f'after {i}' for i in range(20)], bag


def test_recorder_compression_and_splits(ros, procs, tmp_path):
    rclpy, context, node, executor = ros
    from std_msgs.msg import String

    from bldc_sim_pkg.bag import check_bag, open_bag
    by_size, by_time, old = tmp_path / 'by_size', tmp_path / 'by_time', tmp_path / 'old'
    rec_size = record(procs, by_size, '--topics', '/opt/split', '--storage-preset-profile',
                      'zstd_fast', '-b', '2000', '--chunk-size', '1000')
    rec_time = record(procs, by_time, '--topics', '/opt/split', '-d', '0.3')
    # The spellings before ros2 bag's, kept hidden for one release: the same bag as by_size.
    rec_old = record(procs, old, '/opt/split', '--compression', 'zstd', '--max-size', '2000',
                     '--chunk-size', '1000')
    pub = node.create_publisher(String, '/opt/split', 100)
    sent = [f'{i:04d} ' + 'x' * 200 for i in range(150)]
    try:
        spin_for(executor, 15, until=lambda: pub.get_subscription_count() >= 3)
        assert pub.get_subscription_count() >= 3
        time.sleep(0.5)
        for text in sent:                                  # 150 messages over 1.5 s
            pub.publish(String(data=text))
            time.sleep(0.01)
        time.sleep(0.5)
    finally:
        node.destroy_publisher(pub)
    finish(rec_size)
    finish(rec_time)
    old_output = finish(rec_old)
    for bag in (by_size, by_time, old):
        assert check_bag(bag) == [], bag
        assert [d for _, d in texts(bag)] == sent, bag
        assert [m.data for _, _, m in mcap_ros2_messages(bag)] == sent, bag
    for bag in (by_size, old):
        info = open_bag(bag).info()
        assert info.compression == 'zstd', bag
        assert len(info.files) >= 3, bag
        assert all(scan.size >= 2000 for scan in info.files[:-1]), bag   # split once reached
    for flag in ('--compression', '--max-size', 'naming topics without --topics'):
        assert f'{flag} is deprecated' in old_output
    time_info = open_bag(by_time).info()
    assert time_info.compression == 'none'
    assert len(time_info.files) >= 4                       # 1.5 s in 0.3 s files
    for scan in time_info.files:
        assert scan.start is not None and scan.end is not None
        assert scan.end - scan.start < 0.3e9
