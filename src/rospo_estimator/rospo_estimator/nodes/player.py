"""Play an experiment bag onto the graph and record the agents' estimates, in one rclpy node.

The bag's CDR bytes are published as they are (rosbags and rclpy share the format). In lockstep
the player keeps at most `window` samples ahead of the slowest agent, pacing on the `sample`
field of the estimates; live it keeps the bag's clock times `rate`. The estimates go to disk
as they arrive and the latencies into histograms: memory stays flat in the bag's length.

While something subscribes to /rospo/replay (rospo's bridge with source:=replay, as `play`
starts it), the messages of one moment go out together there, as one RecordedBatch, and each
bag topic on its own only while something subscribes to it: one delivery per sample instead of
one per topic (n + 2 for the bridge), the CPU a graph of 4 robots at 500 Hz was short of.
"""
import importlib
import sys
import time
from dataclasses import dataclass, field

import rclpy
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rosbags.rosbag2 import Reader

from rospo_msgs.msg import LoadEstimate, RecordedBatch

from rospo_estimator.histogram import LogHistogram
from rospo_estimator.io import bags
from rospo_estimator.nodes import qos
from rospo_estimator.nodes.convert import estimate_from_raw, estimate_head_from_raw
from rospo_estimator.nodes.util import fast_executor, middleware_defaults
from rospo_estimator.nodes.wire import batch_bytes

GIVE_UP_S = 20.0   # lockstep: no agent progressed for this long, something is broken


def message_class(msgtype: str):
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


_SENT_KEPT_S = 60.0   # a sample's publishing time is kept this long for its estimates' latency
BATCH_WINDOW_S = 0.001  # live: messages due within this of a batch's first go out with it
_WATCH_S = 0.2          # how often the subscribers of the batch and of each bag topic are counted


@dataclass
class PlayStats:
    samples_sent: int = 0
    wall_s: float = 0.0
    stalls: int = 0
    latency: dict = field(default_factory=dict)        # agent -> LogHistogram of sample-to-estimate s
    processed: dict = field(default_factory=dict)      # agent -> estimates received for samples sent
    first_stamps: dict = field(default_factory=dict)   # agent -> the stamp of its first estimate
    first_sent_stamp: int | None = None                # the stamp of the first sample sent


class Progress:
    def __init__(self, total: int, stream=sys.stderr):
        self.total, self.stream = max(1, total), stream
        self.tty = stream.isatty()
        self.start = time.monotonic()
        self.last = 0.0

    def update(self, done: int, final: bool = False) -> None:
        now = time.monotonic()
        if not final and now - self.last < (0.2 if self.tty else 5.0):
            return
        self.last = now
        rate = done / max(1e-9, now - self.start)
        filled = int(30 * done / self.total)
        text = (f"[{'#' * filled}{'.' * (30 - filled)}] {100 * done / self.total:5.1f}% "
                f"{done}/{self.total} samples, {rate:6.1f}/s")
        if self.tty:
            self.stream.write("\r" + text + ("\n" if final else ""))
        else:
            self.stream.write("play: " + text + "\n")
        self.stream.flush()


