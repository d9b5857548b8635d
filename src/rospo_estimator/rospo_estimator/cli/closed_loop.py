"""`scripts/rospo closed-loop`: simulator, bridge and agents with control on, over the ROS graph.

It writes the scenario's platform and graph files into the run directory, starts the
platform_sim node, the bridge and one agent process per robot (-p control:=true), records every
topic but the exchange into DIR/bag (MCAP), and when the simulator is done scores the run:
RMS of the true v_C and omega against the reference over the last third, beside the same law
fed the true parameters and states on a twin of the same plant (closed_loop.known_parameter_run;
its friction model at its true parameters), and beside the exact-friction controller (the
plant's own friction law cancelled exactly) in metrics.json.
"""
import json
import math
import time
from pathlib import Path

import numpy as np

from rospo_estimator.cli.common import _fail

from rospo_estimator.io import bags

RECORDED = {bags.REFERENCE: bags.TWIST, bags.SIM_COM_TWIST: bags.TWIST, bags.JOINT_COMMANDS: bags.JOINT_STATE,
            bags.COMMAND_ERROR: bags.WRENCH, bags.JOINT_STATES: bags.JOINT_STATE, bags.PLATFORM_POSE: bags.POSE,
            bags.PLATFORM_TWIST: bags.TWIST}
STALL_S = 60.0          # no new sample for this long (start-up included): something is broken


def tracking_line(ours, known) -> str:
    """The last line, exactly as interfaces.md section 6 has it."""
    return (f"tracking: v_C rms {ours[0]:.4f} m/s, omega rms {ours[1]:.4f} rad/s; "
            f"known-parameter controller: {known[0]:.4f} m/s, {known[1]:.4f} rad/s")


def closed_loop_specs(sc, out: Path, mode: str, control, limits: dict, params_file=None):
    """platform_sim, the bridge and the agents (control on) for scenario `sc`: plain data, so
    that the launch file and the tests see the same."""
    from rospo_bringup.launcher import NodeSpec, node_specs
    from rospo_estimator.io.experiment import write_setup
    graph = write_setup(sc, out, limits["rotor_speed_max"])
    specs = [NodeSpec("platform_sim", "rospo_estimator", "platform_sim",
                      {"scenario": sc.name, "mode": mode, "duration": float(sc.duration),
                       "truth_file": str(out / "truth.npz"), "reference": "profile",
                       **({"noise": sc.noise_class} if sc.name.startswith("gen_") else {})})]
    specs += node_specs(graph, out / "platform.yaml", mode, 1.0 / sc.rate_hz, params_file)
    from rospo_estimator.closed_loop import CONTROL_CONVERGED
    for spec in specs[2:]:
        spec.parameters["control"] = True
        spec.parameters.update(CONTROL_CONVERGED)
        spec.parameters.update({k: float(v) for k, v in control.__dict__.items() if not isinstance(v, bool)})
    return specs


class _Recorder:
    """Every recorded topic, serialized, with its receive time; estimates decoded too."""

    def __init__(self, node, topics: dict[str, str]):
        from rospo_estimator.nodes.player import message_class
        self.messages: list[tuple[str, str, int, bytes]] = []
        self.com_twists = 0
        self.last_progress = time.monotonic()
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        deep = QoSProfile(depth=20000, reliability=ReliabilityPolicy.RELIABLE)   # a busy machine must not cost samples
        for topic, kind in topics.items():
            node.create_subscription(message_class(kind), topic,
                                     lambda raw, t=topic, k=kind: self._got(t, k, raw), deep, raw=True)

    def _got(self, topic, kind, raw) -> None:
        self.messages.append((topic, kind, time.time_ns(), bytes(raw)))
        if topic == bags.SIM_COM_TWIST:
            self.com_twists += 1
            self.last_progress = time.monotonic()


