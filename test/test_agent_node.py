"""The agent executable as a robot starts it: the command line of interfaces.md section 3."""
from processes import Process, python
from rospo_bringup.launcher import NodeSpec, executable_path

# Until the agent subscribes to every topic of WAIT_FOR, then a little more for the matching.
WAIT_FOR_AGENT = r'''
end = time.monotonic() + 30
while time.monotonic() < end and not all(node.count_subscribers(t) for t in WAIT_FOR):
    rclpy.spin_once(node, timeout_sec=0.1)
for _ in range(5):
    rclpy.spin_once(node, timeout_sec=0.1)
'''

FEEDER = r'''
import sys, time, rclpy
from geometry_msgs.msg import TwistStamped, WrenchStamped
from rospo_msgs.msg import LoadEstimate, Exchange
rclpy.init()
node = rclpy.create_node("feeder")
got, exchanged = [], []
node.create_subscription(LoadEstimate, "/agent_2/estimate", got.append, 100)
node.create_subscription(Exchange, "/agent_2/exchange", exchanged.append, 100)
twist = node.create_publisher(TwistStamped, "/agent_2/contact_twist", 100)
force = node.create_publisher(WrenchStamped, "/agent_2/force", 100)
WAIT_FOR = ("/agent_2/force", "/agent_2/contact_twist")
''' + WAIT_FOR_AGENT + r'''
gap = range(40, 60) if len(sys.argv) > 2 and sys.argv[2] == "gap" else ()
for k in range(int(sys.argv[1]) if len(sys.argv) > 1 else 50):
    if k in gap:                           # lost on the way: never published
        continue
    t, w = TwistStamped(), WrenchStamped()
    for m in (t, w):
        m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = 100, k * 10_000_000, "world"
    t.twist.linear.x, w.wrench.force.y = 0.1, 0.5
    if k == 20:
        w.wrench.force.x = float("nan")
    twist.publish(t); force.publish(w)
    due = time.monotonic() + 0.01          # at the sample rate, as a robot's inputs come
    while time.monotonic() < due:
        rclpy.spin_once(node, timeout_sec=0.002)
end = time.monotonic() + 10
while time.monotonic() < end and len(exchanged) < (30 if gap else 50):
    rclpy.spin_once(node, timeout_sec=0.05)
end = time.monotonic() + 0.5                # an estimate held back comes once the inputs pause
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
print("ESTIMATES", len(got), "EXCHANGED", len(exchanged), "REJECTED", max(e.rejected_samples for e in got), flush=True)
print("SAMPLES", ",".join(str(e.sample) for e in got), flush=True)
'''


def agent_command(*params):
    spec = NodeSpec("agent", "rospo_estimator", "agent")
    args = ["--ros-args"]
    for p in params:
        args += ["-p", p]
    return [str(executable_path(spec)), *args]


def run_fed(feeder_code: str, feeder_name: str, params, agent_name: str, timeout: float = 90):
    """An agent started with params and a feeder script that drives it; once the feeder is done
    (it must exit 0), both are stopped: (agent, feeder), their output kept."""
    agent = Process(agent_command(*params), agent_name)
    feeder = python(feeder_code, feeder_name)
    try:
        assert feeder.wait(timeout=timeout) == 0, feeder.output() + agent.output()
    finally:
        feeder.stop()
        agent.stop()
    return agent, feeder


def test_the_spec_command_line_starts_a_robot_that_survives_silent_neighbours():
    agent = Process(agent_command("agent_id:=2", "neighbors:=[1,3]", "num_agents:=4"), "agent2")
    feeder = python(FEEDER, "feeder")
    try:
        assert feeder.wait(timeout=90) == 0, feeder.output() + agent.output()
        assert agent.alive(), agent.output()
    finally:
        feeder.stop()
        agent.stop()
    line = next(line for line in feeder.output().splitlines() if line.startswith("ESTIMATES"))
    _, estimates, _, exchanged, _, rejected = line.split()
    assert int(exchanged) == 50          # one exchange message per input sample, even the bad one
    assert int(rejected) == 1
    # estimate_rate (50 a second) of the 100 a second, never the NaN sample's, the newest last
    line = next(line for line in feeder.output().splitlines() if line.startswith("SAMPLES"))
    samples = [int(s) for s in line.split()[1].split(",")]
    assert 20 not in samples and samples[-1] == 49 and 20 <= int(estimates) <= 27, samples
    out = agent.output()
    assert "agent 2: 50 samples handled, 1 rejected, 0 neighbour messages rejected" in out
    # No sample_time on the command line: taken from the inputs' stamps (10 ms apart here).
    assert "agent 2: sample_time 0.01 s from the input stamps" in out, out
    assert "[agent_2]" in out and "Traceback" not in out, out     # named from agent_id, ended quietly
    assert agent.proc.returncode == 0, out


