"""The ROS graph across real processes over DDS on loopback: bridge, agents, player and recorder."""
import dataclasses
import json
import math
import re
import shutil

import numpy as np
import pytest
import yaml

from experiments import ROOT, experiment, rospo
from rospo_estimator.core.network import NetworkRunner
from rospo_estimator.core.params import EstimatorParams
from rospo_estimator.io.experiment import read_experiment
from rospo_estimator.io.files import load_graph, load_platform
from rospo_estimator.cli.report import read_estimates


def files(exp):
    return exp / "bag", exp / "platform.yaml", exp / "graph.yaml"


def offline_estimates(exp, own=None, **params):
    """own: per agent, the parameters in which it differs from the team's."""
    bag, platform, graph = files(exp)
    g = load_graph(graph)
    data = read_experiment(bag, load_platform(platform), g)
    ts = float(np.median(np.diff(data.stamps_ns))) * 1e-9
    team = EstimatorParams(num_agents=len(g.agents), sample_time=ts, **params)
    net = NetworkRunner(g, team, agent_params={a: team.replace(**p) for a, p in (own or {}).items()})
    out = {a: [] for a in g.agents}
    for sample in data.samples:
        for a, e in net.step(sample).items():
            if e is not None:
                out[a].append(e)
    return out


def test_lockstep_playback_equals_the_in_process_network_to_the_last_bit(tmp_path):
    exp = experiment("rospo_ideal", 50.0)
    bag, platform, graph = files(exp)
    # A params file with a non-default value for every node and one for agent 2's alone, and a
    # --param over the file's: the agents must read all three, or nothing matches.
    params = tmp_path / "estimator.yaml"
    params.write_text(ROOT.joinpath("src/rospo_bringup/config/estimator.yaml").read_text()
                      .replace("consensus_order: 0 ", "consensus_order: 2 ")
                      + "agent_2:\n  ros__parameters:\n    thrust_tolerance: 0.03\n")
    run = rospo("play", bag, "--platform", platform, "--graph", graph, "--out", tmp_path / "run", "--lockstep",
                "--no-plots", "--params", params, "--param", "mass_memory=50")
    assert run.returncode == 0, run.stderr[-3000:] + run.stdout[-2000:]
    played = read_estimates(tmp_path / "run" / "estimates")
    reference = offline_estimates(exp, {2: {"thrust_tolerance": 0.03}}, consensus_order=2, mass_memory=50.0)
    last = repr(dataclasses.astuple(reference[1][-1]))
    for other in (offline_estimates(exp), offline_estimates(exp, consensus_order=2, mass_memory=50.0),
                  offline_estimates(exp, {2: {"thrust_tolerance": 0.03}}, consensus_order=2)):
        assert last != repr(dataclasses.astuple(other[1][-1]))       # each of the three matters
    assert sorted(played) == sorted(reference)
    for agent, rows in reference.items():
        assert len(played[agent]) == len(rows) == 5001
        for ours, theirs in zip(played[agent], rows):
            # repr compares floats bit for bit and NaN equal to NaN
            assert repr(dataclasses.astuple(ours)) == repr(dataclasses.astuple(theirs))
    # every stage ran in this run, so the equality covers all of them
    assert reference[1][-1].stages_ready == 0b11111111111
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["mode"] == "lockstep" and metrics["samples_sent"] == 5001
    # `evaluate` of the recorded run gives the metrics `play` wrote
    again = rospo("evaluate", bag, "--platform", platform, "--graph", graph, tmp_path / "run",
                  "--out", tmp_path / "again", "--no-plots")
    assert again.returncode == 0, again.stderr
    assert json.loads((tmp_path / "again" / "metrics.json").read_text())["agents"] == metrics["agents"]


def _without_topic(exp, topic, dest):
    from rospo_estimator.io import bags
    with bags.BagWriter(dest) as writer:
        types = bags.bag_topics(exp / "bag")
        for t, stamp, msg in bags.read_messages(exp / "bag"):
            if t != topic:
                writer.write(t, types[t], msg, stamp)
    return dest