def cmd_closed_loop(args) -> None:
    import rclpy

    from rospo_bringup.launcher import Launched
    from rospo_estimator import closed_loop as cl
    from rospo_estimator.cli.ros import _joining_spec, _parse_kill, _write_raw
    from rospo_estimator.core.graph import Graph
    from rospo_estimator.nodes.util import fast_executor, middleware_defaults
    from rospo_estimator.sim.generator import by_name

    try:
        sc = by_name(args.scenario, args.noise)
    except ValueError as exc:
        _fail(str(exc))
    sc = sc.with_(duration=args.duration)
    mode = "live" if args.live else "lockstep"
    kill = _parse_kill(args.kill)
    if kill and mode == "lockstep":
        _fail("--kill needs --live: in lockstep every robot waits for its neighbours, so a dead one stops the run")
    if kill and kill[0] not in range(1, sc.num_turrets + 1):
        _fail(f"--kill: scenario {sc.name} has robots 1..{sc.num_turrets}, not {kill[0]}")
    join = _parse_kill(args.join, "--join")
    if join and mode == "lockstep":
        _fail("--join needs --live: in lockstep every robot waits for its neighbours, so one not yet started stops the run")
    if join and kill:
        _fail("--join and --kill: one fault at a time")
    out = Path(args.out)
    if (out / "bag").exists() or (out / "truth.npz").exists():
        _fail(f"{out} holds a run already; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    limits = cl.limits_for(sc)
    if args.rotor_speed_max is not None:
        if not args.rotor_speed_max > 0:
            _fail(f"--rotor-speed-max must be positive, got {args.rotor_speed_max}")
        limits = {**limits, "rotor_speed_max": args.rotor_speed_max}
    control = cl.excitation_for(sc, limits["rotor_speed_max"])
    specs = closed_loop_specs(sc, out, mode, control, limits)
    n = sc.num_turrets
    joining = None
    if join:
        # As `play --join`: the others run as a team without it; it waits for the team before it pushes.
        joining = _joining_spec(specs, Graph.build(range(1, n + 1), sc.edges), None, join, (), None)
        joining.parameters["wait_for_team"] = True
        specs.remove(joining)
        specs[0].parameters["late_agent"] = join[0]
    topics = dict(RECORDED)
    for i in range(1, n + 1):
        topics[f"/agent_{i}/estimate"] = bags.LOAD_ESTIMATE
        topics[f"/agent_{i}/force_command"] = bags.WRENCH
        topics[f"/agent_{i}/force"] = bags.WRENCH
        topics[f"/agent_{i}/contact_twist"] = bags.TWIST
        topics[bags.turret_twist(f"turret_{i}")] = bags.TWIST
    steps = int(round(sc.duration * sc.rate_hz)) + 1
    print(f"rospo closed-loop: {sc.name} ({n} robots, {sc.rate_hz:g} Hz, {sc.duration:g} s), {mode}; "
          f"simulator, bridge and {n} agents with control on; results in {out}", flush=True)
    middleware_defaults()
    rclpy.init()
    node = rclpy.create_node("rospo_closed_loop_recorder", start_parameter_services=False)
    recorder = _Recorder(node, topics)
    # The events executor: with the default one the recorder (some 20 topics a sample) fell
    # behind under CPU load, beyond the publishers' lockstep depth, and the bag lost a third of
    # the run (4660-5288 of 7001 samples with two busy loops).
    executor = fast_executor(node)
    launched = Launched(specs, out / "logs")
    t0 = time.monotonic()
    cpu0 = launched.cpu_seconds()
    killed = False
    try:
        last_report = 0.0
        while not (out / "truth.npz").exists():          # the simulator writes it when it is done
            executor.spin_once(timeout_sec=0.05)
            dead = {k: v for k, v in launched.dead().items() if not (killed and k == f"agent_{kill[0]}")}
            if dead:
                _fail(f"{', '.join(dead)} stopped (exit {list(dead.values())}); logs in {out / 'logs'}")
            now = time.monotonic()
            if now - recorder.last_progress > STALL_S:
                _fail(f"no new sample for {STALL_S:g} s after {recorder.com_twists} of {steps}; logs in {out / 'logs'}")
            if joining is not None and recorder.com_twists >= join[1] * sc.rate_hz:
                launched.start(joining)
                joining = None
                print(f"rospo closed-loop: started agent_{join[0]} at t = {join[1]:g} s (it joins the team)", flush=True)
            if kill and not killed and recorder.com_twists >= kill[1] * sc.rate_hz:
                launched.kill(f"agent_{kill[0]}")
                killed = True
                print(f"rospo closed-loop: killed agent_{kill[0]} at t = {kill[1]:g} s", flush=True)
            if now - last_report > 10.0:
                last_report = now
                print(f"closed-loop: {recorder.com_twists}/{steps} samples, {now - t0:.0f} s", flush=True)
        end = time.monotonic() + 2.0
        while time.monotonic() < end:                # the last estimates and commands
            executor.spin_once(timeout_sec=0.05)
        elapsed = time.monotonic() - t0
        cpu1 = launched.cpu_seconds()
    finally:
        launched.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    _write_raw(out / "bag", recorder.messages)
    metrics = score(sc, out, recorder.messages, control, limits, kill, args)
    metrics["join"] = list(join) if join else None
    metrics["wall_time_s"] = elapsed
    metrics["recorded_samples"] = recorder.com_twists           # of steps: what the bag holds
    metrics["samples_per_s"] = steps / elapsed
    metrics["cpu_fraction_per_process"] = {k: (cpu1.get(k, 0.0) - cpu0.get(k, 0.0)) / elapsed for k in cpu1}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, default=float))
    print(f"rospo closed-loop: {steps} samples in {elapsed:.1f} s ({steps / elapsed:.0f}/s); robots switched to the "
          f"law at t = {_switch_text(metrics)}; taken by the limits: rms {metrics['force_error_rms_n']:.3g} N, "
          f"{metrics['torque_error_rms_nm']:.3g} N m; "
          f"metrics.json, tracking.png, estimates.png, bag/ in {out}")
    print(tracking_line((metrics["tracking"]["v_c_rms"], metrics["tracking"]["omega_rms"]),
                        (metrics["known_parameter"]["v_c_rms"], metrics["known_parameter"]["omega_rms"])))


