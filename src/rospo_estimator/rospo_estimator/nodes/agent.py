"""One robot's estimator on the ROS graph: its own inputs and its neighbours' exchange, nothing else.

    ros2 run rospo_estimator agent --ros-args -p agent_id:=2 -p neighbors:=[1,3] -p num_agents:=4

mode lockstep: sample k is computed once its inputs for k and every neighbour's message for k-1
  are in; deterministic, the same as the in-process network runner, bit for bit.
mode live: each input sample is computed as it completes, with the newest neighbour messages;
  late, lost or missing neighbours are survived (the core leaves a silent neighbour out).
  Every sample is estimated; the estimate is published at most estimate_rate times a second
  (by the stamps; 0: every sample), and the newest is published once the inputs pause.

With -p control:=true the robot also closes the loop (interfaces.md section 6): /rospo/reference
(TwistStamped, world) in, /agent_<i>/force_command (WrenchStamped, world) out for every input
sample, from core/control.py: the estimate-free excitation until every robot has converged,
then the control law on the estimates.
"""
import dataclasses
import math
import os
import time
from collections import deque

from geometry_msgs.msg import TwistStamped, WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter

from rospo_msgs.msg import AgentInput, Exchange, Join, LoadEstimate

from rospo_estimator.io import bags
from rospo_estimator.nodes import qos
from rospo_estimator.core.agent import AgentEstimator
from rospo_estimator.core.control import STOP, AgentController, ControlParams, ReferenceFollower
from rospo_estimator.core.degradation import DegradationMonitor
from rospo_estimator.core.params import EstimatorParams
from rospo_estimator.nodes.util import declare_estimator_params, parameter_from_args, required, run
from rospo_estimator.core.messages import Measurement
from rospo_estimator.trace import trace_line
from rospo_estimator.nodes.convert import (estimate_bytes, exchange_bytes, exchange_from_raw, input_from_raw, to_ns,
                                           twist_from_raw, wrench_bytes, wrench_from_raw)


def default_name(args=None) -> str:
    """agent_<id> from the command line's agent_id, so that robots started alike do not clash;
    a remap (-r __node:=...) still wins."""
    import sys
    agent_id = parameter_from_args(sys.argv if args is None else args, "agent_id")
    try:
        return f"agent_{int(agent_id)}"
    except (TypeError, ValueError):
        return "agent"


_INFER_SAMPLES = 20        # input samples whose spacing gives the sample time when none is set
# Live estimates a second, at most. An estimate costs a publish here and a delivery at every
# reader: at 500 Hz, one per sample took the two cores of this machine past full (4 robots,
# their bridge and a recorder); at 200 Hz with 6 robots, 200 a second left the recorder 0.26 of
# a core and the graph 96-99 % of the samples, 50 a second 0.18 and 99.1-99.7 %. 50 Hz is
# past what a plot or an operator follows; the control law takes every sample's estimate
# inside the node, not from the topic.
ESTIMATE_RATE = 50.0
_HELD_S = 0.05             # an estimate held back is published once no input came for this long


