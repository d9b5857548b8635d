"""The commands of scripts/rospo that run the ROS graph: play, demo, topics, echo."""
import resource
import sys
import threading
import time
from pathlib import Path

from rospo_estimator.cli.common import (_fail, agent_params, experiment_timing, load_setup, reference_stream,
                                        truth_path)

ROOT = Path(__file__).resolve()
BUNDLED = "rospo_noisy"


def live_figures(stats, agents, samples: int, joined=(), sample_time: float = 0.0) -> dict:
    """Per agent: the fraction of the bag's samples it estimated, and sample-to-estimate latency;
    for an agent that `joined` mid-run, of the samples from its first estimate on."""
    from rospo_estimator.histogram import LogHistogram
    per_agent = {}
    everyone = LogHistogram()
    for a in agents:
        hist = stats.latency[a]
        possible = samples
        first = stats.first_stamps.get(a)
        if a in joined and first is not None and stats.first_sent_stamp is not None and sample_time > 0:
            possible = samples - round((first - stats.first_sent_stamp) * 1e-9 / sample_time)
        per_agent[str(a)] = {"fraction_processed": stats.processed[a] / max(1, possible),
                             "latency_median_ms": 1e3 * hist.percentile(50),
                             "latency_p99_ms": 1e3 * hist.percentile(99)}
        everyone.merge(hist)
    return {"per_agent": per_agent, "latency_median_ms": 1e3 * everyone.percentile(50),
            "latency_p99_ms": 1e3 * everyone.percentile(99)}


def behind_warning(live: dict, last_estimates: dict, faults: dict | None = None) -> str | None:
    """One line naming the agents that lost anything in a run (input samples or neighbour
    messages, by their last counts): a warning if one estimated fewer than 99 % of the
    samples, a note otherwise. faults: per agent, what the run itself did to it ("killed at
    30 s"): its share is said with it, and does not make a warning."""
    parts = []
    behind = False
    for a, figures in sorted(live["per_agent"].items(), key=lambda item: int(item[0])):
        fraction = figures["fraction_processed"]
        last = last_estimates.get(int(a))
        missed = last.missed_samples if last else 0
        lost = last.lost_messages if last else 0
        fault = (faults or {}).get(int(a))
        if fraction < 0.99 or missed or lost:
            behind = behind or (fraction < 0.99 and fault is None)
            parts.append(f"agent {a} {100 * fraction:.1f} % ({missed} inputs missed, {lost} messages lost"
                         + (f"; {fault})" if fault else ")"))
    if not parts:
        return None
    return (("rospo: warning: fell behind: " if behind else "rospo: note: lost on the way: ") + "; ".join(parts)
            + " (see their logs; while inputs are lost the fits bridge short gaps and pause on long ones)")


def _running_bridges(agents, wait: float) -> list[str]:
    """The /agent_<i>/force topics that something already publishes (a bridge of another run),
    after `wait` s of discovery."""
    import rclpy
    node = rclpy.create_node("rospo_play_probe", start_parameter_services=False)
    try:
        end = time.monotonic() + wait
        while True:
            found = [f"/agent_{a}/force" for a in agents if node.count_publishers(f"/agent_{a}/force")]
            if found or time.monotonic() >= end:
                return found
            time.sleep(0.05)
    finally:
        node.destroy_node()


