"""`scripts/rospo`: simulate, run offline, play through the ROS graph, evaluate, inspect topics."""
import argparse
import time
from pathlib import Path

from rospo_estimator.cli.common import (_fail, agent_params, estimator_params, experiment_timing, load_setup,
                                        reference_stream)


def cmd_simulate(args) -> None:
    from rospo_estimator.io.experiment import write_experiment
    from rospo_estimator.sim.platform import PlatformSimulator
    from rospo_estimator.sim.generator import by_name
    try:
        sc = by_name(args.scenario, args.noise, args.friction)
    except ValueError as exc:
        _fail(str(exc))
    if args.duration:
        sc = sc.with_(duration=args.duration)
    if args.seed is not None:
        sc = sc.with_(seed=args.seed)
    out = Path(args.out)
    if (out / "bag").exists():
        _fail(f"{out / 'bag'} exists already; choose another --out")
    traj = PlatformSimulator(sc).run()
    bag = write_experiment(traj, out)
    print(f"rospo: wrote {bag} ({len(traj.t)} samples at {sc.rate_hz:g} Hz), "
          f"{out / 'platform.yaml'}, {out / 'graph.yaml'}, {out / 'truth.npz'}")


def cmd_offline(args) -> None:
    """The in-process network runner on a bag: the reference the ROS graph is checked against.
    The bag streams through, estimates go to disk as they come and the scores are summed up
    sample by sample: memory stays flat in the bag's length."""
    from rospo_estimator.core.network import NetworkRunner
    from rospo_estimator.io import bags
    from rospo_estimator.cli.report import score_run, summary_table, write_run
    from rospo_estimator.scoring import RunScorer
    platform, graph = load_setup(args.bag, args.platform, args.graph)
    total, ts = experiment_timing(args.bag, platform)
    params = estimator_params(args, len(graph.agents), ts)
    reference, mass, inertia, source = reference_stream(args.bag, platform, graph.agents, args.truth)
    out = Path(args.out)
    if (out / "estimates").exists():
        _fail(f"{out / 'estimates'} exists already; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    net = NetworkRunner(graph, params, agent_params=agent_params(args, graph.agents, ts))
    scorer = RunScorer(graph.agents, total, mass, inertia)
    elapsed = 0.0                                # in the estimator only, as before streaming
    with bags.BagWriter(out / "estimates", compress=True) as writer:
        def estimate(sample):
            nonlocal elapsed
            start = time.perf_counter()
            estimates = net.step(sample.measurements)
            elapsed += time.perf_counter() - start
            for a in sorted(estimates):
                if estimates[a] is not None:
                    writer.write(f"/agent_{a}/estimate", bags.LOAD_ESTIMATE, bags.estimate_message(estimates[a]),
                                 sample.stamp_ns)
            return estimates

        score_run(args.bag, platform, graph, scorer, reference, estimate)
    metrics = write_run(scorer, out, extra={"mode": "offline", "reference_source": source, "wall_time_s": elapsed},
                        plots=not args.no_plots)
    print(summary_table(metrics))
    print(f"rospo: {scorer.count} samples x {len(graph.agents)} agents in {elapsed:.1f} s; "
          f"estimates, metrics.json and plots in {out}")


def cmd_evaluate(args) -> None:
    from rospo_estimator.io import bags
    from rospo_estimator.cli.report import StreamAligner, estimate_streams, score_run, summary_table, write_run
    from rospo_estimator.scoring import RunScorer
    platform, graph = load_setup(args.bag, args.platform, args.graph)
    total, _ = experiment_timing(args.bag, platform)
    run = Path(args.run)
    path = run / "estimates" if (run / "estimates").exists() else run
    try:
        found = sorted(int(t.split("/")[1].removeprefix("agent_")) for t in bags.bag_topics(path)
                       if t.startswith("/agent_") and t.endswith("/estimate"))
    except Exception as exc:                       # rosbags raises several types
        _fail(f"{path}: not a readable run ({exc})")
    if found != sorted(graph.agents):
        _fail(f"{run}: estimates of agents {found}, graph has {list(graph.agents)}")
    reference, mass, inertia, source = reference_stream(args.bag, platform, graph.agents, args.truth)
    aligner = StreamAligner(estimate_streams(path, graph.agents))
    scorer = RunScorer(graph.agents, total, mass, inertia)
    score_run(args.bag, platform, graph, scorer, reference, lambda sample: aligner.at(sample.stamp_ns))
    out = Path(args.out) if args.out else run
    metrics = write_run(scorer, out, extra={"reference_source": source}, plots=not args.no_plots)
    print(summary_table(metrics))
    print(f"rospo: metrics.json and plots in {out}")


def _common(p, bag=True):
    if bag:
        p.add_argument("bag", help="experiment bag directory (interfaces.md section 1)")
        p.add_argument("--platform", required=True, help="platform YAML (section 2)")
        p.add_argument("--graph", required=True, help="graph YAML (section 2)")
    p.add_argument("--truth", help="truth.npz of a simulated experiment (default: beside the bag)")
    p.add_argument("--no-plots", action="store_true", help="metrics.json only")


def _params(p):
    p.add_argument("--params", help="ROS 2 params file with estimator parameters")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="one estimator parameter")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rospo", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("simulate", help="write a simulated experiment: bag, platform, graph, truth")
    p.add_argument("--scenario", default="rospo_noisy",
                   help="rospo_ideal, rospo_noisy, rospo_payload, or gen_SEED: member SEED of the randomized family")
    p.add_argument("--noise", choices=("none", "lab", "heavy"), help="with gen_SEED: force the noise class")
    p.add_argument("--friction", choices=("none", "viscous", "viscous_coulomb", "stribeck", "hard_coulomb"),
                   help="with gen_SEED: force the friction law")
    p.add_argument("--duration", type=float)
    p.add_argument("--seed", type=int)
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_simulate)
    p = sub.add_parser("offline", help="run the in-process network of agents on a bag")
    _common(p)
    _params(p)
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_offline)
    p = sub.add_parser("evaluate", help="compare a run's estimates with the truth or references")
    _common(p)
    p.add_argument("run", help="run directory (holding estimates/) or estimate bag")
    p.add_argument("--out", help="where metrics.json and plots go (default: the run directory)")
    p.set_defaults(func=cmd_evaluate)
    try:
        from rospo_estimator.cli import ros as cli_ros
        cli_ros.add_commands(sub, _common, _params)
    except ImportError as exc:         # rclpy absent: offline commands still work
        if "rclpy" not in str(exc) and "cli.ros" not in str(exc):
            raise
    return parser


def main(argv=None) -> None:
    args = build_parser().parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