@pytest.mark.parametrize("case", ["missing-topic", "disconnected-graph", "turret-not-in-bag", "agents-mismatch",
                                  "no-bag", "bad-yaml", "foreign-truth"])
def test_play_refuses_bad_inputs_with_one_line(case, tmp_path):
    exp = experiment("rospo_ideal", 2.0)
    bag, platform, graph = files(exp)
    if case == "missing-topic":
        bag = _without_topic(exp, "/rospo/mocap/turret_3/twist", tmp_path / "bag")
        words = "/rospo/mocap/turret_3/twist"
    elif case == "disconnected-graph":
        graph = tmp_path / "graph.yaml"
        graph.write_text(yaml.safe_dump({"graph": {"agents": [1, 2, 3, 4], "edges": [[1, 2], [3, 4]]}}))
        words = "not connected"
    elif case == "turret-not-in-bag":
        doc = yaml.safe_load(platform.read_text())
        doc["platform"]["turrets"] = ["turret_1", "turret_2", "turret_3", "turret_5"]
        platform = tmp_path / "platform.yaml"
        platform.write_text(yaml.safe_dump(doc))
        words = "turret_5"
    elif case == "agents-mismatch":
        graph = tmp_path / "graph.yaml"
        graph.write_text(yaml.safe_dump({"graph": {"agents": [1, 2, 3], "edges": [[1, 2], [2, 3]]}}))
        words = "do not match"
    elif case == "no-bag":
        bag = tmp_path / "nothing"
        words = "no such bag"
    elif case == "foreign-truth":          # a truth.npz of another tool beside the bag
        shutil.copytree(bag, tmp_path / "exp" / "bag")
        bag = tmp_path / "exp" / "bag"
        np.savez(tmp_path / "exp" / "truth.npz", time=np.arange(3.0), pose=np.zeros((3, 7)))
        words = "not a rospo truth file"
    else:
        graph = tmp_path / "graph.yaml"
        graph.write_text("graph: [1, 2\n")
        words = "not valid YAML"
    run = rospo("play", bag, "--platform", platform, "--graph", graph, "--out", tmp_path / "run", "--lockstep")
    assert run.returncode != 0
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rospo: ") and words in lines[0], run.stderr
    assert not (tmp_path / "run" / "logs").exists(), "no node may start on bad input"


class FaultRun:
    """A live play of rospo_ideal with a fault option: its estimates per agent, by the time
    since the first stamp, against the experiment's true rate."""

    def __init__(self, tmp_path, seconds: float, *fault, scenario: str = "rospo_ideal"):
        exp = experiment(scenario, seconds)
        bag, platform, graph = files(exp)
        run = rospo("play", bag, "--platform", platform, "--graph", graph, "--out", tmp_path / "run", *fault,
                    "--no-plots")
        assert run.returncode == 0, run.stderr[-3000:]
        self.stderr = run.stderr
        self.estimates = read_estimates(tmp_path / "run" / "estimates")
        self.t0 = min(e.stamp_ns for rows in self.estimates.values() for e in rows)
        truth = np.load(exp / "truth.npz")
        self.omega_true = dict(zip(truth["stamps_ns"].tolist(), truth["omega"]))
        self.z_i_true = dict(zip(truth["stamps_ns"].tolist(), truth["z_i"]))

    def after(self, agent: int, seconds: float):
        return [e for e in self.estimates[agent] if (e.stamp_ns - self.t0) * 1e-9 > seconds]

    def omega_rms(self, rows) -> float:
        return float(np.sqrt(np.mean(np.square([e.omega - self.omega_true[e.stamp_ns] for e in rows]))))

    def omega_published_rms(self, rows) -> float:
        """RMS error of the rates published: NaN is a robot that cannot vouch, not a wrong rate."""
        err = np.array([e.omega - self.omega_true[e.stamp_ns] for e in rows])
        return float(np.sqrt(np.mean(np.square(err[np.isfinite(err)]))))


