"""Loss accounting of the recorder and delivery of the player, as real processes over real DDS
(an isolated domain, every child stopped by PID), and the loss report as info and check read it.

- Healthy recordings of a running drive (plant and commutator in lock-step, `record -a`) pass
  `bldc_bag check`: /diagnostics, which both nodes publish, is reported `loss unknown (2
  publishers)`, never as lost (the sequence numbers are per publisher).
- A deliberate loss (a best-effort publisher of depth 1 bursting into a recorder of depth 1
  that is stopped meanwhile) fails check, with a count that the bag's own sequence numbers
  confirm.
- A publisher that restarts (its sequence numbers start again at 1) is no loss.
- The player into a subscriber that stops acknowledging delivers every message or names the
  topic and the count it lost; into a keep-last subscriber too slow for the rate it says that
  delivery to the subscriber's own queue cannot be confirmed.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml
from ros_isolation import Processes, ros_env, use_isolated_ros_domain  # noqa: E402

from bldc_sim_pkg.bag import BagWriter, open_bag  # noqa: E402
from bldc_sim_pkg.bag.metadata import LOSS_KEY, LOSSLESS_KEY, bag_loss  # noqa: E402
from bldc_sim_pkg.cli import bag as bag_cli  # noqa: E402

PY = sys.executable
BAG_CMD = str(Path(PY).parent / 'bldc_bag')
PLANT = [PY, '-m', 'bldc_sim_pkg.nodes.plant_node']
COMMUTATOR = [PY, '-m', 'bldc_commutator_pkg.node.commutator_node']
# What a recording waits for before its clock starts: both nodes' topics, so that both
# /diagnostics publishers are in the graph.
DRIVE_TOPICS = ('/hall', '/gates', '/telemetry', '/diagnostics', '/plant_description',
                '/commutator_description')
RECORDINGS = 10
RECORD_S = 1.5


class Output:
    """A child's output lines, read in a thread; `wait_for(pattern)` until one matches."""

    def __init__(self, child: subprocess.Popen) -> None:
        self.child = child
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        assert self.child.stdout is not None
        for line in self.child.stdout:
            self.lines.append(line.rstrip('\n'))

    def wait_for(self, pattern: str, timeout: float = 60.0) -> str:
        rx, deadline, seen = re.compile(pattern), time.monotonic() + timeout, 0
        while time.monotonic() < deadline:
            while seen < len(self.lines):
                if rx.search(self.lines[seen]):
                    return self.lines[seen]
                seen += 1
            if self.child.poll() is not None:
                self._thread.join(1.0)
                if seen >= len(self.lines):
                    break
            time.sleep(0.02)
        raise AssertionError(f'no line matching {pattern!r} within {timeout} s:\n'
                             + '\n'.join(self.lines))

    def text(self) -> str:
        self._thread.join(5.0)
        return '\n'.join(self.lines)


@pytest.fixture(scope='module')
def ros():
    use_isolated_ros_domain()
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('loss_test_publisher', context=context)
    yield rclpy, node
    node.destroy_node()
    rclpy.shutdown(context=context)


@pytest.fixture
def procs():
    with Processes() as p:
        yield p