class Player(Node):
    def __init__(self, bag, agents, grid_topic: str, mode: str, rate: float = 1.0, window: int = 4,
                 record_all: bool = False, estimates_path=None):
        super().__init__("rospo_player")
        self.bag, self.agents, self.grid_topic = bag, list(agents), grid_topic
        self.mode, self.rate, self.window = mode, rate, window
        self._last_raw = {a: None for a in self.agents}     # each agent's newest estimate, as sent
        self.received = {a: 0 for a in self.agents}
        self.handled = {a: 0 for a in self.agents}
        self._last_sample: dict[int, int | None] = {a: None for a in self.agents}
        self.recorded = []                                # (topic, msgtype, stamp ns, bytes) with record_all
        self.stats = PlayStats(latency={a: LogHistogram() for a in self.agents},
                               processed={a: 0 for a in self.agents})
        self._sent_at: dict[int, float] = {}               # grid stamp -> wall time published, recent ones
        self._writer = bags.BagWriter(estimates_path, compress=True) if estimates_path is not None else None
        if self._writer is not None:
            self._writer.__enter__()
        self._progress_at = time.monotonic()         # last time any agent handled a sample
        self._heard_at_progress = 0                  # estimates received by then
        with Reader(bag) as reader:
            self.topics = {c.topic: c.msgtype for c in reader.connections}
            self.total = sum(c.msgcount for c in reader.connections if c.topic == grid_topic)
        # A reader that matches any of them has the subscribers counted again at the next flush.
        matched = PublisherEventCallbacks(matched=self._on_matched)
        self.pubs = {t: self.create_publisher(message_class(m), t, qos.publisher_qos(mode), event_callbacks=matched)
                     for t, m in self.topics.items()}
        self._batch_pub = self.create_publisher(RecordedBatch, bags.REPLAY, qos.publisher_qos(mode),
                                                event_callbacks=matched)
        self._batching = False
        self._wanted = set(self.topics)              # bag topics published on their own
        self._watched_at = -1.0
        self._pending: list = []                     # (topic, raw) of the batch being gathered
        self._pending_due = 0.0
        for a in self.agents:
            self.create_subscription(LoadEstimate, f"/agent_{a}/estimate", lambda raw, a=a: self._on_estimate(a, raw),
                                     qos.estimate_qos(), raw=True)
        if record_all:
            for topic, msgtype in self._graph_topics():
                self.create_subscription(message_class(msgtype), topic,
                                         lambda raw, t=topic, m=msgtype: self._on_raw(t, m, raw),
                                         qos.estimate_qos(), raw=True)
        self.executor_ = fast_executor(self)

    def _graph_topics(self):
        out = [(f"/agent_{a}/{name}", kind) for a in self.agents for name, kind in (
            ("force", "geometry_msgs/msg/WrenchStamped"), ("contact_twist", "geometry_msgs/msg/TwistStamped"),
            ("exchange", "rospo_msgs/msg/Exchange"), ("input", "rospo_msgs/msg/AgentInput"))]
        return out + list(self.topics.items())

    def _on_raw(self, topic, msgtype, raw) -> None:
        self.recorded.append((topic, msgtype, time.time_ns(), bytes(raw)))

    @property
    def last_estimate(self) -> dict:
        """Each agent's newest estimate (None before its first)."""
        return {a: None if raw is None else estimate_from_raw(raw) for a, raw in self._last_raw.items()}

    def _on_estimate(self, agent: int, raw: bytes) -> None:
        now = time.monotonic()
        stamp, agent_id, sample = estimate_head_from_raw(raw)    # the rest is read only when asked for
        if agent_id != agent:
            return
        if self._writer is not None:
            self._writer.write_raw(f"/agent_{agent}/estimate", bags.LOAD_ESTIMATE, bytes(raw), stamp)
        self.received[agent] += 1
        self._last_raw[agent] = raw
        self.handled[agent] = max(self.handled[agent], sample + 1)
        # Samples estimated, by the agent's own count: a live agent publishes some of them
        # (estimate_rate), and a restarted one counts from 0 again.
        last = self._last_sample[agent]
        self.stats.first_stamps.setdefault(agent, stamp)
        self.stats.processed[agent] += sample + 1 if last is None or sample <= last else sample - last
        self._last_sample[agent] = sample
        sent = self._sent_at.get(stamp)
        if sent is not None:
            self.stats.latency[agent].add(now - sent)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            self.executor_.spin_once(timeout_sec=max(0.0, min(0.01, end - time.monotonic())))
            if time.monotonic() >= end:
                return

    def wait_for_graph(self, expected_subscribers: dict[str, int], timeout: float, dead=None, later=()) -> None:
        """Until every topic has its subscribers and every agent publishes its estimate (but
        those that start `later`, mid-run)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if dead is not None and dead():
                raise RuntimeError(f"node process(es) exited during start-up: {dead()}")
            ok = all(self.count_subscribers(t) >= n for t, n in expected_subscribers.items())
            ok = ok and all(self.count_publishers(f"/agent_{a}/estimate") >= 1 for a in self.agents if a not in later)
            if ok:
                self.spin_for(0.5)            # let endpoint matching finish on both sides
                return
            self.spin_for(0.1)
        missing = [t for t, n in expected_subscribers.items() if self.count_subscribers(t) < n]
        raise RuntimeError(f"graph did not come up in {timeout:.0f} s; waiting on {missing}")

    def play(self, progress: bool = True, stall_timeout: float = 5.0, dead=None) -> PlayStats:
        bar = Progress(self.total) if progress else None
        st = self.stats
        start = self._progress_at = time.monotonic()
        self._heard_at_progress = sum(self.received.values())
        self._watch()
        bag_t0 = None
        with Reader(self.bag) as reader:
            for conn, bag_time, raw in reader.messages():
                if self.mode == "live":
                    bag_t0 = bag_time if bag_t0 is None else bag_t0
                    due = start + (bag_time - bag_t0) * 1e-9 / self.rate
                    if self._pending and due - self._pending_due > BATCH_WINDOW_S:
                        self._flush(bar)
                    while time.monotonic() < due:
                        self.executor_.spin_once(timeout_sec=min(0.005, max(0.0, due - time.monotonic())))
                    if not self._pending:
                        self._pending_due = due
                elif conn.topic == self.grid_topic:
                    self._flush(bar)
                    self._wait_until(lambda: min(self.handled.values()) >= st.samples_sent - self.window,
                                     stall_timeout, dead)
                self._pending.append((conn.topic, bytes(raw)))
                if not self._batching:
                    self._flush(bar)
        self._flush(bar)
        drain = stall_timeout if self.mode == "lockstep" else 1.0
        self._wait_until(lambda: min(self.handled.values()) >= st.samples_sent, drain, dead, count_stall=False)
        st.wall_s = time.monotonic() - start
        if bar:
            bar.update(min(self.handled.values()), final=True)
        return st

    def _on_matched(self, _info) -> None:
        self._watched_at = -1.0

    def _watch(self) -> None:
        """Batch while something takes the batches. Each bag topic goes out on its own as well:
        in lockstep always, so that a reader that comes late (`ros2 topic echo`, a
        `source:=topics` bridge) still gets its transient-local history; live while something
        takes it (a publish nobody takes still costs the player about 10 us, 0.03 of a core for
        6 robots at 200 Hz), and everything when nothing takes batches. A new reader is counted
        at the next flush (_on_matched), else every _WATCH_S."""
        self._watched_at = time.monotonic()
        self._batching = self._batch_pub.get_subscription_count() > 0
        self._wanted = ({t for t, pub in self.pubs.items() if pub.get_subscription_count() > 0}
                        if self._batching and self.mode == "live" else set(self.topics))

    def _flush(self, bar) -> None:
        """The gathered messages out: as one batch (while batching) and on their own topics where
        wanted; then the grid samples among them counted as sent."""
        if not self._pending:
            return
        pending, self._pending = self._pending, []
        if self._batching:
            self._batch_pub.publish(batch_bytes([t for t, _ in pending], [raw for _, raw in pending]))
        for topic, raw in pending:
            if topic in self._wanted:
                self.pubs[topic].publish(raw)
        st = self.stats
        for topic, raw in pending:
            if topic != self.grid_topic:
                continue
            now = time.monotonic()
            self._sent_at[_stamp_of(raw)] = now
            if st.first_sent_stamp is None:
                st.first_sent_stamp = _stamp_of(raw)
            st.samples_sent += 1
            if st.samples_sent % 1000 == 0:
                self._sent_at = {s: t for s, t in self._sent_at.items() if now - t < _SENT_KEPT_S}
            if bar:
                bar.update(min(self.handled.values()))
            # Estimates in once per sample, not once per message: at 500 Hz the bag has
            # 5 500 messages a second, and a spin costs about as much as a publish.
            self.executor_.spin_once(timeout_sec=0.0)
        if time.monotonic() - self._watched_at > _WATCH_S:
            self._watch()

    def _wait_until(self, condition, stall_timeout: float, dead, count_stall: bool = True) -> None:
        """Spin until condition(). After stall_timeout without progress go on (a rejected last
        sample never gets an estimate); in lockstep, after GIVE_UP_S without any agent handling
        anything, across waits, fail."""
        last_value = sum(self.handled.values())
        waited_from = time.monotonic()
        while not condition():
            self.executor_.spin_once(timeout_sec=0.01)
            value = sum(self.handled.values())
            now = time.monotonic()
            if value != last_value:
                last_value, waited_from, self._progress_at = value, now, now
                self._heard_at_progress = sum(self.received.values())
                continue
            if dead is not None and dead():
                raise RuntimeError(f"node process(es) died: {dead()}")
            if count_stall and self.mode == "lockstep" and now - self._progress_at > GIVE_UP_S:
                lagging = sorted(a for a, h in self.handled.items() if h < self.stats.samples_sent - self.window)
                # Whether estimates still came (agents stepping nothing new) or none did (this
                # process hears nothing): the two look alike from here otherwise.
                heard = sum(self.received.values()) - self._heard_at_progress
                raise RuntimeError(f"lockstep stalled at sample {self.stats.samples_sent}: agent(s) {lagging} "
                                   f"handled nothing for {GIVE_UP_S:.0f} s ({heard} estimates came in that time)")
            if now - waited_from > stall_timeout:
                if count_stall:
                    self.stats.stalls += 1
                return

    def close(self) -> None:
        self.executor_.shutdown()
        if self._writer is not None:
            self._writer.__exit__(None, None, None)
            self._writer = None


def _stamp_of(raw) -> int:
    """Header stamp of a CDR-encoded stamped message: sec and nanosec right after the encapsulation."""
    order = "big" if bytes(raw[:2]) in (b"\x00\x00", b"\x00\x02") else "little"
    data = bytes(raw[4:12])
    return int.from_bytes(data[:4], order, signed=True) * 1_000_000_000 + int.from_bytes(data[4:8], order)


def init() -> None:
    if not rclpy.ok():
        middleware_defaults()
        rclpy.init()


def shutdown() -> None:
    rclpy.try_shutdown()