def test_a_killed_agent_does_not_stop_the_others_in_a_live_run(tmp_path):
    run = FaultRun(tmp_path, 14.0, "--kill", "2@5")
    last = {a: (max(e.stamp_ns for e in rows) - run.t0) * 1e-9 for a, rows in run.estimates.items()}
    assert last[2] < 7.0, "agent 2 was killed at 5 s of playback"
    for a in (1, 3, 4):
        assert last[a] > 13.0, (a, last)
        assert len(run.after(a, 9.0)) > 150      # of 5 s at estimate_rate, 50 a second
    # agents 3 and 4 still have their edge: their rate stays right after agent 2 died
    for a in (3, 4):
        assert run.omega_rms(run.after(a, 9.0)) < 0.02, a
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["mode"] == "live"
    fractions = {a: v["fraction_processed"] for a, v in metrics["live"]["per_agent"].items()}
    assert fractions["2"] < 6.0 / 14.0 and all(0.0 < f <= 1.0 for f in fractions.values()), fractions
    # play says what happened to whom: agent 2, killed, estimated only the first 5 s of 14
    said = [line for line in run.stderr.splitlines()
            if line.startswith(("rospo: warning: fell behind", "rospo: note: lost on the way"))]
    assert len(said) == 1 and "agent 2 " in said[0] and "killed at 5 s" in said[0], run.stderr[-2000:]
    # the others found it silent, and said so while it lasted, not once per sample
    for a in (1, 3):
        log = (tmp_path / "run" / "logs" / f"agent_{a}.log").read_text()
        said = [line for line in log.splitlines() if "1 neighbour(s) silent" in line]
        assert 3 <= len(said) <= 12, (a, said)


def test_a_neighbour_stands_for_a_killed_agent_on_the_real_graph(tmp_path):
    """A 4-robot ring played live; agent 2 is killed at 16 s, once the centroid has settled.
    Agent 1 (its neighbour of smallest id) says it stands for it, takes its inputs from
    /agent_2/input, and every survivor's z_i stays about the centroid of all four contact
    points: within 1 cm RMS over the last 8 s (without, it would move |z_2| / 3, 13 cm)."""
    run = FaultRun(tmp_path, 30.0, "--kill", "2@16", scenario="ring_4")
    log = (tmp_path / "run" / "logs" / "agent_1.log").read_text()
    assert "agent 2 is gone; standing for it" in log, log[-2000:]
    for a in (1, 3, 4):
        rows = [e for e in run.after(a, 22.0) if np.isfinite(e.z_i[0])]
        assert len(rows) > 200, (a, len(rows))         # of 8 s at estimate_rate, 50 a second
        err = [np.hypot(*np.subtract(e.z_i, run.z_i_true[e.stamp_ns][a - 1])) for e in rows]
        assert np.sqrt(np.mean(np.square(err))) < 0.01, (a, np.sqrt(np.mean(np.square(err))))