def loss_report(bag: Path) -> dict:
    custom = yaml.safe_load((bag / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['custom_data']
    return yaml.safe_load(custom[LOSS_KEY])


def run_bag(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([BAG_CMD, *argv], capture_output=True, text=True, timeout=120)


def stop(child: subprocess.Popen, output: Output) -> str:
    child.send_signal(signal.SIGINT)
    assert child.wait(timeout=30) == 0, output.text()
    return output.text()


def wait_matched(publishers, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not all(p.get_subscription_count() > 0 for p in publishers):
        assert time.monotonic() < deadline, 'the recorder never subscribed'
        time.sleep(0.02)


# -- the report as info and check read it ---------------------------------------------------
def write_bag(path: Path, report: dict | None, lossless: str | None) -> Path:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    with BagWriter(path) as writer:
        for topic in ('/hall', '/diagnostics'):
            writer.add_topic(topic, 'std_msgs/msg/String')
            for i in range(3):
                writer.write(topic, serialize_message(String(data=str(i))),
                             1_700_000_000 * 10**9 + i * 1000, sequence=i + 1)
        if report is not None:
            writer.custom_data[LOSS_KEY] = yaml.safe_dump(report, default_flow_style=True)
        if lossless is not None:
            writer.custom_data[LOSSLESS_KEY] = lossless
    return path


def in_process(capsys, *argv: str) -> tuple[int, str, str]:
    code = bag_cli.main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_old_reports_are_read_as_counted():
    old = {'/hall': {'received': 3, 'published': 5, 'lost': 2},
           '/diagnostics': {'received': 3, 'published': 3, 'lost': 0}}
    recorded = bag_loss({LOSS_KEY: yaml.safe_dump(old), LOSSLESS_KEY: 'false'})
    assert not recorded.problems and not recorded.unknown
    assert recorded.lossless is False and recorded.lost == 2
    assert recorded.lost_by_topic == {'/hall': 2}


def test_a_topic_whose_loss_is_unknown_is_never_lost():
    new = {'/hall': {'received': 3, 'published': 3, 'lost': 0, 'publishers': 1},
           '/diagnostics': {'received': 3, 'lost': 'unknown', 'publishers': 2}}
    recorded = bag_loss({LOSS_KEY: yaml.safe_dump(new), LOSSLESS_KEY: 'true'})
    assert not recorded.problems
    assert recorded.unknown == {'/diagnostics': 2} and recorded.counted == ['/hall']
    assert recorded.lossless is True and recorded.lost == 0
    assert recorded.loss is not None and recorded.loss['/diagnostics'] == {
        'received': 3, 'publishers': 2}
    only_unknown = {'/diagnostics': new['/diagnostics']}
    assert bag_loss({LOSS_KEY: yaml.safe_dump(only_unknown)}).lossless is None
    wrong = bag_loss({LOSS_KEY: yaml.safe_dump({'/x': {'received': 1, 'lost': 'some'}})})
    assert wrong.loss is None and 'lost' in wrong.problems[0]


def test_info_and_check_say_which_loss_is_unknown(tmp_path, capsys):
    report = {'/hall': {'received': 3, 'published': 3, 'lost': 0, 'publishers': 1},
              '/diagnostics': {'received': 3, 'lost': 'unknown', 'publishers': 2}}
    bag = write_bag(tmp_path / 'unknown', report, 'true')
    code, out, err = in_process(capsys, 'info', str(bag))
    assert code == 0, err
    assert ('Lossless:     yes (1 of 2 topics counted; loss unknown on /diagnostics '
            '(2 publishers))') in out
    assert re.search(r'/diagnostics .*\| received 3, loss unknown \(2 publishers\)', out)
    assert re.search(r'/hall .*\| received 3, lost 0', out)
    code, out, err = in_process(capsys, 'check', str(bag))
    assert code == 0, err
    assert f'{bag}: loss not counted on /diagnostics (2 publishers): the sequence' in out
    assert out.rstrip().endswith(f'{bag}: ok')


def test_check_fails_a_counted_loss_naming_the_topic(tmp_path, capsys):
    report = {'/hall': {'received': 3, 'published': 6, 'lost': 3, 'publishers': 1},
              '/diagnostics': {'received': 3, 'lost': 'unknown', 'publishers': 2}}
    bag = write_bag(tmp_path / 'lost', report, 'false')
    code, out, err = in_process(capsys, 'info', str(bag))
    assert code == 0 and ('Lossless:     no (3 lost while recording; loss unknown on '
                          '/diagnostics (2 publishers))') in out
    code, out, err = in_process(capsys, 'check', str(bag))
    assert code == 2
    assert '3 messages lost while recording (/hall 3; see bldc_bag info)' in err
    assert len(err.strip().splitlines()) == 1
    assert 'loss not counted on /diagnostics (2 publishers)' in out


@pytest.mark.parametrize('lost, code', [(0, 0), (2, 2)])
def test_bags_with_the_old_report_are_checked_as_before(tmp_path, capsys, lost, code):
    report = {t: {'received': 3, 'published': 3 + lost, 'lost': lost}
              for t in ('/hall', '/diagnostics')}
    bag = write_bag(tmp_path / 'old', report, str(lost == 0).lower())
    got, out, err = in_process(capsys, 'check', str(bag))
    assert got == code, err
    if lost:
        assert '4 messages lost while recording (/diagnostics 2, /hall 2' in err
    code, out, err = in_process(capsys, 'info', str(bag))
    assert 'unknown' not in out and ('Lossless:     yes' in out) == (lost == 0)


# -- recordings over DDS ----------------------------------------------------------------------
def record(procs: Processes, out: Path, argv: list[str], topics) -> tuple[subprocess.Popen,
                                                                         Output]:
    rec = procs.start([BAG_CMD, 'record', '-o', str(out), *argv], env=ros_env())
    output = Output(rec)
    for topic in topics:
        output.wait_for(rf'subscribed to {re.escape(topic)} ')
    return rec, output


def sequence_gaps(bag: Path, topic: str) -> int:
    """The publication sequence numbers missing between the first and the last message of
    `topic` in the bag (each message keeps its number)."""
    seqs = [m.sequence for m in open_bag(bag).messages(topics=[topic])]
    return seqs[-1] - seqs[0] + 1 - len(seqs) if seqs else 0


def real_loss(bag: Path, report: dict) -> dict[str, int]:
    """The counted losses of a recording, each shown to be real: a topic with one publisher
    (never /diagnostics) whose messages in the bag miss at least that many sequence
    numbers."""
    lost = {t: r['lost'] for t, r in report.items() if r['lost'] not in (0, 'unknown')}
    for topic, n in lost.items():
        assert topic != '/diagnostics' and report[topic]['publishers'] == 1, (topic, report)
        assert 0 < n <= sequence_gaps(bag, topic), (topic, n, report)
    return lost


@pytest.mark.ros
def test_healthy_recordings_of_the_running_drive_pass_check(ros, procs, tmp_path):
    """RECORDINGS recordings of every topic of one running drive, in sequence: each passes
    check as the part of its run it is (--partial-ok; without it check says where it starts
    or ends inside the run), counts /hall with nothing lost and says /diagnostics' loss is
    unknown for its two publishers.

    A recorder here really loses messages of the drive's fast keep-last topics now and then
    (at load 3 from other test suites on these 2 cores, 5 of 38 plain 3 s recordings, and 5
    of 15 in one run of this test; the hall messages' own stop numbers missing too); check is
    right to fail such a recording, which is made again, at most 2 * RECORDINGS more times,
    once its loss is shown real (docs/bags.md, loss). So is one in which the drive stood still
    (no /hall message: a subscriber joining can hold up the lock-step exchange for seconds)."""
    # A long watchdog: a stall of the machine must not end the drive between recordings.
    procs.start(PLANT + ['--ros-args', '-p', 'duration:=0.0', '-p', 'watchdog_timeout:=600.0'])
    procs.start(COMMUTATOR)
    healthy, lossy, stalled = 0, [], []
    for k in range(3 * RECORDINGS):
        if healthy == RECORDINGS:
            break
        out = tmp_path / f'rec{k}'
        rec, output = record(procs, out, ['-a'], DRIVE_TOPICS)
        time.sleep(RECORD_S)
        text = stop(rec, output)
        check = run_bag('check', str(out), '--partial-ok')
        report = loss_report(out)
        assert report['/diagnostics']['lost'] == 'unknown', (k, report)
        assert report['/diagnostics']['publishers'] == 2, (k, report)
        assert 'loss not counted on /diagnostics (2 publishers)' in check.stdout, check.stdout
        assert report['/hall']['publishers'] == 1, (k, report)
        lost = real_loss(out, report)
        if not report['/hall']['received']:       # the drive stood still: not a recording of it
            stalled.append(k)
            continue
        if lost:
            assert check.returncode == 2 and 'lost while recording' in check.stderr, check
            lossy.append(lost)
            continue
        assert check.returncode == 0, (k, check.stdout, check.stderr, report, text)
        # Each ends inside the run; the first may start at its first stop, when the recorder
        # subscribed before the plant had found the commutator.
        where = ('/hall starts at stop', '/hall ends while the plant was still running')
        assert any(f'a part of its run (accepted by --partial-ok): {w}' in check.stdout
                   for w in where), check.stdout
        strict = run_bag('check', str(out))
        assert strict.returncode == 2 and any(f'a part of its run only: {w}' in strict.stderr
                                              for w in where), strict
        info = run_bag('info', str(out))
        assert info.returncode == 0 and 'Lossless:     yes (' in info.stdout, info.stdout
        assert any(f'Complete:     no (a part of its run: {w}' in info.stdout for w in where), (
            info.stdout)
        healthy += 1
    said = (f'{healthy} recordings passed check; {len(lossy)} really lost messages: {lossy}; '
            f'in {len(stalled)} the drive stood still')
    print(said)
    assert healthy == RECORDINGS, said


@pytest.mark.ros
def test_a_deliberate_loss_fails_check(ros, procs, tmp_path):
    """A best-effort publisher of depth 1 bursts while the recorder (depth 1) is stopped:
    sequence gaps that are real. check fails and the count is what the bag's own sequence
    numbers show, more than 0 and at most published - received."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from std_msgs.msg import UInt32
    rclpy, node = ros
    topic = '/loss/burst'
    pub = node.create_publisher(UInt32, topic, QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    out = tmp_path / 'burst'
    rec, output = record(procs, out, ['--topics', topic, '--qos-depth', '1'], [topic])
    wait_matched([pub])
    published = 0

    def send(n: int, pause: float = 0.0) -> None:
        nonlocal published
        for _ in range(n):
            pub.publish(serialize_message(UInt32(data=published)))
            published += 1
            if pause:
                time.sleep(pause)

    try:
        send(20, 0.01)                      # taken one by one
        time.sleep(0.5)
        rec.send_signal(signal.SIGSTOP)     # the recorder, DDS threads and all, stands still
        send(5000)
    finally:
        rec.send_signal(signal.SIGCONT)
    time.sleep(0.5)
    send(20, 0.01)
    time.sleep(0.5)
    stop(rec, output)
    node.destroy_publisher(pub)
    check = run_bag('check', str(out))
    assert check.returncode == 2, (check.stdout, check.stderr)
    entry = loss_report(out)[topic]
    received, lost = entry['received'], entry['lost']
    assert re.search(rf'{lost} messages? lost while recording \({topic} {lost};', check.stderr)
    assert 0 < lost <= published - received, entry
    sequences = [m.sequence for m in open_bag(out).messages(topics=[topic])]
    assert len(sequences) == received
    assert lost == sequences[-1] - sequences[0] + 1 - received
    info = run_bag('info', str(out))
    assert f'Lossless:     no ({lost} lost while recording)' in info.stdout, info.stdout


@pytest.mark.ros
def test_a_restarted_publisher_is_no_loss(ros, procs, tmp_path):
    """A publisher replaced by a new one (its sequence numbers start again at 1) beside a
    topic with one publisher: check passes; the first topic had two publishers, its loss is
    unknown; the second is counted, nothing lost."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    rclpy, node = ros
    out = tmp_path / 'restart'
    restarted, single = '/loss/restart', '/loss/single'
    # Transient local, deep enough for every message: a reader that knows a new writer only
    # after the writer knows it (DDS matches the writer's side first) still gets them all.
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    first = node.create_publisher(String, restarted, qos)
    steady = node.create_publisher(String, single, qos)
    rec, output = record(procs, out, ['--topics', restarted, single], [restarted, single])
    wait_matched([first, steady])
    for i in range(30):
        first.publish(String(data=f'a{i}'))
        steady.publish(String(data=f's{i}'))
        time.sleep(0.005)
    time.sleep(0.6)                 # seen at the recorder's graph polls (every 0.25 s)
    node.destroy_publisher(first)
    time.sleep(0.6)
    second = node.create_publisher(String, restarted, qos)
    wait_matched([second])
    for i in range(30):
        second.publish(String(data=f'b{i}'))
        steady.publish(String(data=f's{30 + i}'))
        time.sleep(0.005)
    time.sleep(0.5)
    stop(rec, output)
    for pub in (second, steady):
        node.destroy_publisher(pub)
    check = run_bag('check', str(out))
    assert check.returncode == 0, (check.stdout, check.stderr)
    report = loss_report(out)
    assert report[restarted] == {'received': 60, 'lost': 'unknown', 'publishers': 2}, report
    assert report[single] == {'received': 60, 'published': 60, 'lost': 0, 'publishers': 1}
    assert f'loss not counted on {restarted} (2 publishers)' in check.stdout


# -- play into subscribers that cannot keep up -----------------------------------------------
SUBSCRIBER = '''
import os, signal, sys, time
import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt32
topic, history, depth, delay, freeze_after = sys.argv[1:6]
rclpy.init()
node = rclpy.create_node('slow_subscriber')
qos = QoSProfile(history=HistoryPolicy.KEEP_ALL if history == 'all' else HistoryPolicy.KEEP_LAST,
                 depth=int(depth), reliability=ReliabilityPolicy.RELIABLE)
sub = node.create_subscription(UInt32, topic, lambda m: None, qos)
stopped = []
signal.signal(signal.SIGINT, lambda *a: stopped.append(1))
print('ready', flush=True)
got = set()
while not stopped:
    taken = sub.handle.take_message(UInt32, False)
    if taken is None:
        time.sleep(0.0005)
        continue
    got.add(taken[0].data)
    if len(got) == int(freeze_after):
        print('freezing', flush=True)
        os.kill(os.getpid(), signal.SIGSTOP)    # DDS threads and all, until SIGCONT
    time.sleep(float(delay))
print(f'received {len(got)}', flush=True)
'''


def play_bag(path: Path, n: int, hz: float, topic: str = '/play/slow') -> Path:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import UInt32
    with BagWriter(path) as writer:
        writer.add_topic(topic, 'std_msgs/msg/UInt32')
        for i in range(n):
            writer.write(topic, serialize_message(UInt32(data=i)),
                         1_700_000_000 * 10**9 + int(i * 1e9 / hz), sequence=i + 1)
    return path


def subscriber(procs: Processes, topic: str, history: str, depth: int, delay: float,
               freeze_after: int = 0) -> tuple[subprocess.Popen, Output]:
    child = procs.start([PY, '-c', SUBSCRIBER, topic, history, str(depth), str(delay),
                         str(freeze_after)])
    output = Output(child)
    output.wait_for('^ready$')
    return child, output


def received(child: subprocess.Popen, output: Output) -> int:
    text = stop(child, output)
    return int(re.search(r'^received (\d+)$', text, re.M).group(1))


def player(procs: Processes, bag: Path, *args: str) -> tuple[subprocess.Popen, Output]:
    child = procs.start([BAG_CMD, 'play', str(bag), '--wait-for-subscribers', *args])
    return child, Output(child)


@pytest.mark.ros
def test_play_at_rate_1_into_a_subscriber_that_keeps_up_delivers_everything(procs, tmp_path):
    n = 4000
    bag = play_bag(tmp_path / 'normal', n, 2000.0)
    sub, sub_out = subscriber(procs, '/play/slow', 'all', 10, 0.0)
    play, play_out = player(procs, bag)
    assert play.wait(timeout=120) == 0, play_out.text()
    time.sleep(0.5)
    assert received(sub, sub_out) == n
    assert 'warning' not in play_out.text(), play_out.text()
    assert f'published {n} messages' in play_out.text()


@pytest.mark.ros
def test_play_into_a_subscriber_that_stops_acknowledging_delivers_or_counts(procs, tmp_path):
    """The subscriber stops itself (SIGSTOP: no acknowledgements) after 100 messages, and
    stays stopped until the player, 5000 messages ahead, has waited longer than --ack-timeout
    for it; the player then counts each message it cannot publish. Every message is delivered
    but the ones counted (or, where the last wait ran out, said to be unconfirmed): no silent
    loss. (A fixed freeze of 5 s was not enough on a loaded machine: the player took so long
    to get 5000 messages ahead that it waited under 3 s in all.)"""
    n, timeout = 20000, 3.5
    bag = play_bag(tmp_path / 'frozen', n, 2000.0)
    sub, sub_out = subscriber(procs, '/play/slow', 'all', 10, 0.0, freeze_after=100)
    play, play_out = player(procs, bag, '-r', '20', '--ack-timeout', str(timeout))
    try:
        sub_out.wait_for('^freezing$')
        play_out.wait_for('messages behind in acknowledging', timeout=120)
        time.sleep(timeout + 2.0)
    finally:
        sub.send_signal(signal.SIGCONT)
    assert play.wait(timeout=120) == 0, play_out.text()
    time.sleep(1.0)
    got = received(sub, sub_out)
    text = play_out.text()
    assert '/play/slow: a subscriber is 5000 messages behind in acknowledging' in text, text
    match = re.search(r'/play/slow: (\d+) of (\d+) messages lost: a subscriber did not '
                      rf'acknowledge within {timeout:g} s \(--ack-timeout\).*bldc_bag replay',
                      text)
    assert match, text
    lost = int(match.group(1))
    assert int(match.group(2)) == n and lost > 0
    assert f'published {n - lost} messages ({lost} lost)' in text
    unconfirmed = re.search(r'/play/slow: not every subscriber acknowledged the last messages '
                            r'.*up to (\d+) may not have arrived', text)
    if unconfirmed is None:
        assert got == n - lost, (got, lost, text)
    else:
        assert n - lost - int(unconfirmed.group(1)) <= got <= n - lost, (got, lost, text)


@pytest.mark.ros
def test_play_faster_than_recorded_into_a_slow_subscriber_is_not_silent(procs, tmp_path):
    """A keep-last 10 subscriber that takes a message every 2 ms, played 10x faster than a
    1 kHz recording: it drops most on its own side, where no publisher sees it; the player
    says so before it starts."""
    n = 3000
    bag = play_bag(tmp_path / 'fast', n, 1000.0)
    sub, sub_out = subscriber(procs, '/play/slow', 'last', 10, 0.002)
    play, play_out = player(procs, bag, '-r', '10')
    assert play.wait(timeout=120) == 0, play_out.text()
    time.sleep(1.0)
    got = received(sub, sub_out)
    text = play_out.text()
    assert got == n or ('at --rate 10 the subscribers get the messages 10 times faster than '
                        'recorded' in text and 'bldc_bag replay' in text), (got, text)
    assert got < n                          # the case this test is about did happen


@pytest.mark.ros
def test_play_says_once_that_best_effort_delivery_is_not_confirmed(procs, tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import UInt32

    from bldc_sim_pkg.bag.qos import default_qos
    bag = tmp_path / 'best_effort'
    with BagWriter(bag) as writer:
        writer.add_topic('/play/be', 'std_msgs/msg/UInt32',
                         offered_qos=[default_qos(reliability='best_effort')])
        for i in range(50):
            writer.write('/play/be', serialize_message(UInt32(data=i)),
                         1_700_000_000 * 10**9 + i * 10**6, sequence=i + 1)
    play = procs.start([BAG_CMD, 'play', str(bag)])
    output = Output(play)
    assert play.wait(timeout=60) == 0, output.text()
    lines = [line for line in output.text().splitlines() if 'warning' in line]
    assert lines == ['bldc_bag play: warning: /play/be: best effort, so delivery is not '
                     'confirmed (no subscriber acknowledges a best-effort message)'], lines