def play(bag, platform_path, graph_path, out, lockstep: bool, rate: float, args, progress=True,
         kill=None, record_all=False, external=(), restart=None, link=None, join=None) -> dict:
    """Bridge + one agent process per robot + this process as player and recorder. Agents in
    `external` are not started here: they run elsewhere (their robot, another host) and are
    waited for on the graph like the others."""
    started = time.monotonic()        # start-up: from here to the first sample out
    from rospo_bringup.launcher import Launched, NodeSpec, node_specs, resident_peak_mb, resolve_parameters

    from rospo_estimator.io import bags
    from rospo_estimator.nodes import player as player_mod
    from rospo_estimator.io.params import parse_overrides
    from rospo_estimator.cli.report import StreamAligner, estimate_streams, score_run, summary_table, write_run
    from rospo_estimator.scoring import RunScorer

    platform, graph = load_setup(bag, platform_path, graph_path)
    truth_path(bag, getattr(args, "truth", None))           # a wrong truth file fails now, not after the run
    if not rate > 0:
        _fail(f"--rate must be positive, got {rate}")
    out = Path(out)
    if (out / "estimates").exists():
        _fail(f"{out / 'estimates'} exists already; choose another --out")
    total, ts = experiment_timing(bag, platform)         # from the metadata and the first stamps: no waiting
    agent_params(args, graph.agents, ts)                   # refuse bad parameters before starting
    mode = "lockstep" if lockstep else "live"
    specs = node_specs(graph, Path(platform_path).resolve(), mode, ts)
    specs[0].parameters["source"] = "replay"          # the bag batched: one delivery per sample (nodes/player.py)
    joining = None
    if join is not None:
        joining = _joining_spec(specs, graph, graph_path, join, external, link)
        specs.remove(joining)
    for option, fault in (("--kill", kill), ("--restart", restart)):
        if fault and (fault[0] not in graph.agents or fault[0] in external):
            _fail(f"{option} names agent {fault[0]}, which this run does not start")
    unknown = sorted(set(external) - set(graph.agents))
    if unknown:
        _fail(f"--external-agents names agent(s) {unknown} that are not in {graph_path}")
    specs = [s for s in specs if s.name not in {f"agent_{a}" for a in external}]
    if link is not None:          # (delay s, jitter s, loss): the agents hear each other through it
        if lockstep:
            _fail("--link-delay, --link-jitter and --link-loss need a live run: lockstep waits for every message")
        delay, jitter, loss = link
        if delay < 0 or jitter < 0 or not 0.0 <= loss < 1.0:
            _fail(f"--link-delay and --link-jitter must be >= 0 ms and --link-loss in [0, 1), got "
                  f"{1e3 * delay:g}, {1e3 * jitter:g}, {loss:g}")
        for spec in specs[1:]:
            spec.remaps.update({f"/agent_{j}/exchange": f"/link/agent_{j}/exchange"
                                for j in spec.parameters["neighbors"]})
        specs.append(NodeSpec("link", "rospo_estimator", "link",
                              {"agents": list(graph.agents), "delay": float(delay), "jitter": float(jitter),
                               "loss": float(loss)}))
    player_mod.init()
    running = _running_bridges(graph.agents, getattr(args, "bridge_check", 1.5))
    if getattr(args, "use_running_bridge", False):
        if not running:
            player_mod.shutdown()
            _fail("--use-running-bridge: no node publishes /agent_<i>/force")
        specs = [s for s in specs if s.name != "bridge"]
    elif running:
        player_mod.shutdown()
        _fail(f"a bridge is running already ({running[0]} has a publisher: another play, or rospo.launch.py?); "
              f"stop it, or pass --use-running-bridge to play into it")
    out.mkdir(parents=True, exist_ok=True)
    try:
        resolve_parameters(specs + ([joining] if joining is not None else []), getattr(args, "params", None),
                           parse_overrides(getattr(args, "param", None)), out / "params")
    except (ValueError, OSError) as exc:
        player_mod.shutdown()
        _fail(str(exc))
    launched = Launched(specs, out / "logs")
    node = None
    timers = []
    try:
        grid = bags.turret_twist(platform.turrets[0])
        node = player_mod.Player(bag, graph.agents, grid, mode, rate, record_all=record_all,
                                 estimates_path=out / "estimates")
        if getattr(args, "use_running_bridge", False):
            expected = _running_bridge_inputs(node, (bags.JOINT_STATES, bags.PLATFORM_POSE,
                                                     *[bags.turret_twist(t) for t in platform.turrets]))
        else:
            expected = {bags.REPLAY: 1}
        for a in graph.agents:
            if joining is not None and a == join[0]:
                continue              # it starts later
            expected[f"/agent_{a}/force"] = 1
            expected[f"/agent_{a}/contact_twist"] = 1
            expected[f"/agent_{a}/input"] = 1
            if joining is not None:
                expected[f"/agent_{a}/exchange"] = graph.degree(a) - (join[0] in graph.neighbors(a))
            elif link is None:
                expected[f"/agent_{a}/exchange"] = graph.degree(a)
            else:
                expected[f"/agent_{a}/exchange"] = 1
                expected[f"/link/agent_{a}/exchange"] = graph.degree(a)
        try:
            node.wait_for_graph(expected, timeout=getattr(args, "startup_timeout", 60.0), dead=launched.dead,
                                later=(join[0],) if join else ())
            for fault, action in ((kill, launched.kill), (restart, launched.restart)):
                if fault:
                    agent, at = fault
                    timers.append(threading.Timer(at, action, args=(f"agent_{agent}",)))
                    timers[-1].start()
            if joining is not None:
                timers.append(threading.Timer(join[1], launched.start, args=(joining,)))
                timers[-1].start()
            cpu0, t0, own0 = launched.cpu_seconds(), time.monotonic(), time.process_time()
            startup_s = t0 - started
            stats = node.play(progress=progress, dead=None if kill or restart else launched.dead)
        except RuntimeError as exc:           # the graph did not come up, or a node died
            _fail(f"{exc} (node logs in {out / 'logs'})")
        cpu1, elapsed, own1 = launched.cpu_seconds(), time.monotonic() - t0, time.process_time()
        peak = launched.peak_rss_mb()
        # VmHWM, as for the nodes: ru_maxrss made a play started by a benchmark that had just
        # simulated an hour report that benchmark's 659 MB as its own (VmHWM: 111 MB).
        own = resident_peak_mb()
        peak["player"] = own if own is not None else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        last_estimates, recorded = node.last_estimate, node.recorded
    finally:
        for timer in timers:
            timer.cancel()
            timer.join()
        if node is not None:
            node.close()
            node.destroy_node()
        player_mod.shutdown()
        launched.stop()
    if record_all:
        _write_raw(out / "all_topics", recorded)
    # Scored after the run, streaming the bag and the estimates written during it side by side.
    reference, mass, inertia, source = reference_stream(bag, platform, graph.agents, getattr(args, "truth", None))
    aligner = StreamAligner(estimate_streams(out / "estimates", graph.agents))
    scorer = RunScorer(graph.agents, total, mass, inertia)
    score_run(bag, platform, graph, scorer, reference, lambda sample: aligner.at(sample.stamp_ns))
    cpu = {name: (cpu1.get(name, 0.0) - cpu0.get(name, 0.0)) / elapsed for name in cpu1}
    cpu["player"] = (own1 - own0) / elapsed           # this process: the bag out, the estimates in
    extra = {"mode": mode, "rate": rate, "reference_source": source, "samples_sent": stats.samples_sent,
             "wall_time_s": stats.wall_s, "samples_per_s": stats.samples_sent / max(1e-9, stats.wall_s),
             "cpu_fraction_per_process": cpu, "pacing_stalls": stats.stalls,
             "startup_s": startup_s, "peak_rss_mb_per_process": peak,
             "live": live_figures(stats, graph.agents, total, joined=(join[0],) if join else (), sample_time=ts)}
    metrics = write_run(scorer, out, extra=extra, plots=not getattr(args, "no_plots", False))
    print(summary_table(metrics))
    live = extra["live"]
    print(f"rospo: {mode}, {stats.samples_sent} samples in {stats.wall_s:.1f} s "
          f"({extra['samples_per_s']:.0f}/s); sample-to-estimate latency median "
          f"{live['latency_median_ms']:.1f} ms, p99 {live['latency_p99_ms']:.1f} ms; results in {out}")
    faults = {fault[0]: f"{what} at {fault[1]:g} s" for what, fault in (("killed", kill), ("restarted", restart))
              if fault}
    warning = behind_warning(live, last_estimates, faults)
    if warning:
        print(warning, file=sys.stderr)
    return metrics