def test_a_restarted_agent_rejoins_a_live_run_and_nobody_else_restarts(tmp_path):
    """Agent 2's process is killed 5 s into a live run and started again at once: a new
    process, its sample count from 0, its neighbours take its new messages (none rejected),
    it estimates its rate again. Agents 3 and 4 keep their rates throughout, and never
    restart (a process starting can starve them of CPU for most of a second: then they find
    every neighbour silent and publish no rate until one speaks again, not a wrong one); agent
    1, whose
    one edge is to agent 2, loses its rate while 2 is down and finds it again. (Its centroid
    settles again about 10 s after it is back when the machine keeps up; under CPU load, late
    samples can keep it from settling within this run: test_network_accuracy checks it under
    live timing in one process.)"""
    run = FaultRun(tmp_path, 30.0, "--restart", "2@5")
    log = (tmp_path / "run" / "logs" / "agent_2.log").read_text()
    assert log.count("agent 2: neighbours [1, 3] of 4, mode live") == 2, log[-3000:]     # two processes, in turn
    # A process's count starts at its first input: seconds of stamps not counted are the time
    # before it started. The recorder can match the new writer seconds late on a loaded machine
    # (then the count need not fall between two recorded estimates), so the new process is the
    # one whose count leaves out about the kill's 5 s (less how far the player's pacing lags).
    rows = run.estimates[2]
    uncounted = [(e.stamp_ns - run.t0) * 1e-9 - e.sample * 0.01 for e in rows]
    restarts = [k for k in range(1, len(rows)) if uncounted[k] - uncounted[k - 1] > 3.0]
    assert len(restarts) == 1 and all(u < 2.0 for u in uncounted[:restarts[0]]) \
        and all(u > 4.5 for u in uncounted[restarts[0]:]), \
        ("agent 2 is one new process after the restart", [(round(u, 2), e.sample) for u, e in zip(uncounted, rows)
                                                          if abs(u - uncounted[0]) > 0.5][:20], log[-2000:])
    late = run.after(2, 20.0)
    assert len(late) > 150 and run.omega_rms(late) < 0.02       # of 10 s at 50 estimates a second
    for a in (1, 3, 4):
        assert run.estimates[a][-1].rejected_messages == 0, a
    for a, degree in ((3, 2), (4, 1)):
        rows = run.after(a, 3.0)
        assert [e.sample for e in rows] == sorted(e.sample for e in rows), a          # never restarted
        assert run.omega_published_rms(rows) < 0.02 and math.isfinite(rows[-1].omega), a
        # No rate only while no neighbour is heard from, or within a second of a starved process:
        # after its own inputs were missed (a neighbour's newer data finds no own sample of its
        # stamp to pair with, and the edges age past the timeout), or before the neighbour's
        # messages came late or with a gap (its newest pair was too old to take, before the
        # neighbour counts as silent; they are counted when they arrive).
        def rose_at(count):
            return [e.stamp_ns for prev, e in zip(rows, rows[1:]) if getattr(e, count) > getattr(prev, count)]
        missed_at = rose_at("missed_samples")
        late_at = rose_at("late_messages") + rose_at("lost_messages")
        def starved(e):
            return (any(0 <= e.stamp_ns - t <= 1_000_000_000 for t in missed_at)
                    or any(0 <= t - e.stamp_ns <= 1_000_000_000 for t in late_at))
        unexplained = [(round((e.stamp_ns - run.t0) * 1e-9, 2), e.sample, e.stale_neighbors, e.missed_samples,
                        e.late_messages, e.lost_messages)
                       for e in rows if math.isnan(e.omega) and not (e.stale_neighbors == degree or starved(e))]
        # (t s, sample, stale, missed, late, lost) of each: what the next failure shows
        assert not unexplained, (a, len(unexplained), unexplained[:12])
    assert run.omega_rms(run.after(1, 15.0)) < 0.02


def test_a_robot_outside_the_graph_file_joins_a_live_run(tmp_path):
    """`play --join 4@4`: agents 1-3 run as a team of three (rospo_ideal's path without its
    end, num_agents 3); agent 4 starts 4 s in, a process listing its neighbour 3 and
    num_agents 4. Agent 3 hears its announcement on /rospo/join and subscribes to it, takes it
    as a neighbour from its first message, and every robot counts four from then on
    (team_size, flooded within half a second of samples), without any of them restarting.
    Agent 4 finds its edge and the rate."""
    run = FaultRun(tmp_path, 20.0, "--join", "4@4")
    first = min(e.stamp_ns for e in run.estimates[4])
    assert (first - run.t0) * 1e-9 > 4.0, "agent 4 starts 4 s in"
    # When agent 3 first hears agent 4 is up to DDS discovery of the subscription it makes on
    # the announcement (tens of ms here, over a second on a loaded machine): the test judges
    # what follows from that moment, the flood over the path 3-2-1, in samples.
    # Not before agent 4's process was started; its first recorded estimate can come later than
    # its first message (the recorder matches its writer up to a second late, as below).
    heard = min(e.stamp_ns for e in run.estimates[3] if e.team_size == 4)
    assert heard >= run.t0 + 4_000_000_000
    for a in (1, 2, 3):
        rows = run.estimates[a]
        assert [e.sample for e in rows] == sorted(e.sample for e in rows), a          # never restarted
        # (its first estimates can come before the recorder has matched its writer: 4 s is
        # when its process was started, not when it first stepped)
        assert {e.team_size for e in rows if e.stamp_ns < run.t0 + 4_000_000_000} == {3}, a
        sizes = [e.team_size for e in sorted(rows, key=lambda e: e.stamp_ns)]
        assert sizes == sorted(sizes), a                                              # never counts fewer again
        assert {e.team_size for e in rows if e.stamp_ns > heard + 500_000_000} == {4}, a
        assert rows[-1].rejected_messages == 0, a
    assert {e.team_size for e in run.estimates[4]} == {4}
    late = run.after(4, 12.0)
    assert len(late) > 300 and run.omega_published_rms(late) < 0.02 and math.isfinite(late[-1].omega)
    log = (tmp_path / "run" / "logs" / "agent_3.log").read_text()
    assert "agent 4 joins as a neighbour" in log and "the team counts 4 robots now" in log


