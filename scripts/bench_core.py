"""Benchmark of the estimator core (no ROS): accuracy per robot on the bundled ROSPO scenarios
beside the centralized oracle, step time, and what one robot costs and sends per step as the team
grows at a fixed degree. Prints figures only. The randomized family: bench_family."""
import argparse
import gc
import math
import statistics
import time
import tracemalloc

import numpy as np

from rospo_estimator import core
from rospo_estimator.core.agent import AgentEstimator
from rospo_estimator.core.graph import Graph
from rospo_estimator.core.network import NetworkRunner
from rospo_estimator.core.params import EstimatorParams
from rospo_estimator.evaluation import agent_metrics, estimate_arrays, spread
from rospo_estimator.oracle import oracle_errors
from rospo_estimator.sim.inputs import agent_samples
from rospo_estimator.sim.platform import PlatformSimulator
from rospo_estimator.sim.reference import truth_reference
from rospo_estimator.sim.scenario import SCENARIOS, ring_scenario

def accuracy(scenario_name: str, traj) -> list[str]:
    sc = traj.scenario
    graph = Graph.build(range(1, sc.num_turrets + 1), sc.edges)
    net = NetworkRunner(graph, EstimatorParams(num_agents=sc.num_turrets, sample_time=1 / sc.rate_hz))
    results = net.run(agent_samples(traj))
    columns = {a: estimate_arrays([r[a] for r in results]) for a in graph.agents}
    ref = truth_reference(traj)
    oracle = oracle_errors(traj)
    rows = []
    for a in graph.agents:
        m = agent_metrics(columns[a], ref, a)

        def f(q, key, scale, width=7, digits=2):
            v = m[q][key]
            return f"{v * scale:{width}.{digits}f}" if v is not None and math.isfinite(v) else f"{'n/a':>{width}}"

        def conv(q):
            v = m[q]["converged_at_s"]
            return f"{v:5.1f}" if v is not None else "  -  "

        rows.append(f"{scenario_name:14s} {a:>3} {f('mass', 'final_error', 100)}% "
                    f"{f('inertia', 'final_error', 100)}% {f('z_c', 'final_error', 100)}cm "
                    f"{f('z_i', 'rms_error_last_third', 100)}cm {f('omega', 'rms_error_last_third', 1, 8, 4)} "
                    f"{f('v_c', 'rms_error_last_third', 100)}cm/s   {conv('mass')} {conv('inertia')} {conv('z_c')}")
    rows.append(f"{'':14s} oracle (centralized batch fit): mass {100 * oracle['mass']:.2f} %, J {100 * oracle['inertia']:.2f} %, "
                f"z_C {100 * oracle['z_c']:.2f} cm; spread of final values: mass {spread(columns, 'mass'):.4f} kg, "
                f"J {spread(columns, 'inertia'):.4f} kg m², z_C {100 * spread(columns, 'z_c'):.3f} cm")
    return rows


def step_costs(n: int, seconds: float) -> dict:
    """Time every robot's step separately, before its fits start and while they run (a solve
    every fit_solve_period makes the mean larger than the median); bytes of its exchange
    message; its memory."""
    from rospo_estimator.nodes.convert import exchange_bytes
    traj = PlatformSimulator(ring_scenario(n, duration=seconds)).run()
    sc = traj.scenario
    graph = Graph.build(range(1, n + 1), sc.edges)
    params = EstimatorParams(num_agents=n, sample_time=1 / sc.rate_hz)
    samples = agent_samples(traj)
    agents = {a: AgentEstimator(a, graph.neighbors(a), params) for a in graph.agents}
    outbox = {}
    times = []
    fitting = []
    clock = time.perf_counter_ns
    gc.disable()
    for k, sample in enumerate(samples):
        new = {}
        for a, agent in agents.items():
            inbox = {j: outbox[j] for j in agent.neighbors if j in outbox}
            started = agent.rotation is not None
            t0 = clock()
            message, _ = agent.step(sample[a], inbox)
            if k > 100:
                (fitting if started else times).append(clock() - t0)
            new[a] = message
        outbox = new
    gc.enable()
    per_agent_memory = state_memory(graph, params, samples[: len(samples) // 2])
    sent = len(exchange_bytes(outbox[1]))          # the CDR the agent publishes
    if not fitting:             # a long ring's centroid settles late: its fits had not started
        fitting = [math.nan]
    return {"n": n, "warmup_median_us": statistics.median(times) / 1e3,
            "median_us": statistics.median(fitting) / 1e3, "mean_us": statistics.fmean(fitting) / 1e3,
            "p90_us": float(np.percentile(fitting, 90)) / 1e3, "p99_us": float(np.percentile(fitting, 99)) / 1e3,
            "bytes_sent": sent, "bytes_received": 2 * sent, "memory_kib": per_agent_memory / 1024,
            "steps": len(fitting)}


def state_memory(graph: Graph, params: EstimatorParams, samples) -> float:
    """Bytes a robot holds, its last message included, once its windows are full: a second run
    under tracemalloc (which would distort the timing), its live total over n."""
    gc.collect()
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    net = NetworkRunner(graph, params)
    for sample in samples:
        net.step(sample)
    gc.collect()
    held = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    del net
    return held / len(graph.agents)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", default="4,16,64")
    parser.add_argument("--cost-seconds", type=float, default=60.0, help="simulated time of the cost runs")
    parser.add_argument("--skip-accuracy", action="store_true")
    args = parser.parse_args()
    if not args.skip_accuracy:
        print("Accuracy, 90 s runs, last third (final error for m, J, z_C; RMS for z_i, omega, v_C; "
              "converged = inside 5 %, 5 %, 2 cm to the end)")
        print(f"{'scenario':14s} {'ag':>3} {'m err':>8} {'J err':>8} {'z_C':>9} {'z_i':>9} "
              f"{'ω rms':>8} {'v_C rms':>11}   conv m, J, z_C [s]")
        for name in ("rospo_ideal", "rospo_noisy", "rospo_payload"):
            traj = PlatformSimulator(SCENARIOS[name]).run()
            for row in accuracy(name, traj):
                print(row)
        print()
    print(f"Cost of one robot per step at fixed degree 2 (ring), {args.cost_seconds:g} s simulated at 100 Hz; "
          "median, mean and tails while the fits run, and the median before they start")
    print("core: " + ("compiled by mypyc" if core.COMPILED else f"Python ({core.PYTHON_REASON})"))
    print(f"{'n':>4} {'median µs':>10} {'mean µs':>8} {'p90 µs':>8} {'p99 µs':>8} {'warm-up µs':>11} "
          f"{'bytes sent':>11} {'bytes recv':>11} {'memory KiB':>11}")
    for n in (int(s) for s in args.sizes.split(",")):
        c = step_costs(n, args.cost_seconds)
        print(f"{c['n']:>4} {c['median_us']:>10.1f} {c['mean_us']:>8.1f} {c['p90_us']:>8.1f} {c['p99_us']:>8.1f} "
              f"{c['warmup_median_us']:>11.1f} {c['bytes_sent']:>11} {c['bytes_received']:>11} {c['memory_kib']:>11.1f}"
              + ("   (the fits had not started: a long ring's centroid settles late)" if math.isnan(c['median_us']) else ""))


if __name__ == "__main__":
    main()