def _write_raw(path, recorded) -> None:
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.writer import StoragePlugin

    from rospo_estimator.io.bags import typestore
    store = typestore()
    with Writer(Path(path), version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {}
        for topic, msgtype, t, raw in recorded:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], t, raw)


def _joining_spec(specs, graph, graph_path, join, external, link):
    """--join: the agent that starts only at its time, as a robot outside the graph file would:
    the others run as a team without it (their neighbours and num_agents leave it out), and it
    lists its neighbours of the graph file, who take it in when it announces itself."""
    from rospo_estimator.core.graph import Graph, GraphError
    agent = join[0]
    if agent not in graph.agents or agent in external:
        _fail(f"--join names agent {agent}, which this run does not start")
    if link is not None:
        _fail("--join and --link-delay/--link-loss: one fault at a time")
    rest = [a for a in graph.agents if a != agent]
    try:
        Graph.build(rest, [(a, b) for a in rest for b in graph.neighbors(a) if a < b and b != agent])
    except GraphError as exc:
        _fail(f"--join {agent}: without it the team is no team ({exc})")
    joining = None
    for spec in specs:
        if spec.name == f"agent_{agent}":
            joining = spec
            spec.parameters["num_agents"] = len(graph.agents)
        elif spec.name.startswith("agent_"):
            spec.parameters["neighbors"] = [j for j in spec.parameters["neighbors"] if j != agent]
            spec.parameters["num_agents"] = len(rest)
    return joining