@pytest.mark.parametrize("scenario", ["rospo_ideal", "rospo_noisy"])
def test_bridge_forces_equal_the_simulators_within_its_noise(scenario):
    exp = experiment(scenario, 10.0)
    bag, platform, graph = files(exp)
    data = read_experiment(bag, load_platform(platform), load_graph(graph))
    truth = np.load(exp / "truth.npz")
    forces = np.array([[s[a].force for a in (1, 2, 3, 4)] for s in data.samples])
    err = np.linalg.norm(forces - truth["f_i"], axis=2) / np.linalg.norm(truth["f_i"], axis=2)
    if scenario == "rospo_ideal":
        assert err.max() < 1e-9
    else:
        # rotor speed 1 % (2 % in thrust), servo 0.01 rad, yaw 0.002 rad: about 2.3 % RMS
        assert 0.01 < np.sqrt(np.mean(err ** 2)) < 0.035


def test_record_all_topics_and_plots(tmp_path):
    from rospo_estimator.io import bags
    exp = experiment("rospo_ideal", 3.0)
    bag, platform, graph = files(exp)
    run = rospo("play", bag, "--platform", platform, "--graph", graph, "--out", tmp_path / "run", "--lockstep",
                "--record-all")
    assert run.returncode == 0, run.stderr[-3000:]
    topics = bags.bag_topics(tmp_path / "run" / "all_topics")
    for a in (1, 2, 3, 4):
        for name in ("force", "contact_twist", "exchange"):
            assert f"/agent_{a}/{name}" in topics
    counts = {}
    for topic, _, _ in bags.read_messages(tmp_path / "run" / "all_topics"):
        counts[topic] = counts.get(topic, 0) + 1
    assert counts["/agent_3/exchange"] == 301 and counts["/rospo/joint_states"] == 301
    # The split pair is published while something (here the recorder) subscribes to it.
    assert counts["/agent_3/force"] == counts["/agent_3/contact_twist"] == counts["/agent_3/input"] == 301
    assert {p.name for p in (tmp_path / "run").glob("*.png")} == {
        "mass.png", "inertia.png", "z_c.png", "z_i.png", "omega.png", "v_c.png"}


def test_lockstep_that_cannot_progress_fails_in_one_line(tmp_path):
    """An agent that never comes (declared external, started nowhere) stops start-up; the
    graph cannot run without it."""
    exp = experiment("rospo_ideal", 2.0)
    bag, platform, graph = files(exp)
    run = rospo("play", bag, "--platform", platform, "--graph", graph, "--out", tmp_path / "run", "--lockstep",
                "--external-agents", "4", "--startup-timeout", "5")
    assert run.returncode != 0
    lines = run.stderr.strip().splitlines()
    assert lines[-1].startswith("rospo: graph did not come up in 5 s") and "/agent_4/" in lines[-1], run.stderr