def test_a_live_agent_publishes_at_most_estimate_rate_and_always_its_last_estimate():
    """At 500 Hz an estimate per sample costs more than two cores have (docs/evaluation.md, Live
    reliability): a live agent estimates every sample and publishes estimate_rate a second."""
    agent, feeder = run_fed(FEEDER, "feeder", ("agent_id:=2", "neighbors:=[1,3]", "num_agents:=4",
                                               "estimate_rate:=20.0"), "agent2-rate")
    line = next(line for line in feeder.output().splitlines() if line.startswith("SAMPLES"))
    samples = [int(s) for s in line.split()[1].split(",")]
    _, _, _, exchanged, _, _ = next(line for line in feeder.output().splitlines() if line.startswith("ESTIMATES")).split()
    assert int(exchanged) == 50                        # the consensus still runs every sample
    assert samples[-1] == 49, samples                  # the newest, once the inputs paused
    spacing = [b - a for a, b in zip(samples, samples[1:-1])]
    assert spacing and min(spacing) >= 5 - 1, samples  # 50 ms apart at most 20 a second, less half a sample
    assert len(samples) <= 50 // 5 + 2, samples
    assert "agent 2: 50 samples handled, 1 rejected" in agent.output()


def test_bad_agent_parameters_are_refused_with_one_line():
    for params, words in ((("agent_id:=2", "neighbors:=[2,3]", "num_agents:=4"), "itself"),
                          (("neighbors:=[1,3]", "num_agents:=4"), "agent_id"),
                          (("agent_id:=2", "num_agents:=4"), "parameter 'neighbors' is required"),
                          (("agent_id:=two", "neighbors:=[1,3]", "num_agents:=4"), "'agent_id' must be integer"),
                          (("agent_id:=2", "neighbors:=[1,3]", "num_agents:=4", "mode:=fast"), "mode"),
                          (("agent_id:=2", "neighbors:=[1,3]", "num_agents:=4", "rotation_friction:=lots"),
                           "rotation_friction"),
                          (("agent_id:=2", "neighbors:=[1,3]", "num_agents:=4", "estimate_rate:=-1.0"), "estimate_rate")):
        proc = Process(agent_command(*params), "bad-agent")
        try:
            code = proc.wait(timeout=30)
        finally:
            proc.stop()
        out = proc.output().strip().splitlines()
        assert code != 0 and any(words in line for line in out[-2:]), (params, out)
        assert not any("Traceback" in line for line in out), (params, out)


def test_an_agent_says_when_sample_time_does_not_match_its_inputs():
    """Inputs every 10 ms, sample_time 8 ms: the agent logs what to set."""
    import sys
    agent = Process(agent_command("agent_id:=2", "neighbors:=[1,3]", "num_agents:=4", "sample_time:=0.008"),
                    "agent-rate")
    feeder = Process([sys.executable, "-c", FEEDER, "120"], "feeder-rate")
    try:
        feeder.wait(timeout=90)
    finally:
        feeder.stop()
        agent.stop()
    assert "inputs come every 10.00 ms but sample_time is 8.00 ms; set -p sample_time:=0.01" in agent.output()


def test_ctrl_c_twice_ends_an_agent_quietly_with_exit_code_0():
    """ros2 launch passes SIGINT on after the terminal sent it: the node gets two."""
    import signal
    import time

    from processes import wait_for
    agent = Process(agent_command("agent_id:=3", "neighbors:=[2,4]", "num_agents:=4"), "agent-sigint")
    try:
        wait_for(lambda: "agent 3: neighbours" in agent.output(), 30, "the agent to start")
        agent.kill(signal.SIGINT)
        time.sleep(0.02)
        agent.kill(signal.SIGINT)
        code = agent.wait(timeout=20)
    finally:
        agent.stop()
    out = agent.output()
    assert code == 0, out
    assert "Traceback" not in out and "KeyboardInterrupt" not in out and "Failed to publish" not in out, out
    assert "agent 3: 0 samples handled" in out, out          # its last line still reached the log


def test_an_agent_says_once_a_second_while_inputs_are_lost_and_neighbours_silent():
    """Samples 40-59 of 300 never arrive, neighbours 1 and 3 never speak: the agent counts the
    missed samples in its estimates and logs them, once a second, not once per sample; and
    when the inputs stop, it says that too."""
    import sys
    import time
    agent = Process(agent_command("agent_id:=2", "neighbors:=[1,3]", "num_agents:=4", "sample_time:=0.01"),
                    "agent-degraded")
    feeder = Process([sys.executable, "-c", FEEDER, "300", "gap"], "feeder-gap")
    try:
        assert feeder.wait(timeout=90) == 0, feeder.output()
        time.sleep(2.5)                      # inputs have stopped: the agent says so
    finally:
        feeder.stop()
        agent.stop()
    out = agent.output()
    lines = [line for line in out.splitlines() if "degraded over the last" in line]
    assert any("20 input samples missed, 1 input samples rejected" in line and "2 neighbour(s) silent" in line
               for line in lines), out
    assert 1 <= len(lines) <= 5, lines        # 3 s of inputs: a line a second, not one per sample
    assert "agent 2: no input sample for" in out, out
    assert "agent 2: 20 input samples missed, 0 neighbour messages lost, 0 late" in out, out


