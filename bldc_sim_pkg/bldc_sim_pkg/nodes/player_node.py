"""Player node: publishes a bag's messages on their topics, with their recorded types and
QoS, paced by log_time (scaled by a rate). Its command line is `bldc_bag play`
(bldc_sim_pkg.cli.play).

With a clock rate it also publishes /clock (rosgraph_msgs/Clock) with the bag time, so
use_sim_time nodes follow the replay. Started paused, it waits for the `~/resume`
std_srvs/Trigger service (`~/pause` pauses again); `stop` ends a replay. Before waiting more
than GAP_WARN_S (of bag time, or of wall time at the rate) for the next message, it says so on
stderr.

Delivery. A reliable topic's publisher is keep-all: it keeps every message until every
subscriber has acknowledged it, so a subscriber that is slow to receive (load, a stall) gets
each one resent. Fast DDS keeps at most KEEP_ALL_SAMPLES unacknowledged messages; a publish
beyond that blocks (FAST_DDS_BLOCKING_S, Fast DDS's max_blocking_time) and then fails: the
player then waits for acknowledgements by trying again, for at most `ack_timeout`, and counts
a message it could not publish by then as lost. The time from the first failure on is taken
out of the schedule like a pause, so the messages keep their spacing. At the end it waits up
to `ack_timeout` for the last acknowledgements. `report_delivery` names each topic with lost
or unconfirmed messages and their count on stderr. Best-effort topics cannot be acknowledged:
that is said once. What no publisher can see: an acknowledgement says a subscriber received
a message, not that it took it, and a keep-last subscriber that falls more than its own depth
behind drops the oldest (the graph does not even show that depth: Fast DDS reports remote
endpoints' history as unknown); played faster than recorded, that is said once.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from bldc_commutator_pkg.node.rcl_access import RCLError

from ..bag import BagError
from ..bag.reader import Bag
from .recorder_node import message_class

ACK_TIMEOUT_S = 5.0        # s: the longest wait for the subscribers' acknowledgements (default)
ACK_SLICE_S = 0.1          # s: a long wait is made of these, so a stop request is not held up
FAST_DDS_BLOCKING_S = 0.1  # s: how long a publish blocks before it fails (max_blocking_time)
KEEP_ALL_SAMPLES = 5000    # Fast DDS's max_samples of a keep-all writer (the 5001st blocks)
GAP_WARN_S = 60.0          # s: a longer wait for the next message is said before it is waited
REPLAY_HINT = 'for an exact stop-for-stop comparison use `bldc_bag replay`'


def warn(text: str) -> None:
    print(f'bldc_bag play: warning: {text}', file=sys.stderr, flush=True)


class Delivery:
    """What became of one reliable topic's messages."""
    __slots__ = ('publisher', 'published', 'lost', 'failing', 'unconfirmed')

    def __init__(self, publisher: Publisher) -> None:
        self.publisher = publisher
        self.published = 0         # handed to DDS
        self.lost = 0              # could not be, within the acknowledgement timeout
        self.failing = False       # the last message could not be published
        self.unconfirmed = 0       # at most this many not acknowledged at the end