def test_lockstep_survives_a_stalled_player_to_the_last_bit(tmp_path):
    """The player (this CLI process) is stopped for 3 s mid-run, as a loaded machine can: the
    agents, hearing no input for over a second, take up /contact_twist and /force again, whose
    transient-local history then replays. Nothing of it is stepped twice (none rejected, every
    robot numbers its messages alike), and the run goes on to equal the in-process network
    bit for bit."""
    import os
    import signal
    import subprocess
    import sys
    import time
    exp = experiment("rospo_ideal", 40.0)
    bag, platform, graph = files(exp)
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "rospo_estimator.cli", "play", str(bag), "--platform",
                             str(platform), "--graph", str(graph), "--out", str(out), "--lockstep", "--no-plots",
                             "--record-all"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        log = out / "logs" / "agent_1.log"
        end = time.monotonic() + 120
        while not (log.exists() and "inputs from /agent_1/input" in log.read_text()):
            assert proc.poll() is None and time.monotonic() < end, "the run never started"
            time.sleep(0.1)
        time.sleep(1.0)
        os.kill(proc.pid, signal.SIGSTOP)
        time.sleep(3.0)
        os.kill(proc.pid, signal.SIGCONT)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    # Should it stall, the agents' own logs say what each waited for (one line a second).
    logs = "".join(f"\n--- {p.name}\n" + "".join(p.read_text().splitlines(keepends=True)[-8:])
                   for p in sorted((out / "logs").glob("*.log")))
    assert proc.returncode == 0, stderr[-3000:] + stdout[-2000:] + logs
    assert "no input sample for" in log.read_text(), "the stall did not happen"
    played = read_estimates(out / "estimates")
    reference = offline_estimates(exp)
    for agent, rows in reference.items():
        assert len(played[agent]) == len(rows) == 4001
        assert played[agent][-1].rejected_samples == 0, agent
        for ours, theirs in zip(played[agent], rows):
            assert repr(dataclasses.astuple(ours)) == repr(dataclasses.astuple(theirs))


LATE_READER = r'''
import sys, time, rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node("late_reader")
stamps = set()
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
node.create_subscription(JointState, "/rospo/joint_states",
                         lambda m: stamps.add(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec), qos)
print("SUBSCRIBED", flush=True)
last, seen = time.monotonic(), 0
while time.monotonic() - last < 4.0:
    rclpy.spin_once(node, timeout_sec=0.1)
    if len(stamps) != seen:
        seen, last = len(stamps), time.monotonic()
print("GOT", len(stamps), min(stamps) if stamps else -1, flush=True)
'''


def test_a_reader_that_comes_late_gets_the_whole_bag_topic_in_lockstep(tmp_path):
    """`ros2 topic echo` (or a `source:=topics` bridge) started a few seconds into a lockstep
    play: the player publishes every bag topic, transient-local, from the first sample, so the
    late reader gets the history and then the rest, every sample once. (Published only while
    the player saw a subscriber, such a reader got neither the history nor the first 0.2 s.)"""
    import subprocess
    import sys
    import time
    from processes import python, wait_for
    from rospo_estimator.io import bags
    exp = experiment("rospo_ideal", 40.0)        # 4001 samples: the play outlasts the reader's start
    bag, platform, graph = files(exp)
    stamps = sorted(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                    for _, _, m in bags.read_messages(bag, [bags.JOINT_STATES]))
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "rospo_estimator.cli", "play", str(bag), "--platform",
                             str(platform), "--graph", str(graph), "--out", str(out), "--lockstep", "--no-plots"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    reader = None
    try:
        log = out / "logs" / "agent_1.log"
        wait_for(lambda: proc.poll() is not None or (log.exists() and "inputs from /agent_1/input" in log.read_text()),
                 120, "the run to start")
        assert proc.poll() is None, proc.communicate()[1][-3000:]
        time.sleep(0.5)                     # samples are flowing: whatever reads from now on is late
        reader = python(LATE_READER, "late-reader")
        wait_for(lambda: "SUBSCRIBED" in reader.output() or not reader.alive(), 120, "the late reader to subscribe")
        playing = proc.poll() is None
        wait_for(lambda: "GOT" in reader.output() or not reader.alive(), 300, "the late reader to finish")
        _, stderr = proc.communicate(timeout=300)
    finally:
        for p in (proc,):
            if p.poll() is None:
                p.kill()
        if reader is not None:
            reader.stop()
    assert proc.returncode == 0, stderr[-3000:]
    assert playing, "the play had ended before the reader subscribed: the test needs a longer bag"
    got = [line.split() for line in reader.output().splitlines() if line.startswith("GOT")]
    assert got, reader.output()[-2000:]
    count, first = int(got[0][1]), int(got[0][2])
    assert (count, first) == (len(stamps), stamps[0]), (count, first, len(stamps))