def _parse_kill(text, option="--kill", lockstep=False):
    if not text:
        return None
    try:
        agent, at = text.split("@")
        agent, at = int(agent), float(at)
    except ValueError:
        _fail(f"{option} takes AGENT@SECONDS, got {text!r}")
    if lockstep:
        _fail(f"{option} needs a live run: in lockstep the player waits for every agent")
    return agent, at


def cmd_play(args) -> None:
    try:
        external = [int(a) for a in args.external_agents.split(",")] if args.external_agents else []
    except ValueError:
        _fail(f"--external-agents takes agent ids like 3,4, got {args.external_agents!r}")
    kill = _parse_kill(args.kill, "--kill", lockstep=args.lockstep)
    restart = _parse_kill(args.restart, "--restart", lockstep=args.lockstep)
    join = _parse_kill(args.join, "--join", lockstep=args.lockstep)
    link = None
    if args.link_delay is not None or args.link_loss or args.link_jitter:
        link = ((args.link_delay or 0.0) * 1e-3, args.link_jitter * 1e-3, args.link_loss)
    play(args.bag, args.platform, args.graph, args.out, args.lockstep, args.rate, args,
         kill=kill, record_all=args.record_all, external=external, restart=restart, link=link, join=join)


def _repo_root() -> Path:
    for parent in ROOT.parents:
        if (parent / "bags").is_dir() and (parent / "scripts").is_dir():
            return parent
    _fail("the bundled experiment lives in a checkout's bags/; run demo from a checkout")


def cmd_demo(args) -> None:
    root = _repo_root()
    exp_dir = root / "bags" / BUNDLED
    out = Path(args.out) if args.out else root / "runs" / time.strftime("demo-%Y%m%d-%H%M%S")
    print(f"rospo demo: playing {exp_dir / 'bag'} in lockstep through the bridge and "
          f"4 agent processes; results in {out}", file=sys.stderr)
    metrics = play(exp_dir / "bag", exp_dir / "platform.yaml", exp_dir / "graph.yaml", out, True, 1.0, args)
    print(f"rospo demo: plots {', '.join(sorted(p.name for p in out.glob('*.png')))}; metrics {out / 'metrics.json'}")
    return metrics


