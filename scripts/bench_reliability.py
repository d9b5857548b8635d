"""The reliability table of live operation, case by case through the real ROS graph
(`scripts/rospo play`): fraction of samples processed, latency, CPU per process, the final and
last-third errors, and what was published while it lasted (the share of samples with a value,
the largest error of any published value, how many were off by more than the lab targets).

Cases: 6 robots at 200 Hz and 4 at 500 Hz live, each beside lockstep on the same bag; on the
bundled platform at 100 Hz: clean, 100 ms of delay (the link node, 10 ms jitter; with the
spanning tree's totals, the default, and with the consensus'), 10 % of the
exchange lost, a robot killed, a robot restarted, two busy loops beside the graph. With --long,
a one-hour bag run offline (peak memory, wall time). Figures only, no asserts."""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
QUANTITIES = ("mass", "inertia", "z_c")


def experiment(kind: str, duration: float, where: Path) -> Path:
    from rospo_estimator.io.experiment import write_experiment
    from rospo_estimator.sim.platform import PlatformSimulator
    from rospo_estimator.sim.scenario import ROSPO_NOISY, ring_scenario
    scenarios = {"6@200": lambda: ring_scenario(6, duration=duration).with_(rate_hz=200.0),
                 "4@500": lambda: ROSPO_NOISY.with_(rate_hz=500.0, duration=duration),
                 "4@100": lambda: ROSPO_NOISY.with_(duration=duration)}
    out = where / f"{kind.replace('@', '_at_')}_{duration:g}s"
    if not out.exists():
        write_experiment(PlatformSimulator(scenarios[kind]()).run(), out)
    return out


def _nan_for_null(x):
    """metrics.json writes NaN as null."""
    if isinstance(x, dict):
        return {k: _nan_for_null(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_nan_for_null(v) for v in x]
    return float("nan") if x is None else x


def play(exp: Path, out: Path, domain: int, *options: str, busy: int = 0) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    loops = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(busy)]
    try:
        cmd = [sys.executable, "-m", "rospo_estimator.cli", "play", str(exp / "bag"), "--platform",
               str(exp / "platform.yaml"), "--graph", str(exp / "graph.yaml"), "--out", str(out),
               "--no-plots", *options]
        run = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
    finally:
        for p in loops:
            p.kill()
            p.wait()
    if run.returncode != 0:
        return {"error": (run.stderr.strip().splitlines() or ["exit code %d" % run.returncode])[-1]}
    metrics = _nan_for_null(json.loads((out / "metrics.json").read_text()))
    metrics["warning"] = next((line for line in run.stderr.splitlines() if "fell behind" in line), "")
    return metrics


# The child's own peak: RUSAGE_CHILDREN of this process would also hold every play before it.
PEAK_RSS = r"""
import resource, subprocess, sys
run = subprocess.run(sys.argv[1:], capture_output=True, text=True)
sys.stderr.write(run.stderr)
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
sys.exit(run.returncode)
"""