BRIDGE_TWIN = r'''
import time, rclpy
from geometry_msgs.msg import WrenchStamped
rclpy.init()
node = rclpy.create_node("bridge_twin")
pub = node.create_publisher(WrenchStamped, "/agent_1/force", 10)
print("UP", flush=True)
while True:
    rclpy.spin_once(node, timeout_sec=0.1)
'''


def test_play_refuses_to_start_a_second_bridge(tmp_path):
    """Beside a running rospo.launch.py, play would start a second bridge and feed every agent
    twice; it says so in one line instead, and --use-running-bridge plays into the running one."""
    from processes import python, wait_for
    exp = experiment("rospo_ideal", 2.0)
    bag, platform, graph = files(exp)
    twin = python(BRIDGE_TWIN, "bridge-twin")
    try:
        wait_for(lambda: "UP" in twin.output(), 30, "the twin bridge")
        run = rospo("play", bag, "--platform", platform, "--graph", graph, "--out", tmp_path / "run", "--lockstep",
                    "--bridge-check", "5")
    finally:
        twin.stop()
    assert run.returncode != 0
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "a bridge is running already" in lines[0] and "--use-running-bridge" in lines[0], run.stderr
    assert not (tmp_path / "run" / "logs").exists()
    alone = rospo("play", bag, "--platform", platform, "--graph", graph, "--out", tmp_path / "run2", "--lockstep",
                  "--use-running-bridge", "--bridge-check", "1")
    assert alone.returncode != 0 and "no node publishes /agent_<i>/force" in alone.stderr, alone.stderr


def test_play_into_a_running_replay_bridge_batches_and_equals_the_in_process_network(tmp_path):
    """rospo.launch.py's nodes with source:=replay (launch_plan.rospo_nodes, lockstep), and
    `play --use-running-bridge --external-agents 1,2,3,4`, as the README says: the player finds
    the bridge taking /rospo/replay, sends the bag batched, and the estimates equal the
    in-process network's to the last bit."""
    from rospo_bringup.launch_plan import rospo_nodes
    from rospo_bringup.launcher import Launched
    exp = experiment("rospo_ideal", 3.0)
    bag, platform, graph = files(exp)
    specs = rospo_nodes(str(graph), str(platform), mode="lockstep", sample_time="0.01", source="replay")
    assert specs[0].parameters["source"] == "replay"
    nodes = Launched(specs, tmp_path / "launched")
    try:
        run = rospo("play", bag, "--platform", platform, "--graph", graph, "--out", tmp_path / "run", "--lockstep",
                    "--use-running-bridge", "--external-agents", "1,2,3,4", "--bridge-check", "30", "--no-plots")
    finally:
        nodes.stop()
    assert run.returncode == 0, run.stderr[-3000:]
    bridge_log = (tmp_path / "launched" / "bridge.log").read_text()
    assert re.search(r"301 samples published from 30\d batches on /rospo/replay", bridge_log), bridge_log[-2000:]
    played = read_estimates(tmp_path / "run" / "estimates")
    for agent, rows in offline_estimates(exp).items():
        assert len(played[agent]) == len(rows) == 301
        for ours, theirs in zip(played[agent], rows):
            assert repr(dataclasses.astuple(ours)) == repr(dataclasses.astuple(theirs))

