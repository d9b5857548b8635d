"""A lossy, slow network between the robots, for fault tests on the real graph.

    ros2 run rospo_estimator link --ros-args -p agents:=[1,2,3,4] -p delay:=0.02 -p loss:=0.1

Takes each /agent_<j>/exchange and publishes it again on /link/agent_<j>/exchange after `delay`
s (plus a uniform jitter up to `jitter` s), dropping each message with probability `loss`.
Agents listen through it when their neighbours' topics are remapped
(-r /agent_<j>/exchange:=/link/agent_<j>/exchange; `scripts/rospo play --link-delay` does it).
Like a DDS reader, one link never delivers an older message after a newer one. Where tc netem
exists, it is the better tool; this kernel has none.
"""
import heapq
import random
import time

from rclpy.node import Node
from rclpy.parameter import Parameter

from rospo_msgs.msg import Exchange

from rospo_estimator.nodes import qos
from rospo_estimator.nodes.util import required, run


class DelayLine:
    """Messages due at their arrival time plus the delay, in order per source, some dropped."""

    def __init__(self, delay: float, jitter: float, loss: float, seed: int):
        self.delay, self.jitter, self.loss = delay, jitter, loss
        self.rng = random.Random(seed)
        self._queue: list[tuple[float, int, int, bytes]] = []    # (due, seq, source, raw)
        self._last_due: dict[int, float] = {}
        self._seq = 0
        self.dropped = self.passed = 0

    def push(self, source: int, raw: bytes, now: float) -> None:
        if self.rng.random() < self.loss:
            self.dropped += 1
            return
        due = max(now + self.delay + self.rng.uniform(0.0, self.jitter), self._last_due.get(source, 0.0))
        self._last_due[source] = due
        self._seq += 1
        heapq.heappush(self._queue, (due, self._seq, source, raw))

    def due(self, now: float) -> list[tuple[int, bytes]]:
        out = []
        while self._queue and self._queue[0][0] <= now:
            _, _, source, raw = heapq.heappop(self._queue)
            out.append((source, raw))
        self.passed += len(out)
        return out

    def next_due(self) -> float | None:
        return self._queue[0][0] if self._queue else None


class LinkNode(Node):
    def __init__(self):
        super().__init__("link")
        agents = [int(a) for a in required(self, "agents", Parameter.Type.INTEGER_ARRAY)]
        delay = self.declare_parameter("delay", 0.0).value
        jitter = self.declare_parameter("jitter", 0.0).value
        loss = self.declare_parameter("loss", 0.0).value
        seed = self.declare_parameter("seed", 0).value
        if delay < 0 or jitter < 0 or not 0.0 <= loss < 1.0:
            raise SystemExit(f"link: delay and jitter must be >= 0 and loss in [0, 1), got {delay}, {jitter}, {loss}")
        self.line = DelayLine(delay, jitter, loss, seed)
        self.pubs = {a: self.create_publisher(Exchange, f"/link/agent_{a}/exchange", qos.publisher_qos("live"))
                     for a in agents}
        for a in agents:
            self.create_subscription(Exchange, f"/agent_{a}/exchange", lambda raw, a=a: self._on(a, raw),
                                     qos.exchange_qos("live"), raw=True)
        # Release what is due at 1 ms steps (a timer per message would cost more than the messages).
        self.create_timer(0.001, self._release)
        self.get_logger().info(f"link: agents {agents}, delay {1e3 * delay:g} ms + up to {1e3 * jitter:g} ms, "
                               f"loss {100 * loss:g} %")

    def _on(self, source: int, raw: bytes) -> None:
        self.line.push(source, bytes(raw), time.monotonic())
        self._release()

    def _release(self) -> None:
        for source, raw in self.line.due(time.monotonic()):
            self.pubs[source].publish(raw)

    def close(self) -> None:
        self.get_logger().info(f"link: {self.line.passed} messages passed, {self.line.dropped} dropped")


def main(argv=None) -> None:
    run(LinkNode, argv)


if __name__ == "__main__":
    main()