class AgentNode(Node):
    def __init__(self):
        super().__init__(default_name())
        agent_id = required(self, "agent_id", Parameter.Type.INTEGER)
        neighbors = [int(j) for j in required(self, "neighbors", Parameter.Type.INTEGER_ARRAY)]
        num_agents = required(self, "num_agents", Parameter.Type.INTEGER)
        self.mode = self.declare_parameter("mode", "live").value
        if self.mode not in qos.MODES:
            raise SystemExit(f"agent {agent_id}: mode must be one of {qos.MODES}, got {self.mode!r}")
        # 0: from the input stamps (the median spacing of the first samples).
        sample_time = self.declare_parameter("sample_time", 0.0).value
        if sample_time < 0:
            raise SystemExit(f"agent {agent_id}: sample_time must be positive, or 0 for the input stamps' spacing")
        try:       # every parameter is checked now, before any input, whatever the sample time
            self._params = EstimatorParams(num_agents=num_agents, sample_time=sample_time or 0.01,
                                           **declare_estimator_params(self))
            self.core = AgentEstimator(agent_id, neighbors, self._params)
        except (ValueError, TypeError) as exc:
            raise SystemExit(f"agent {agent_id}: {exc}") from None
        self._sample_time_known = sample_time > 0
        # Live only: lockstep is paced by the estimates and compared with the in-process runner.
        estimate_rate = self.declare_parameter("estimate_rate", ESTIMATE_RATE).value
        if estimate_rate < 0:
            raise SystemExit(f"agent {agent_id}: estimate_rate must be positive, or 0 for every sample")
        self._estimate_period_ns = int(1e9 / estimate_rate) if estimate_rate > 0 and self.mode == "live" else 0
        self._published_stamp: int | None = None
        self._stepped_stamp: int | None = None      # the stamp of the last sample stepped
        self._held: object | None = None         # the newest estimate, while not yet published
        self.agent_id = agent_id
        self._twists: dict[int, tuple[float, float]] = {}            # stamp -> contact velocity
        self._wrenches: dict[int, tuple[float, float, float]] = {}   # stamp -> force x, y, torque
        self._ready = deque()
        self._inbox: dict[int, dict[int, object]] = {j: {} for j in self.core.neighbors}
        self._received: dict[int, list] = {j: [] for j in self.core.neighbors}   # live: since the last step
        self._spacing: list[int] = []          # first input intervals, to check sample_time against
        pub_qos, in_qos = qos.publisher_qos(self.mode), qos.input_qos(self.mode)
        self._exchange_pub = self.create_publisher(Exchange, f"/agent_{agent_id}/exchange", pub_qos)
        self._estimate_pub = self.create_publisher(LoadEstimate, f"/agent_{agent_id}/estimate", qos.estimate_qos())
        # Raw CDR in and out (nodes/wire.py): rosidl's Python messages cost more than the step.
        # Inputs as the pair of interfaces.md section 3, or as one AgentInput (rospo's bridge):
        # once one of those comes, the pair is left, so that the bridge can stop sending it.
        self._in_qos = in_qos
        self._split_subs = []
        self._subscribe_split()
        self._combined = False
        self._split_until: int | None = None     # newest stamp completed from the pair, when it was left
        self._newest: int | None = None          # newest stamp queued, from either
        self._split_floor: int | None = None     # ... when the pair was taken up again
        self.create_subscription(AgentInput, f"/agent_{agent_id}/input", self._on_input, in_qos, raw=True)
        self._listening: set[int] = set()       # neighbours whose exchange is subscribed to
        for j in self.core.neighbors:
            self._listen(j)
        # Each robot announces itself once: a robot outside the graph file (added mid-run)
        # lists neighbours that do not list it, and they start listening to it (live mode).
        self._join_pub = self.create_publisher(Join, qos.JOIN_TOPIC, qos.join_qos())
        self._join_pub.publish(Join(agent_id=agent_id, neighbors=list(self.core.neighbors)))
        self.create_subscription(Join, qos.JOIN_TOPIC, self._on_join, qos.join_qos())
        self._team_size = self.core.team_size
        self._tree_place: tuple[int, int] | None = None    # (parent, depth) last logged, totals "tree"
        # A gone neighbour this robot stands for (core: AgentEstimator.keeping): its inputs, if
        # the bridge still sends them, are taken while it does.
        self._kept_subs: dict[int, object] = {}
        self._kept_inputs: dict[int, Measurement] = {}
        self.controller = None
        if self.declare_parameter("control", False).value:
            try:
                control = ControlParams(**{f.name: self.declare_parameter(f.name, f.default).value
                                           for f in dataclasses.fields(ControlParams)})
            except (ValueError, TypeError) as exc:
                raise SystemExit(f"agent {agent_id}: {exc}") from None
            self.controller = AgentController(agent_id, self.core.neighbors, num_agents, control)
            self.reference = ReferenceFollower()
            self._command_pub = self.create_publisher(WrenchStamped, f"/agent_{agent_id}/force_command", pub_qos)
            self.create_subscription(TwistStamped, bags.REFERENCE, self._on_reference, in_qos)
        self._monitor = DegradationMonitor(agent_id)
        self._trace = _open_trace(agent_id)
        self._last_input: float | None = None         # monotonic time of the last input sample
        self._stepped_at = time.monotonic()            # ... and of the last sample stepped
        self.create_timer(1.0, self._watch_inputs)
        if self._estimate_period_ns:
            self.create_timer(_HELD_S, self._publish_held)
        ts = f"Ts {sample_time:g} s" if sample_time else f"Ts from the first {_INFER_SAMPLES} input stamps"
        self.get_logger().info(f"agent {agent_id}: neighbours {list(self.core.neighbors)} of {num_agents}, "
                               f"mode {self.mode}, {ts}" + (", control on" if self.controller else ""))

    # -- inputs ---------------------------------------------------------------------------------
    def _subscribe_split(self) -> None:
        i, in_qos = self.agent_id, self._in_qos
        self._split_subs = [
            self.create_subscription(TwistStamped, f"/agent_{i}/contact_twist", self._on_twist, in_qos, raw=True),
            self.create_subscription(WrenchStamped, f"/agent_{i}/force", self._on_wrench, in_qos, raw=True)]

    def _on_input(self, raw: bytes) -> None:
        sample = input_from_raw(raw)
        if not self._combined:
            self._combined = True
            for sub in self._split_subs:
                self.destroy_subscription(sub)
            self._split_subs = []
            self._twists.clear()
            self._wrenches.clear()
            self.get_logger().info(f"agent {self.agent_id}: inputs from /agent_{self.agent_id}/input "
                                   f"(rospo's bridge); /contact_twist and /force left")
        if self._split_until is not None:
            if sample.stamp_ns <= self._split_until:
                return             # had from the pair already
            self._split_until = None
        self._queue(sample)

    def _on_twist(self, raw: bytes) -> None:
        stamp, vx, vy = twist_from_raw(raw)
        self._pair(stamp, twist=(vx, vy))

    def _on_wrench(self, raw: bytes) -> None:
        stamp, fx, fy, tz = wrench_from_raw(raw)
        self._pair(stamp, wrench=(fx, fy, tz))

    def _pair(self, stamp: int, twist=None, wrench=None) -> None:
        if self._combined:
            return                 # a half already on its way when the pair was left
        if self._split_floor is not None and stamp <= self._split_floor:
            # Had from /input already: a lockstep (transient-local) pair taken up again replays
            # its history. Stepped, each would be rejected, and robots that rejected different
            # numbers of them would number their messages differently: the lockstep graph
            # stalled so, waiting for a message index its neighbour never sends.
            return
        if twist is not None:
            self._twists[stamp] = twist
        if wrench is not None:
            self._wrenches[stamp] = wrench
        if stamp in self._twists and stamp in self._wrenches:
            fx, fy, tz = self._wrenches.pop(stamp)
            if self.mode == "live":    # halves that will never be completed
                for table in (self._twists, self._wrenches):
                    for old in [s for s in table if s < stamp]:
                        del table[old]
            self._split_until = stamp if self._split_until is None else max(self._split_until, stamp)
            self._queue(Measurement(stamp, self._twists.pop(stamp), (fx, fy), tz))

    def _queue(self, sample: Measurement) -> None:
        self._ready.append(sample)
        self._newest = sample.stamp_ns if self._newest is None else max(self._newest, sample.stamp_ns)
        self._last_input = time.monotonic()
        self._advance()

    def _on_reference(self, msg: TwistStamped) -> None:
        v, w = (msg.twist.linear.x, msg.twist.linear.y), msg.twist.angular.z
        if math.isfinite(v[0] + v[1] + w):
            self.reference.update(to_ns(msg.header.stamp), v, w)
            if self.mode == "lockstep":
                self._advance()

    def _reference_behind(self, stamp_ns: int) -> bool:
        """Lockstep with the law on: while the reference comes on the samples' stamps (it did
        for the last sample), sample k waits for the reference of stamp k. It comes on its own
        topic, and under CPU load the executor took the input first: the law then ran on the
        reference of k-1, and the graph left the in-process loop by 4e-5 m/s. A reference on
        other stamps (a user's, at its own rate) holds nothing up, and before any reference the
        robots excite, which needs none."""
        if self.controller is None:
            return False
        newest = self.reference.newest_ns
        return newest is not None and newest == self._stepped_stamp and newest < stamp_ns

    def _listen(self, j: int) -> None:
        self._listening.add(j)
        self._inbox.setdefault(j, {})
        self._received.setdefault(j, [])
        self.create_subscription(Exchange, f"/agent_{j}/exchange",
                                 lambda raw, j=j: self._on_exchange(j, raw), qos.exchange_qos(self.mode), raw=True)

    def _on_join(self, msg: Join) -> None:
        """A robot that lists this one as a neighbour and that this one does not list: listen to
        it; the core takes it as a neighbour from its first message (AgentEstimator.add_neighbor)."""
        j = int(msg.agent_id)
        if j == self.agent_id or j in self._listening or self.agent_id not in msg.neighbors:
            return
        if self.mode != "live":
            self.get_logger().error(f"agent {self.agent_id}: agent {j} lists this robot as a neighbour but is not in "
                                    f"its neighbours; a robot joins a run in live mode only (lockstep replays a "
                                    f"fixed team): ignored")
            return
        self._listen(j)
        self.get_logger().warning(f"agent {self.agent_id}: agent {j} joins as a neighbour (announced on "
                                  f"{qos.JOIN_TOPIC}); the fits start again once the team counts it")

    def _on_exchange(self, j: int, raw: bytes) -> None:
        message = exchange_from_raw(raw)
        if self.mode == "live":
            self._received[j].append(message)
        else:
            self._inbox[j][message.sample] = message
            self._advance()

    # -- stepping -------------------------------------------------------------------------------
    def _infer_sample_time(self) -> bool:
        """Without a sample_time, wait for the first samples and take their median spacing."""
        if len(self._ready) <= _INFER_SAMPLES:
            return False
        stamps = [m.stamp_ns for m in self._ready]
        gaps = sorted(b - a for a, b in zip(stamps, stamps[1:]) if b > a)
        if not gaps:
            return False
        ts = gaps[len(gaps) // 2] * 1e-9
        self.core = AgentEstimator(self.agent_id, self.core.neighbors, self._params.replace(sample_time=ts))
        self._sample_time_known = True
        self._spacing = None
        self.get_logger().info(f"agent {self.agent_id}: sample_time {ts:.6g} s from the input stamps")
        return True

    def _advance(self) -> None:
        if not self._sample_time_known and not self._infer_sample_time():
            return
        while self._ready:
            k = self.core.sample
            if self.mode == "live":
                inbox = {j: got for j, got in self._received.items() if got}
                self._received = {j: [] for j in self._listening}
            elif k == 0:
                inbox = {}
            else:
                if any(k - 1 not in box for box in self._inbox.values()):
                    return
                if self._reference_behind(self._ready[0].stamp_ns):
                    return
                inbox = {}
                for j, box in self._inbox.items():
                    inbox[j] = box.pop(k - 1)
                    for old in [s for s in box if s < k - 1]:
                        del box[old]
            sample = self._ready.popleft()
            self._stepped_stamp = sample.stamp_ns
            self._stepped_at = time.monotonic()
            self._check_rate(sample.stamp_ns)
            if self._trace is not None:
                self._trace.write(trace_line(sample, inbox, self._kept_inputs))
            message, estimate = self.core.step(sample, inbox, self._kept_inputs or None)
            if self.core.team_size != self._team_size:
                self._team_size = self.core.team_size
                self.get_logger().warning(f"agent {self.agent_id}: the team counts {self._team_size} robots now "
                                          f"(a robot joined): m, J and z_C are estimated again from here")
            if self.core.tree is not None and (message.tree_parent, message.tree_depth) != self._tree_place:
                self._log_tree_place(message.tree_parent, message.tree_depth)
            if self.core.keeping or self._kept_subs:
                self._follow_kept()
            self._exchange_pub.publish(exchange_bytes(message))
            if estimate is not None:
                self._publish_estimate(estimate, sample.stamp_ns)
                line = self._monitor.update(estimate, time.monotonic())
                if line:
                    self.get_logger().warning(line)
            if self.controller is not None:
                was = self.controller.mode
                force = self.controller.command(estimate, sample.velocity, self.reference.value,
                                                self.core.neighbor_states(), self.core.team_split)
                if self.controller.mode == STOP and was != STOP:
                    self.get_logger().error(f"agent {self.agent_id}: a death cut the team in parts (the law has no "
                                            "model of who still pushes): stopping the load")
                self._command_pub.publish(wrench_bytes(sample.stamp_ns, *force))

    def _publish_estimate(self, estimate, stamp: int) -> None:
        """Every sample, or (live) the first after estimate_period has passed since the last
        one published, less half a sample: rates up to estimate_rate lose no sample to jitter."""
        period = self._estimate_period_ns
        last = self._published_stamp
        if period and last is not None and last <= stamp < last + period - self.core.params.sample_time * 5e8:
            self._held = estimate
            return
        self._held = None
        self._published_stamp = stamp
        self._estimate_pub.publish(estimate_bytes(estimate))

    def _publish_held(self) -> None:
        """The newest estimate out once the inputs pause: a reader always ends on the last one."""
        if self._held is not None and time.monotonic() - (self._last_input or 0.0) > _HELD_S:
            estimate, self._held = self._held, None
            self._estimate_pub.publish(estimate_bytes(estimate))

    def _log_tree_place(self, parent: int, depth: int) -> None:
        """Where this robot sits in the totals' spanning tree, each time that changes."""
        before, self._tree_place = self._tree_place, (parent, depth)
        if depth == 0:
            self.get_logger().info(f"agent {self.agent_id}: root of the totals' spanning tree")
        elif parent:
            self.get_logger().info(f"agent {self.agent_id}: totals' spanning tree: parent {parent}, depth {depth}")
        elif before is not None and before[0]:        # (at start-up, none yet: no news)
            self.get_logger().warning(f"agent {self.agent_id}: no path to the totals' root: the fits take the "
                                      f"consensus' totals after tree_max_lag")

    def _follow_kept(self) -> None:
        keeping = set(self.core.keeping)
        for j in keeping - set(self._kept_subs):
            self._kept_subs[j] = self.create_subscription(
                AgentInput, f"/agent_{j}/input", lambda raw, j=j: self._on_kept_input(j, raw), self._in_qos, raw=True)
            self.get_logger().warning(f"agent {self.agent_id}: agent {j} is gone; standing for it in the consensus"
                                      f" (its inputs from /agent_{j}/input, while they come)")
        for j in set(self._kept_subs) - keeping:
            self.destroy_subscription(self._kept_subs.pop(j))
            self._kept_inputs.pop(j, None)
            self.get_logger().info(f"agent {self.agent_id}: agent {j} is heard again; no longer standing for it")

    def _on_kept_input(self, j: int, raw: bytes) -> None:
        self._kept_inputs[j] = input_from_raw(raw)

    def _watch_inputs(self) -> None:
        """Once a second: say so while input samples have stopped coming (they had come), and
        in lockstep while a sample that came waits for its neighbours' messages."""
        if self._last_input is None:
            return
        waiting = time.monotonic() - self._stepped_at
        if self.mode == "lockstep" and self._ready and self._sample_time_known and waiting > 1.0:
            k = self.core.sample
            missing = sorted(j for j, box in self._inbox.items() if k > 0 and k - 1 not in box)
            what = (f"message {k - 1} of neighbour(s) {missing}" if missing else
                    "the reference" if self._reference_behind(self._ready[0].stamp_ns) else None)
            if what:
                self.get_logger().warning(f"agent {self.agent_id}: sample {k} has waited {waiting:.0f} s for {what} "
                                          f"({len(self._ready)} input samples queued)")
        quiet = time.monotonic() - self._last_input
        if quiet > 1.0 and self._combined:        # rospo's bridge gone: listen to the pair again
            self._combined = False
            self._split_floor = self._newest
            self._subscribe_split()
        if quiet > 1.0:
            self.get_logger().warning(f"agent {self.agent_id}: no input sample for {quiet:.0f} s "
                                      f"(/agent_{self.agent_id}/contact_twist and /force: is the bridge running?)")

    def _check_rate(self, stamp: int) -> None:
        """Say once if the inputs do not come every sample_time: lengths would scale wrongly."""
        spacing = self._spacing
        if spacing is None:
            return
        spacing.append(stamp)
        if len(spacing) < 101:
            return
        gaps = sorted(b - a for a, b in zip(spacing, spacing[1:]) if b > a)
        self._spacing = None
        if not gaps:
            return
        median = gaps[len(gaps) // 2] * 1e-9
        expected = self.core.params.sample_time
        if abs(median - expected) > 0.1 * expected:
            self.get_logger().error(f"agent {self.agent_id}: inputs come every {1e3 * median:.2f} ms but "
                                    f"sample_time is {1e3 * expected:.2f} ms; set -p sample_time:={median:.6g}")

    def close(self) -> None:
        c = self.core
        if self._trace is not None:
            self._trace.close()
        if self.controller is not None:
            at, stop = self.controller.switched_at, self.controller.stopped_at
            waiting = self.controller.params.wait_for_team
            self.get_logger().info(f"agent {self.agent_id}: control " + (
                f"tracking from t = {at:.1f} s, stopping the load from {stop:.1f} s (the team was cut in parts)"
                if stop is not None else f"tracking since t = {at:.1f} s (from its first input)" if at is not None
                else "still waiting for the team, pushing nothing (not every robot converged)" if waiting
                else "still exciting (not every robot converged)"))
        self.get_logger().info(f"agent {self.agent_id}: {c.sample} samples handled, {c.rejected_samples} "
                               f"rejected, {c.rejected_messages} neighbour messages rejected")
        if c.missed_samples or c.lost_messages or c.late_messages:
            self.get_logger().warning(f"agent {self.agent_id}: {c.missed_samples} input samples missed, "
                                      f"{c.lost_messages} neighbour messages lost, {c.late_messages} late")


def _open_trace(agent_id: int):
    """ROSPO_TRACE=DIR: every step's input sample and the neighbour messages it was handed, to
    DIR/agent_<i>.trace, so that a live run's timing can be replayed in one process
    (rospo_estimator.trace)."""
    where = os.environ.get("ROSPO_TRACE")
    # Line-buffered: a robot killed mid-run leaves every step it took but the one it was
    # writing, and its neighbours' traces name the messages it sent.
    return open(os.path.join(where, f"agent_{agent_id}.trace"), "w", buffering=1) if where else None


def main(argv=None) -> None:
    run(AgentNode, argv)


if __name__ == "__main__":
    main()