SWITCHER = r'''
import time, rclpy
from geometry_msgs.msg import TwistStamped, WrenchStamped
from rospo_msgs.msg import AgentInput, LoadEstimate
rclpy.init()
node = rclpy.create_node("switcher")
got = []
node.create_subscription(LoadEstimate, "/agent_2/estimate", got.append, 100)
twist = node.create_publisher(TwistStamped, "/agent_2/contact_twist", 100)
force = node.create_publisher(WrenchStamped, "/agent_2/force", 100)
both = node.create_publisher(AgentInput, "/agent_2/input", 100)
WAIT_FOR = ("/agent_2/force", "/agent_2/input")
''' + WAIT_FOR_AGENT + r'''
for k in range(60):
    t, w, i = TwistStamped(), WrenchStamped(), AgentInput()
    for m in (t, w, i):
        m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = 100, k * 10_000_000, "world"
    t.twist.linear.x = i.velocity.x = 0.1
    w.wrench.force.y = i.force.y = 0.5
    if k >= 20:                            # rospo's bridge: every sample as one message too
        both.publish(i)
    if k < 30:                             # ... and the pair, while the agent still listens to it
        twist.publish(t); force.publish(w)
    due = time.monotonic() + 0.01
    while time.monotonic() < due:
        rclpy.spin_once(node, timeout_sec=0.002)
end = time.monotonic() + 10
while time.monotonic() < end and len(got) < 60:
    rclpy.spin_once(node, timeout_sec=0.05)
time.sleep(1.0)
stamps = [e.header.stamp.nanosec // 10_000_000 for e in got]
print("STAMPS", ",".join(map(str, stamps)), "REJECTED", max(e.rejected_samples for e in got),
      "PAIR", node.count_subscribers("/agent_2/force"), flush=True)
'''


def test_an_agent_takes_its_inputs_as_one_message_or_the_pair_and_each_sample_once():
    # estimate_rate 0: every sample's estimate is published, the evidence of each one taken
    agent, feeder = run_fed(SWITCHER, "switcher", ("agent_id:=2", "neighbors:=[1,3]", "num_agents:=4",
                                                   "sample_time:=0.01", "estimate_rate:=0.0"), "agent2")
    line = next(line for line in feeder.output().splitlines() if line.startswith("STAMPS"))
    _, stamps, _, rejected, _, pair = line.split()
    assert [int(s) for s in stamps.split(",")] == list(range(60))    # every sample, once, in order
    assert int(rejected) == 0
    assert int(pair) == 0               # the pair left, so that a bridge can stop sending it
    assert "agent 2: inputs from /agent_2/input" in agent.output()


LOCKSTEP_FEEDER = r'''
import time, rclpy
from rospo_msgs.msg import AgentInput
from rospo_estimator.nodes import qos
rclpy.init()
node = rclpy.create_node("lockstep_feeder")
both = node.create_publisher(AgentInput, "/agent_2/input", qos.publisher_qos("lockstep"))
WAIT_FOR = ("/agent_2/input",)
''' + WAIT_FOR_AGENT + r'''
for k in range(5):
    i = AgentInput()
    i.header.stamp.sec, i.header.stamp.nanosec, i.header.frame_id = 100, k * 10_000_000, "world"
    i.velocity.x, i.force.y = 0.1, 0.5
    both.publish(i)
end = time.monotonic() + 3.5
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
'''


def test_a_lockstep_agent_says_which_neighbour_message_its_next_sample_waits_for():
    """Lockstep steps sample k once every neighbour's message k-1 is in: with neighbours that
    never speak, sample 0 is stepped and sample 1 waits; the agent names what for, once a
    second, so that a stalled graph shows where it is stuck."""
    agent, _ = run_fed(LOCKSTEP_FEEDER, "lockstep-feeder", ("agent_id:=2", "neighbors:=[1,3]", "num_agents:=4",
                                                             "sample_time:=0.01", "mode:=lockstep"),
                       "agent-lockstep-wait", timeout=60)
    out = agent.output()
    lines = [line for line in out.splitlines() if "has waited" in line]
    assert lines and all("agent 2: sample 1 has waited" in line and "for message 0 of neighbour(s) [1, 3] "
                         "(4 input samples queued)" in line for line in lines), out
    assert len(lines) <= 4, lines                  # once a second, not once per sample
    assert "agent 2: 1 samples handled" in out, out