class PlayerNode(Node):
    def __init__(self, bag: Bag, *, topics: list[str] | None, remaps: dict[str, str],
                 depth: int, clock_hz: float, start_paused: bool,
                 ack_timeout: float = ACK_TIMEOUT_S,
                 say: Callable[[str], None] = warn) -> None:
        super().__init__('bldc_bag_player')
        self.bag = bag
        self.paused = start_paused
        self.stop = False
        self.ack_timeout = ack_timeout
        self.ack_waited = 0.0          # s spent waiting for acknowledgements while playing
        self.say = say
        self.publishers_by_topic: dict[str, Publisher] = {}
        self.delivery: dict[str, Delivery] = {}
        self.best_effort: list[str] = []
        known = bag.topics
        chosen = topics or list(known)
        for name in chosen:
            if name not in known:
                raise BagError(f'{bag.path}: no topic {name} (topics: {", ".join(known)})')
        for name in chosen:
            info = known[name]
            try:
                cls = message_class(info.type)
            except (ImportError, AttributeError, ValueError):
                self.get_logger().warning(f'{name}: type {info.type} not installed, skipped')
                continue
            offered = info.offered_qos[0] if info.offered_qos else {}
            reliability = 'best_effort' if offered.get('reliability') == 'best_effort' \
                else 'reliable'
            durability = 'transient_local' if offered.get('durability') == 'transient_local' \
                else 'volatile'
            # Reliable: keep-all (see the module's docstring); best effort: keep-last `depth`.
            history = HistoryPolicy.KEEP_ALL if reliability == 'reliable' \
                else HistoryPolicy.KEEP_LAST
            qos = QoSProfile(history=history, depth=depth,
                             reliability=ReliabilityPolicy[reliability.upper()],
                             durability=DurabilityPolicy[durability.upper()])
            publisher = self.create_publisher(cls, remaps.get(name, name), qos)
            self.publishers_by_topic[name] = publisher
            if reliability == 'reliable':
                self.delivery[name] = Delivery(publisher)
            else:
                self.best_effort.append(name)
        self.clock_pub = self.create_publisher(Clock, '/clock', 10) if clock_hz > 0 else None
        self.create_service(Trigger, '~/resume', self._on_resume)
        self.create_service(Trigger, '~/pause', self._on_pause)

    def _on_resume(self, request, response):
        self.paused = False
        response.success, response.message = True, 'playing'
        return response

    def _on_pause(self, request, response):
        self.paused = True
        response.success, response.message = True, 'paused'
        return response

    def wait_for_subscribers(self, executor) -> None:
        """Until every topic has a subscriber (or the player is stopped)."""
        while not self.stop and not all(
                p.get_subscription_count() > 0 for p in self.publishers_by_topic.values()):
            executor.spin_once(timeout_sec=0.02)

    def publish(self, topic: str, data: bytes) -> None:
        """Publish one message of the bag; on a reliable topic wait for acknowledgements where
        the publisher holds too many unacknowledged ones (see the module's docstring)."""
        d = self.delivery.get(topic)
        if d is None:
            self.publishers_by_topic[topic].publish(data)
            return
        try:
            d.publisher.publish(data)
        except RCLError:
            t = time.monotonic()
            self._publish_waiting(d, data, t)
            self.ack_waited += time.monotonic() - t + FAST_DDS_BLOCKING_S
        else:
            d.published += 1
            d.failing = False

    def _publish_waiting(self, d: Delivery, data: bytes, t0: float) -> None:
        """A publish failed, the publisher holding KEEP_ALL_SAMPLES unacknowledged messages:
        try again until one is acknowledged, for at most `ack_timeout` s from `t0` (only once
        more while the messages before this one could not be published either)."""
        if not d.failing and not d.lost:
            self.say(f'{d.publisher.topic_name}: a subscriber is {KEEP_ALL_SAMPLES} messages '
                     'behind in acknowledging: the player waits for it (at most '
                     f'{self.ack_timeout:g} s a message, --ack-timeout), so the playback runs '
                     'late')
        deadline = t0 + (0.0 if d.failing else self.ack_timeout)
        while True:
            try:
                d.publisher.publish(data)
            except RCLError:
                if time.monotonic() >= deadline or self.stop:
                    d.lost += 1
                    d.failing = True
                    return
            else:
                d.published += 1
                d.failing = False
                return

    def _acked(self, publisher: Publisher, timeout: float) -> bool:
        """Whether every subscriber acknowledged everything `publisher` holds, waiting at
        most `timeout` s."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if publisher.wait_for_all_acked(Duration(seconds=max(0.0, min(left, ACK_SLICE_S)))):
                return True
            if left <= ACK_SLICE_S:
                return False

    def wait_acked(self) -> None:
        """Until the subscribers acknowledged the last messages, at most `ack_timeout` per
        topic (a reliable writer destroyed at once may take its last messages with it); where
        they did not, the messages that may be unacknowledged are counted (at most the
        KEEP_ALL_SAMPLES the publisher holds)."""
        for d in self.delivery.values():
            if d.published and not self._acked(d.publisher, self.ack_timeout):
                d.unconfirmed = min(d.published, KEEP_ALL_SAMPLES)

    def report_delivery(self) -> int:
        """Each reliable topic with lost or unconfirmed messages said on stderr, and the time
        waited for acknowledgements; the number lost."""
        lost = 0
        if self.ack_waited:
            self.say(f'waited {self.ack_waited:.3g} s in all for subscribers to acknowledge: '
                     'the playback took that much longer')
        for d in self.delivery.values():
            name = d.publisher.topic_name
            if d.lost:
                lost += d.lost
                self.say(f'{name}: {d.lost} of {d.published + d.lost} messages lost: a '
                         'subscriber did not acknowledge within '
                         f'{self.ack_timeout:g} s (--ack-timeout) and the player could not '
                         f'publish them; {REPLAY_HINT}')
            if d.unconfirmed:
                self.say(f'{name}: not every subscriber acknowledged the last messages within '
                         f'{self.ack_timeout:g} s (--ack-timeout): up to {d.unconfirmed} may '
                         f'not have arrived; {REPLAY_HINT}')
        return lost

    def publish_clock(self, bag_ns: int | float) -> None:
        if self.clock_pub is None:
            return
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), 10**9)
        self.clock_pub.publish(msg)


def wait_until(node: PlayerNode, executor, until: float) -> None:
    """Sleep until monotonic time `until`, serving the node's services meanwhile."""
    while not node.stop:
        remaining = until - time.monotonic()
        if remaining <= 0:
            return
        if remaining > 0.003:
            executor.spin_once(timeout_sec=min(remaining - 0.002, 0.05))
        elif remaining > 0.0005:
            time.sleep(remaining - 0.0004)


