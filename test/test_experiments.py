"""Experiment bags as the interfaces allow them: sqlite3, other rates, late and missing
messages, joints in any order, no truth (the thesis' motion-capture references)."""
import json
import random
import shutil

import numpy as np
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.writer import StoragePlugin

from experiments import experiment, rospo
from rospo_estimator.io import bags
from rospo_estimator.io.experiment import read_experiment
from rospo_estimator.io.files import load_graph, load_platform


def rewrite(src, dst, storage=StoragePlugin.MCAP, keep=None, delay_ns=None, transform=None):
    """Copy a bag, dropping, delaying (bag time only) or changing messages."""
    store = bags.typestore()
    types = bags.bag_topics(src)
    rows = []
    for topic, t, msg in bags.read_messages(src):
        if keep and not keep(topic, msg):
            continue
        if transform:
            msg = transform(topic, msg)
        rows.append((t + (delay_ns(topic) if delay_ns else 0), topic, msg))
    rows.sort(key=lambda r: r[0])
    with Writer(dst, version=9, storage_plugin=storage) as w:
        conns = {t: w.add_connection(t, m, typestore=store) for t, m in types.items()}
        for t, topic, msg in rows:
            w.write(conns[topic], t, bytes(store.serialize_cdr(msg, types[topic])))


def forces(exp, bag):
    data = read_experiment(bag, load_platform(exp / "platform.yaml"), load_graph(exp / "graph.yaml"))
    return data, np.array([[s[a].force for a in (1, 2, 3, 4)] for s in data.samples])


def test_sqlite3_bags_are_read_like_mcap(tmp_path):
    exp = experiment("rospo_noisy", 4.0)
    rewrite(exp / "bag", tmp_path / "sqlite", storage=StoragePlugin.SQLITE3)
    assert list((tmp_path / "sqlite").glob("*.db3"))
    _, a = forces(exp, exp / "bag")
    _, b = forces(exp, tmp_path / "sqlite")
    assert np.array_equal(a, b)


def test_other_rates_late_topics_shuffled_and_extra_joints(tmp_path):
    exp = experiment("rospo_ideal", 6.0)
    rng = random.Random(3)

    def keep(topic, msg):   # joint states at 50 Hz, one platform pose in 20 lost
        ns = bags.stamp_ns(msg.header)
        if topic == bags.JOINT_STATES:
            return (ns // 10_000_000) % 2 == 0
        if topic == bags.PLATFORM_POSE:
            return rng.random() > 0.05
        return True

    def shuffle(topic, msg):
        if topic != bags.JOINT_STATES:
            return msg
        order = list(range(len(msg.name)))
        rng.shuffle(order)
        JointState = bags.typestore().types[bags.JOINT_STATE]
        return JointState(header=msg.header, name=[msg.name[i] for i in order] + ["wheel_1"],
                          position=np.array([msg.position[i] for i in order] + [3.0]),
                          velocity=np.array([msg.velocity[i] for i in order] + [9.0]), effort=np.zeros(0))

    # the platform pose is written 30 ms late in bag time: header stamps are the time base
    rewrite(exp / "bag", tmp_path / "odd", keep=keep, transform=shuffle,
            delay_ns=lambda t: 30_000_000 if t == bags.PLATFORM_POSE else 0)
    data, got = forces(exp, tmp_path / "odd")
    truth = np.load(exp / "truth.npz")
    assert np.array_equal(data.stamps_ns, truth["stamps_ns"])        # every turret-twist stamp kept
    err = np.linalg.norm(got - truth["f_i"], axis=2) / np.mean(np.linalg.norm(truth["f_i"], axis=2))
    # forces held from the newest joint state at or before each stamp (at most 10 ms old)
    assert np.median(err) < 0.02 and err.max() < 0.1


def test_evaluation_without_truth_uses_the_motion_capture_references(tmp_path):
    exp = experiment("rospo_ideal", 35.0)
    plain = tmp_path / "exp"
    shutil.copytree(exp, plain)
    (plain / "truth.npz").unlink()
    run = rospo("offline", plain / "bag", "--platform", plain / "platform.yaml", "--graph", plain / "graph.yaml",
                "--out", tmp_path / "run", "--no-plots")
    assert run.returncode == 0, run.stderr
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["reference_source"].startswith("motion-capture")
    for m in metrics["agents"].values():
        assert m["z_i"]["rms_error_last_third"] < 0.01       # ideal: mocap poses are exact
        assert m["omega"]["rms_error_last_third"] < 0.01
        assert m["v_c"]["rms_error_last_third"] < 0.02
        assert m["mass"]["final_error"] is None or m["mass"]["final_error"] < 0.05   # starts near 30 s
    assert metrics["reference"] == {"mass": 5.35, "inertia": 0.6156}                 # from the platform file


PEAK_RSS = r'''
import resource, subprocess, sys
subprocess.run(sys.argv[1:], check=True, capture_output=True)
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
'''


def test_offline_and_evaluate_memory_stays_flat_in_the_bags_length(tmp_path):
    """A bag four times longer takes hardly more memory: the bag streams through, estimates go
    to disk as they come, scores are summed sample by sample. (Before, the whole bag and every
    estimate were held: 96 MB for 90 s, 547 MB for 15 min.) evaluate of the run gives the same
    metrics as the run itself."""
    import subprocess
    import sys
    peaks = {}
    for seconds in (60.0, 240.0):
        exp = experiment("rospo_noisy", seconds)
        out = tmp_path / f"run{seconds:g}"
        command = [sys.executable, "-m", "rospo_estimator.cli", "offline", str(exp / "bag"),
                   "--platform", str(exp / "platform.yaml"), "--graph", str(exp / "graph.yaml"),
                   "--out", str(out), "--no-plots"]
        got = subprocess.run([sys.executable, "-c", PEAK_RSS, *command], capture_output=True, text=True,
                             timeout=600)
        assert got.returncode == 0, got.stderr[-2000:]
        peaks[seconds] = int(got.stdout.split()[-1]) / 1024          # MB
        metrics = json.loads((out / "metrics.json").read_text())
        assert metrics["samples"] == int(seconds * 100) + 1
    assert peaks[240.0] - peaks[60.0] < 12.0, peaks        # 18 000 more samples x 4 agents
    again = rospo("evaluate", exp / "bag", "--platform", exp / "platform.yaml", "--graph", exp / "graph.yaml",
                  out, "--out", tmp_path / "again", "--no-plots")
    assert again.returncode == 0, again.stderr
    first = json.loads((out / "metrics.json").read_text())
    second = json.loads((tmp_path / "again" / "metrics.json").read_text())
    assert first["agents"] == second["agents"] and first["spread"] == second["spread"]


def test_plays_own_peak_memory_is_not_its_parents():
    """A benchmark that has just simulated an hour starts play: play's peak is its own. Linux
    carries ru_maxrss across exec (the child of a 300 MB process reports 300 MB before it
    allocates anything); VmHWM starts again with the new program."""
    import subprocess
    import sys
    ballast = bytearray(300 * 1024 * 1024)
    ballast[::4096] = b"\1" * len(ballast[::4096])          # touch every page: resident
    got = subprocess.run([sys.executable, "-c",
                          "import resource; from rospo_bringup.launcher import resident_peak_mb; "
                          "print(resident_peak_mb(), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)"],
                         capture_output=True, text=True, timeout=120)
    del ballast
    assert got.returncode == 0, got.stderr[-2000:]
    own, inherited = map(float, got.stdout.split())
    assert own < 200.0, (own, inherited)
