"""Benchmark of the ROS graph: lockstep throughput of rospo beside bare rclpy relays carrying the
same messages in the same run, and live-mode figures at the bag's real rate. Prints figures only."""
import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def rospo(*args):
    cmd = [sys.executable, "-m", "rospo_estimator.cli", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)


def relay_throughput(bag, graph, platform) -> dict:
    from rospo_estimator.io import bags
    from rospo_estimator.nodes import player as player_mod
    procs = [subprocess.Popen([sys.executable, str(Path(__file__).parent / "relay_bench.py"), "bridge", str(len(graph.agents))],
                              start_new_session=True)]
    for a in graph.agents:
        procs.append(subprocess.Popen([sys.executable, str(Path(__file__).parent / "relay_bench.py"), "agent", str(a),
                                       ",".join(map(str, graph.neighbors(a)))], start_new_session=True))
    player_mod.init()
    try:
        node = player_mod.Player(bag, graph.agents, bags.turret_twist(platform.turrets[0]), "lockstep")
        expected = {bags.turret_twist(t): 1 for t in platform.turrets}
        for a in graph.agents:
            expected[f"/agent_{a}/force"] = 1
            expected[f"/agent_{a}/exchange"] = graph.degree(a)
        node.wait_for_graph(expected, 60.0)
        stats = node.play(progress=False)
        node.close()
        node.destroy_node()
    finally:
        player_mod.shutdown()
        for p in procs:
            os.killpg(p.pid, signal.SIGINT)
        for p in procs:
            p.wait(timeout=10)
    return {"samples": stats.samples_sent, "wall_s": stats.wall_s, "samples_per_s": stats.samples_sent / stats.wall_s}


def main() -> None:
    from rospo_estimator.io.files import load_graph, load_platform
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--experiment", default=str(ROOT / "bags" / "rospo_noisy"))
    parser.add_argument("--live-seconds", type=float, default=30.0, help="length of the live-mode run")
    args = parser.parse_args()
    exp = Path(args.experiment)
    bag, platform_file, graph_file = exp / "bag", exp / "platform.yaml", exp / "graph.yaml"
    graph, platform = load_graph(graph_file), load_platform(platform_file)
    work = Path(tempfile.mkdtemp(prefix="rospo-bench-"))

    run = rospo("play", bag, "--platform", platform_file, "--graph", graph_file, "--out", work / "lockstep",
                "--lockstep", "--no-plots")
    if run.returncode:
        sys.exit(run.stderr)
    lock = json.loads((work / "lockstep" / "metrics.json").read_text())
    relay = relay_throughput(bag, graph, platform)
    print(f"Lockstep, {lock['samples_sent']} samples x {len(graph.agents)} agents "
          f"({len(graph.agents) * 2 + 6 + 2 * len(graph.edges) + len(graph.agents)} deliveries per sample)")
    print(f"  rospo (bridge + agents):   {lock['samples_per_s']:8.1f} samples/s   ({lock['wall_time_s']:.1f} s)")
    print(f"  bare rclpy relays:         {relay['samples_per_s']:8.1f} samples/s   ({relay['wall_s']:.1f} s)")
    print(f"  rospo / relays:            {lock['samples_per_s'] / relay['samples_per_s']:8.2f}")
    print("  CPU per process (fraction of one core): " +
          ", ".join(f"{k} {v:.2f}" for k, v in sorted(lock["cpu_fraction_per_process"].items())))

    run = rospo("simulate", "--scenario", "rospo_noisy", "--duration", args.live_seconds, "--out", work / "live_exp")
    if run.returncode:
        sys.exit(run.stderr)
    le = work / "live_exp"
    run = rospo("play", le / "bag", "--platform", le / "platform.yaml", "--graph", le / "graph.yaml",
                "--out", work / "live", "--no-plots")
    if run.returncode:
        sys.exit(run.stderr)
    live = json.loads((work / "live" / "metrics.json").read_text())
    print(f"Live at the bag's real rate (100 Hz), {args.live_seconds:g} s")
    for a, f in live["live"]["per_agent"].items():
        print(f"  agent {a}: processed {100 * f['fraction_processed']:5.1f} % of samples, latency median "
              f"{f['latency_median_ms']:5.2f} ms, p99 {f['latency_p99_ms']:6.2f} ms")
    print("  CPU per process (fraction of one core): " +
          ", ".join(f"{k} {v:.2f}" for k, v in sorted(live["cpu_fraction_per_process"].items())))
    print(f"(runs kept in {work})")


if __name__ == "__main__":
    main()