def test_behind_warning_names_the_agents_that_fell_behind():
    from rospo_estimator.cli.ros import behind_warning
    from rospo_estimator.core.messages import Estimate
    nan2 = (math.nan, math.nan)

    def last(missed, lost):
        return Estimate(agent_id=1, sample=0, stamp_ns=1, mass=math.nan, inertia=math.nan, z_i=nan2, z_c=nan2,
                        omega=math.nan, v_c=nan2, stages_ready=0, rejected_samples=0, rejected_messages=0,
                        missed_samples=missed, lost_messages=lost)

    live = {"per_agent": {"1": {"fraction_processed": 1.0}, "2": {"fraction_processed": 0.855}}}
    assert behind_warning(live, {1: last(0, 0), 2: last(0, 0)}).startswith(
        "rospo: warning: fell behind: agent 2 85.5 % (0 inputs missed, 0 messages lost)")
    assert "agent 1 100.0 % (3 inputs missed" in behind_warning(live, {1: last(3, 0), 2: last(0, 0)})
    live["per_agent"]["2"]["fraction_processed"] = 0.995
    assert behind_warning(live, {1: last(0, 0), 2: last(0, 0)}) is None
    assert behind_warning(live, {1: last(0, 2), 2: last(0, 0)}).startswith(
        "rospo: note: lost on the way: agent 1 100.0 % (0 inputs missed, 2 messages lost)")
    # an agent the run killed on purpose is said so, and alone makes no warning
    live["per_agent"]["2"]["fraction_processed"] = 0.5
    assert behind_warning(live, {1: last(0, 0), 2: last(0, 0)}, {2: "killed at 30 s"}).startswith(
        "rospo: note: lost on the way: agent 2 50.0 % (0 inputs missed, 0 messages lost; killed at 30 s)")
    live["per_agent"]["1"]["fraction_processed"] = 0.9
    assert behind_warning(live, {1: last(0, 0), 2: last(0, 0)}, {2: "killed at 30 s"}).startswith(
        "rospo: warning: fell behind: agent 1 90.0 %")


def test_the_link_delays_in_order_and_drops_its_share():
    from rospo_estimator.nodes.link import DelayLine
    line = DelayLine(delay=0.02, jitter=0.01, loss=0.1, seed=1)
    for k in range(2000):
        line.push(k % 2, k.to_bytes(4, "little"), now=k * 0.001)
    assert line.due(0.0199) == []                                   # nothing before the delay
    out = line.due(10.0)
    assert 0.08 < line.dropped / 2000 < 0.12 and len(out) + line.dropped == 2000
    for source in (0, 1):                                           # never an older one after a newer
        got = [int.from_bytes(raw, "little") for s, raw in out if s == source]
        assert got == sorted(got)


def test_estimates_through_a_lossy_slow_link_stay_right_or_say_they_cannot(tmp_path):
    """Live, the robots' exchange through the link node: 20 ms late (2 samples at 100 Hz) plus
    up to 10 ms, 10 % lost. Nothing published as converged is off by more than the lab targets;
    the counts say what was lost."""
    from rospo_estimator.core.messages import CONVERGED_INERTIA, CONVERGED_MASS
    run = FaultRun(tmp_path, 45.0, "--link-delay", "20", "--link-jitter", "10", "--link-loss", "0.1")
    for a, rows in run.estimates.items():
        last = rows[-1]
        assert 0.07 < last.lost_messages / (last.sample * len(graph_neighbors(a))) < 0.13, (a, last.lost_messages)
        assert last.late_messages > 0.5 * last.sample
        for e in rows:
            if e.converged & CONVERGED_INERTIA:
                assert abs(e.inertia / 0.6156 - 1) < 0.05, (a, e.inertia)
            if e.converged & CONVERGED_MASS:
                assert abs(e.mass / 5.35 - 1) < 0.05, (a, e.mass)
        assert run.omega_rms(run.after(a, 20.0)) < 0.02, a
    log = (tmp_path / "run" / "logs" / "link.log").read_text()
    assert "dropped" in log, log[-500:]


def graph_neighbors(a):
    return {1: (2,), 2: (1, 3), 3: (2, 4), 4: (3,)}[a]