def _switch_text(metrics) -> str:
    at = list(metrics["switched_at_s"].values())
    if all(v is None for v in at):
        return "never (not every robot's estimates converged: the robots kept exciting)"
    never = [a for a, v in metrics["switched_at_s"].items() if v is None]
    shown = [v for v in at if v is not None]
    return f"{min(shown):.1f}-{max(shown):.1f} s" + (f" (agent {', '.join(never)} never: its estimates did not "
                                                      f"converge while it ran)" if never else "")


def score(sc, out: Path, messages, control, limits, kill, args) -> dict:
    """metrics.json's content: tracking of both controllers, switching, limits, final estimates."""
    from rclpy.serialization import deserialize_message

    from rospo_estimator import closed_loop as cl
    from rospo_estimator.core.control import _ready
    from rospo_estimator.nodes.convert import estimate_from_ros, to_ns
    from rospo_estimator.nodes.player import message_class
    truth = np.load(out / "truth.npz")
    ours = cl.rms_last_third(truth["t"], truth["v_c"], truth["omega"], truth["reference"])
    known_rec = cl.known_parameter_run(sc, sc.duration, control, limits=limits)
    metrics_limits = {"rotor_speed_max_rad_s": limits["rotor_speed_max"],
                      "turret_commands_limited_fraction_known": known_rec.saturated_fraction}
    known = known_rec.rms()
    exact = cl.known_parameter_run(sc, sc.duration, control, limits=limits, friction="exact").rms()
    n = sc.num_turrets
    switched = {str(a): None for a in range(1, n + 1)}
    final = {}
    t0 = None
    errors = []
    asked, told = {}, {}
    series = {a: [] for a in range(1, n + 1)}
    for topic, kind, _, raw in messages:
        if topic.endswith("/estimate"):
            e = estimate_from_ros(deserialize_message(raw, message_class(kind)))
            t0 = e.stamp_ns if t0 is None else min(t0, e.stamp_ns)
            t = (e.stamp_ns - (t0 or 0)) * 1e-9
            if switched[str(e.agent_id)] is None and _ready(e, n):
                switched[str(e.agent_id)] = t
            final[str(e.agent_id)] = {"mass": e.mass, "inertia": e.inertia, "z_c": list(e.z_c),
                                      "converged": e.converged}
            if e.sample % 10 == 0:
                series[e.agent_id].append((t, e.mass, e.inertia))
        elif topic == bags.COMMAND_ERROR:
            msg = deserialize_message(raw, message_class(kind))
            errors.append(math.hypot(msg.wrench.force.x, msg.wrench.force.y))
        elif topic.endswith("/force_command"):
            msg = deserialize_message(raw, message_class(kind))
            asked.setdefault(to_ns(msg.header.stamp), {})[int(topic.split("_")[1].split("/")[0])] = (
                msg.wrench.force.x, msg.wrench.force.y)
        elif topic == bags.JOINT_COMMANDS:
            msg = deserialize_message(raw, message_class(kind))
            told[to_ns(msg.header.stamp)] = [(msg.velocity[2 * i], msg.position[2 * i + 1]) for i in range(n)]
    torque_errors = _torque_errors(sc, truth, asked, told)
    metrics = {
        "scenario": sc.name, "robots": n, "rate_hz": sc.rate_hz, "duration_s": sc.duration,
        "mode": "live" if args.live else "lockstep", "kill": list(kill) if kill else None,
        "tracking": {"v_c_rms": ours[0], "omega_rms": ours[1]},
        "known_parameter": {"v_c_rms": known[0], "omega_rms": known[1]},
        "ratio_to_known": {"v_c": ours[0] / known[0] if known[0] > 0 else math.inf,
                           "omega": ours[1] / known[1] if known[1] > 0 else math.inf},
        "exact_friction": {"v_c_rms": exact[0], "omega_rms": exact[1],
                           "about": "the same law fed the truth, the plant's own friction law cancelled exactly"},
        "ratio_to_exact_friction": {"v_c": ours[0] / exact[0] if exact[0] > 0 else math.inf,
                                    "omega": ours[1] / exact[1] if exact[1] > 0 else math.inf},
        "switched_at_s": switched,
        # After a death that cuts the graph, the robots stop the load (core/control.py, STOP).
        "at_rest_from_s": cl.at_rest_from(truth["t"], truth["v_c"], truth["omega"]),
        "before_convergence": "excite (core/control.py): couples along the edges and a common push, "
                              "regulated on the robots' own kinematic estimates; no m, J or z_C used",
        "force_error_rms_n": float(np.sqrt(np.mean(np.square(errors)))) if errors else 0.0,
        "force_error_max_n": float(max(errors)) if errors else 0.0,
        "torque_error_rms_nm": float(np.sqrt(np.mean(np.square(torque_errors)))) if torque_errors else 0.0,
        "torque_error_max_nm": float(np.abs(torque_errors).max()) if torque_errors else 0.0,
        "limits": metrics_limits,
        "final_estimates": final,
        "truth": {"mass": sc.mass, "inertia": sc.inertia},
    }
    if not getattr(args, "no_plots", False):
        _plots(out, truth, known_rec, switched, series, sc)
    return metrics