def cmd_topics(args) -> None:
    import rclpy

    from rospo_estimator.nodes.player import message_class
    rclpy.init()
    node = rclpy.create_node("rospo_topics")
    counts, subs = {}, []

    def watch():
        for name, types in node.get_topic_names_and_types():
            if name in counts:
                continue
            try:
                cls = message_class(types[0])
            except (ImportError, AttributeError, ValueError):
                continue
            counts[name] = 0
            subs.append(node.create_subscription(
                cls, name, lambda _m, n=name: counts.__setitem__(n, counts[n] + 1), 10, raw=True))

    try:
        # Discovery: at least 2 s, then until the list of topics has not grown for 1 s (or --wait).
        start = time.monotonic()
        seen, stable_since = 0, start
        while time.monotonic() - start < args.wait:
            rclpy.spin_once(node, timeout_sec=0.1)
            now = len(node.get_topic_names_and_types())
            if now != seen:
                seen, stable_since = now, time.monotonic()
            if time.monotonic() - start > 2.0 and time.monotonic() - stable_since > 1.0:
                break
        watch()
        for name in counts:
            counts[name] = 0
        end = time.monotonic() + args.window
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        for name, types in sorted(node.get_topic_names_and_types()):
            rate = f"{counts[name] / args.window:8.1f} Hz" if name in counts else "       - Hz"
            own = 1 if name in counts else 0
            print(f"{name:36s} {types[0]:36s} {rate}  pubs {node.count_publishers(name)} "
                  f"subs {node.count_subscribers(name) - own}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _fields(msg, prefix=""):
    if hasattr(msg, "get_fields_and_field_types"):
        for name in msg.get_fields_and_field_types():
            yield from _fields(getattr(msg, name), f"{prefix}{name}.")
    else:
        value = list(msg) if hasattr(msg, "__len__") and not isinstance(msg, str) else msg
        yield prefix[:-1], value


def cmd_echo(args) -> None:
    import rclpy

    from rospo_estimator.nodes.player import message_class
    rclpy.init()
    node = rclpy.create_node("rospo_echo")
    try:
        end = time.monotonic() + args.wait
        kind = None
        while kind is None and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
            kind = dict(node.get_topic_names_and_types()).get(args.topic)
        if kind is None:
            _fail(f"no topic {args.topic} on the graph (ROS_DOMAIN_ID={__import__('os').environ.get('ROS_DOMAIN_ID', '0')})")
        seen = []

        def show(msg):
            seen.append(1)
            print("---")
            for name, value in _fields(msg):
                print(f"{name}: {value}")
            sys.stdout.flush()

        node.create_subscription(message_class(kind[0]), args.topic, show, 10)
        while len(seen) < args.count:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _running_bridge_inputs(node, topics, timeout: float = 5.0) -> dict[str, int]:
    """What a bridge that runs already takes: /rospo/replay (source:=replay, batched) or the
    bag's topics (source:=topics, as rospo.launch.py starts it by default), as soon as the
    player's node sees either; after `timeout` the topics, for wait_for_graph to name."""
    from rospo_estimator.io import bags
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if node.count_subscribers(bags.REPLAY):
            return {bags.REPLAY: 1}
        if all(node.count_subscribers(t) for t in topics):
            break
        node.spin_for(0.1)
    return {t: 1 for t in topics}


def add_commands(sub, common, params) -> None:
    from rospo_estimator.cli.closed_loop import add_command
    add_command(sub)
    p = sub.add_parser("play", help="play an experiment bag through the bridge and one agent process per robot")
    common(p)
    params(p)
    p.add_argument("--out", required=True, help="run directory: estimates/, metrics.json, plots, logs/")
    p.add_argument("--lockstep", action="store_true", help="deterministic, as fast as the graph allows")
    p.add_argument("--rate", type=float, default=1.0, help="real time times this (without --lockstep)")
    p.add_argument("--record-all", action="store_true", help="also record every topic into all_topics/")
    p.add_argument("--kill", metavar="AGENT@SECONDS", help="kill one agent process during the run (failure test)")
    p.add_argument("--restart", metavar="AGENT@SECONDS",
                   help="kill one agent process during the run and start it again at once (failure test)")
    p.add_argument("--join", metavar="AGENT@SECONDS",
                   help="start this agent only then, as a robot outside the graph file: the others run "
                        "without it and take it in when it announces itself (membership test)")
    p.add_argument("--startup-timeout", type=float, default=60.0, help="how long to wait for the graph, s")
    p.add_argument("--link-delay", type=float, metavar="MS",
                   help="live: the robots' exchange goes through a link node that delays it this long (fault test)")
    p.add_argument("--link-jitter", type=float, default=0.0, metavar="MS", help="... plus up to this much more")
    p.add_argument("--link-loss", type=float, default=0.0, metavar="P", help="... and drops this fraction of it")
    p.add_argument("--external-agents", metavar="IDS",
                   help="agents not to start here (they run on their robots), e.g. 3,4")
    p.add_argument("--use-running-bridge", action="store_true",
                   help="play into a bridge that runs already (for example rospo.launch.py's) instead of starting one")
    p.add_argument("--bridge-check", type=float, default=1.5, metavar="SECONDS",
                   help="how long to look for a bridge that runs already, s")
    p.set_defaults(func=cmd_play)
    p = sub.add_parser("demo", help="play the bundled ROSPO experiment through the ROS graph and evaluate it")
    params(p)
    p.add_argument("--out", help="run directory (default runs/demo-<time>)")
    p.add_argument("--no-plots", action="store_true")
    p.set_defaults(func=cmd_demo, truth=None)
    p = sub.add_parser("topics", help="list the live topics with their types and rates")
    p.add_argument("--wait", type=float, default=6.0, help="longest discovery time, s")
    p.add_argument("--window", type=float, default=2.0, help="rate measurement window, s")
    p.set_defaults(func=cmd_topics)
    p = sub.add_parser("echo", help="print messages of one live topic")
    p.add_argument("topic")
    p.add_argument("--count", type=int, default=1)
    p.add_argument("--wait", type=float, default=5.0, help="how long to wait for the topic, s")
    p.set_defaults(func=cmd_echo)