def offline_hour(where: Path) -> dict:
    """One hour of the bundled platform at 100 Hz through `offline`: wall time, peak RSS."""
    exp = experiment("4@100", 3600.0, where)
    out = where / "hour_run"
    started = time.perf_counter()
    cmd = [sys.executable, "-m", "rospo_estimator.cli", "offline", str(exp / "bag"), "--platform",
           str(exp / "platform.yaml"), "--graph", str(exp / "graph.yaml"), "--out", str(out), "--no-plots"]
    run = subprocess.run([sys.executable, "-c", PEAK_RSS, *cmd], capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - started
    if run.returncode != 0:
        return {"error": (run.stderr.strip().splitlines() or ["exit code %d" % run.returncode])[-1]}
    metrics = _nan_for_null(json.loads((out / "metrics.json").read_text()))
    return {"wall_s": wall, "peak_mb": int(run.stdout.split()[-1]) / 1024, "metrics": metrics}


def play_hour(where: Path, domain: int) -> dict:
    """The same hour through `play --lockstep` (bridge, agents, player): wall time, start-up (to
    the first sample out), every process's peak memory."""
    exp = experiment("4@100", 3600.0, where)
    started = time.perf_counter()
    metrics = play(exp, where / "hour_play", domain, "--lockstep")
    if "error" not in metrics:
        metrics["wall_total_s"] = time.perf_counter() - started
    return metrics


def _err(q: str, x) -> str:
    if x is None or x != x:
        return "NaN"
    return f"{100 * x:.2f} %" if q != "z_c" else f"{1000 * x:.1f} mm"


def row(name: str, m: dict) -> str:
    if "error" in m:
        return f"| {name} | failed: {m['error']} |"
    agents = m["agents"]
    live = m.get("live") or {}
    per = live.get("per_agent", {})
    processed = [v["fraction_processed"] for v in per.values()] if per else [1.0]
    cpu = m.get("cpu_fraction_per_process", {})
    agent_cpu = [v for k, v in cpu.items() if k.startswith("agent")]
    cells = [name, f"{100 * min(processed):.1f}-{100 * max(processed):.1f} %" if per else "lockstep",
             f"{live['latency_median_ms']:.1f} / {live['latency_p99_ms']:.0f} ms" if per else "—",
             (f"bridge {cpu.get('bridge', 0):.2f}, agents {min(agent_cpu):.2f}-{max(agent_cpu):.2f}, "
              f"player {cpu.get('player', 0):.2f}") if agent_cpu else "—"]
    for q in QUANTITIES:          # worst agent among those with a value; (k/n) when not all have one
        finals = [x for x in (agents[a][q]["final_error"] for a in agents) if x == x]
        tails = [x for x in (agents[a][q]["rms_error_last_third"] for a in agents) if x == x]
        cell = f"{_err(q, max(finals, default=float('nan')))} / {_err(q, max(tails, default=float('nan')))}"
        if finals and len(finals) < len(agents):
            cell += f" ({len(finals)}/{len(agents)})"
        cells.append(cell)
    published = m.get("published", {})
    shares = [published[a][q]["fraction"] for a in published for q in QUANTITIES]
    worst = {q: max((published[a][q]["worst_error"] for a in published if published[a][q]["worst_error"] == published[a][q]["worst_error"]),
                    default=float("nan")) for q in QUANTITIES}
    beyond = sum(published[a][q]["beyond_lab_target"] for a in published for q in QUANTITIES)
    cells.append(f"{100 * min(shares):.0f}-{100 * max(shares):.0f} %" if shares else "—")
    cells.append(", ".join(_err(q, worst[q]) for q in QUANTITIES))
    cells.append(str(beyond))
    return "| " + " | ".join(cells) + " |"


HEADER = ("| case | processed per agent | latency p50 / p99 | CPU (fraction of a core) | m final / last third "
          "| J final / last third | z_C final / last third | m, J, z_C published (share of samples) "
          "| worst published m, J, z_C | published beyond lab targets |\n|" + "---|" * 10)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of each experiment")
    parser.add_argument("--cases", default="all",
                        help="all, or ';'-separated case names (as the table prints them) or kinds (6@200, 4@500, 4@100)")
    parser.add_argument("--long", action="store_true",
                        help="also the one-hour bag offline (about 5 min) and played in lockstep (about 30 min)")
    parser.add_argument("--keep", type=Path, help="keep experiments and runs here")
    args = parser.parse_args()
    where = args.keep or Path(tempfile.mkdtemp(prefix="rospo_reliability_"))
    where.mkdir(parents=True, exist_ok=True)
    half = f"{args.duration / 2:g}"
    cases = [
        ("6 robots, 200 Hz, lockstep", "6@200", ("--lockstep",), 0),
        ("6 robots, 200 Hz, live", "6@200", (), 0),
        ("4 robots, 500 Hz, lockstep", "4@500", ("--lockstep",), 0),
        ("4 robots, 500 Hz, live", "4@500", (), 0),
        ("4 robots, 100 Hz, live, clean", "4@100", (), 0),
        ("+ 100 ms delay (10 ms jitter)", "4@100", ("--link-delay", "100", "--link-jitter", "10"), 0),
        ("+ 100 ms delay, totals consensus", "4@100",
         ("--link-delay", "100", "--link-jitter", "10", "--param", "totals=consensus"), 0),
        ("+ 10 % of messages lost", "4@100", ("--link-loss", "0.1"), 0),
        (f"+ robot 2 killed at {half} s", "4@100", ("--kill", f"2@{half}"), 0),
        (f"+ robot 2 restarted at {half} s", "4@100", ("--restart", f"2@{half}"), 0),
        ("+ two busy loops", "4@100", (), 2),
    ]
    wanted = None if args.cases == "all" else {c.strip() for c in args.cases.split(";")}
    print(f"{args.duration:g} s experiments in {where}; errors: worst agent; lab targets 5 %, 5 %, 2 cm", flush=True)
    print(HEADER, flush=True)
    domain = 40 + os.getpid() % 40
    for i, (name, kind, options, busy) in enumerate(cases):
        if wanted is not None and name not in wanted and kind not in wanted:
            continue
        exp = experiment(kind, args.duration, where)
        metrics = play(exp, where / f"run_{i}", domain + i, *options, busy=busy)
        print(row(name, metrics), flush=True)
        if metrics.get("warning"):
            print(f"|   {metrics['warning'][:200]} |", flush=True)
    if args.long:
        hour = offline_hour(where)
        if "error" in hour:
            print(f"one hour offline: failed: {hour['error']}")
        else:
            print(f"\none hour at 100 Hz, offline: {hour['wall_s']:.0f} s wall, peak memory {hour['peak_mb']:.0f} MB")
            print(HEADER.splitlines()[0] + "\n" + HEADER.splitlines()[1])
            print(row("one hour, offline", hour["metrics"]))
        played = play_hour(where, domain + len(cases))
        if "error" in played:
            print(f"one hour played in lockstep: failed: {played['error']}")
        else:
            peak = played.get("peak_rss_mb_per_process", {})
            print(f"\none hour at 100 Hz, played in lockstep: {played['wall_total_s']:.0f} s wall, start-up "
                  f"{played.get('startup_s', float('nan')):.1f} s, peak memory "
                  + ", ".join(f"{name} {mb:.0f} MB" for name, mb in sorted(peak.items())))
            print(row("one hour, play --lockstep", played))


if __name__ == "__main__":
    main()