def _torque_errors(sc, truth, asked, told) -> list[float]:
    """Per sample, the torque about the CoM the limits took away: sum r_i x (applied_i - asked_i),
    applied as the platform file's model gives it for the commanded joints at the true yaw (so
    the yaw's measurement noise, which the bridge turned the forces with, shows up too), r_i
    from the scenario's geometry."""
    from rospo_estimator.io.bridge_core import turret_force
    stamps = np.round(np.asarray(truth["t"]) * 1e9).astype(np.int64)
    body = [tuple(map(float, p)) for p in sc.turret_positions]
    out = []
    for k, stamp in enumerate(stamps):
        a, j = asked.get(int(stamp)), told.get(int(stamp))
        if a is None or j is None or len(a) < sc.num_turrets:
            continue
        yaw = float(truth["yaw"][k])
        c, s = math.cos(yaw), math.sin(yaw)
        err = 0.0
        for i, (bx, by) in enumerate(body):
            fx, fy = turret_force(sc.thrust_coefficient, j[i][0], j[i][1], 0.0, yaw)
            ex, ey = fx - a[i + 1][0], fy - a[i + 1][1]
            rx, ry = c * bx - s * by, s * bx + c * by
            err += rx * ey - ry * ex
        out.append(err)
    return out


def _plots(out: Path, truth, known_rec, switched, series, sc) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = truth["t"]
    ref = truth["reference"]
    kt = np.asarray(known_rec.t)
    kv, kw = np.asarray(known_rec.v_c), np.asarray(known_rec.omega)
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    labels = ("v_C x (m/s)", "v_C y (m/s)", "ω (rad/s)")
    ours = (truth["v_c"][:, 0], truth["v_c"][:, 1], truth["omega"])
    knowns = (kv[:, 0], kv[:, 1], kw)
    at = [v for v in switched.values() if v is not None]
    for ax, label, y, yk, r in zip(axes, labels, ours, knowns, ref.T):
        ax.plot(t, r, "k--", lw=1.2, label="reference")
        ax.plot(kt, yk, color="tab:green", lw=1.0, label="known-parameter controller")
        ax.plot(t, y, color="tab:blue", lw=1.0, label="rospo (estimates)")
        ax.axvspan(2.0 / 3.0 * t[-1], t[-1], color="0.92", zorder=0)
        if at:
            ax.axvline(max(at), color="tab:red", lw=0.8)
        ax.set_ylabel(label)
    axes[0].legend(loc="upper left", fontsize=8)
    axes[0].set_title(f"{sc.name}: closed loop (grey: the scored last third; red: the switch from exciting to the law)")
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(out / "tracking.png", dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    for a, rows in series.items():
        if rows:
            rows = np.asarray(rows)
            axes[0].plot(rows[:, 0], rows[:, 1], lw=0.8, label=f"agent {a}")
            axes[1].plot(rows[:, 0], rows[:, 2], lw=0.8)
    axes[0].axhline(sc.mass, color="k", ls="--", lw=1)
    axes[1].axhline(sc.inertia, color="k", ls="--", lw=1)
    axes[0].set_ylabel("m (kg)")
    axes[1].set_ylabel("J (kg m²)")
    axes[1].set_xlabel("t (s)")
    axes[0].legend(fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(out / "estimates.png", dpi=110)
    plt.close(fig)


def add_command(sub) -> None:
    p = sub.add_parser("closed-loop", help="simulator, bridge and agents with control on: the loop closed on "
                                           "the estimates, scored against the known-parameter controller")
    p.add_argument("--scenario", default="rospo_noisy",
                   help="rospo_ideal, rospo_noisy, rospo_payload, or gen_SEED (default rospo_noisy)")
    p.add_argument("--noise", choices=("none", "lab", "heavy"), help="with gen_SEED: force the noise class")
    p.add_argument("--duration", type=float, default=200.0,
                   help="s (default 200: about 100 s to identify the load, then the reference's steps)")
    p.add_argument("--out", required=True, help="run directory: metrics.json, plots, bag/, logs/")
    p.add_argument("--live", action="store_true", help="the simulator in real time instead of lockstep")
    p.add_argument("--kill", metavar="AGENT@SECONDS", help="with --live: kill one robot's agent at that time")
    p.add_argument("--join", metavar="AGENT@SECONDS",
                   help="with --live: start one robot's agent only then, outside the others' graph file "
                        "(-p wait_for_team:=true: it pushes nothing until every robot has converged again)")
    p.add_argument("--rotor-speed-max", type=float, metavar="RAD_S",
                   help="the platform's rotor limit (default: thrust for 0.3 g of the load's weight over the robots)")
    p.add_argument("--no-plots", action="store_true")
    p.set_defaults(func=cmd_closed_loop)