def play(node: PlayerNode, executor, *, rate: float, loop: bool, start_offset: float,
         clock_hz: float, say: Callable[[str], None] = warn) -> int:
    """Publish every chosen message at its scaled log time; the number published. A gap of
    more than GAP_WARN_S before a message is said (through `say`) before it is waited."""
    count = 0
    info = node.bag.info()
    start = info.start + int(start_offset * 1e9)
    topics = list(node.publishers_by_topic)
    if node.best_effort:
        names = [node.publishers_by_topic[t].topic_name for t in node.best_effort]
        say(f'{", ".join(names)}: best effort, so delivery is not confirmed '
            '(no subscriber acknowledges a best-effort message)')
    if rate > 1 and topics:
        say(f'at --rate {rate:g} the subscribers get the messages {rate:g} times faster than '
            'recorded: an acknowledgement confirms that a subscriber received a message, not '
            'that it took it, and a subscriber that falls more than its own queue depth '
            f'behind drops messages unseen; {REPLAY_HINT}')
    publish = node.publish
    while not node.stop:
        wall0 = time.monotonic()
        waited0 = node.ack_waited
        paused_for = 0.0
        next_clock = wall0
        previous = start
        published = count
        for msg in node.bag.messages(topics=topics, start_time=start):
            target = (msg.log_time - start) / 1e9 / rate
            gap = (msg.log_time - previous) / 1e9
            if max(gap, gap / rate) > GAP_WARN_S:
                after = 'the start' if previous == start else f'bag time {previous / 1e9:.3f} s'
                say(f'no message for {gap:.6g} s of bag time after {after}: waiting '
                    f'{gap / rate:.6g} s (at --rate {rate:g}) for the next, on {msg.topic} at '
                    f'bag time {msg.log_time / 1e9:.3f} s')
            previous = max(previous, msg.log_time)
            while not node.stop:
                if node.paused:
                    t_pause = time.monotonic()
                    while node.paused and not node.stop:
                        executor.spin_once(timeout_sec=0.05)
                    paused_for += time.monotonic() - t_pause
                    continue
                due = wall0 + paused_for + (node.ack_waited - waited0) + target
                if node.clock_pub is not None and next_clock <= due:
                    wait_until(node, executor, next_clock)
                    if node.paused:
                        continue
                    elapsed = time.monotonic() - wall0 - paused_for - (node.ack_waited - waited0)
                    node.publish_clock(start + elapsed * rate * 1e9)
                    next_clock += 1.0 / clock_hz
                    continue
                wait_until(node, executor, due)
                if not node.paused:
                    break
            if node.stop:
                break
            publish(msg.topic, msg.data)
            count += 1
        if not loop or count == published:      # a loop over nothing would spin for ever
            break
    return count
