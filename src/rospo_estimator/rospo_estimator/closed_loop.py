"""The closed loop in one process: the simulator's load, driven by the robots' own commands.

Each sample k: the plant's sensors give section 1's quantities (noisy); the bridge turns them
into every robot's force and contact velocity; the robots estimate and command world forces;
the bridge's way back turns those into rotor speeds and servo angles within the platform's
limits; the rotors (with their true, mismatched thrust) push the load over the next sample.
The ROS graph (`nodes/platform_sim.py`, the bridge, the agents) runs the same steps, message
for message; and `known_parameter_run` drives a twin of the same plant with the same law fed
the true m, J, z_C, z_i, v_C and omega (and the friction at the true parameters of the law's
model, or the plant's own friction law exactly): what the law can do at best.
"""
import math
from dataclasses import dataclass, field, replace

import numpy as np

from rospo_estimator.core.agent import AgentEstimator
from rospo_estimator.core.control import (AgentController, ControlParams, LoadModel, Reference, ReferenceFollower,
                                          robot_force)
from rospo_estimator.core.friction import RATE_EPS, SPEED_EPS
from rospo_estimator.core.graph import Graph
from rospo_estimator.core.messages import Measurement
from rospo_estimator.core.params import EstimatorParams
from rospo_estimator.io.bridge_core import Actuators, turret_force
from rospo_estimator.sim.operator import smoothstep
from rospo_estimator.sim.plant import Plant, SensorSample
from rospo_estimator.sim.scenario import Scenario


# The estimator's converged bounds in a closed loop: one standard deviation within half the
# lab-noise targets (2.5 %, 1 cm), i.e. two within them. The estimator's defaults (a third)
# are for reporting; for the law, an m or J off by a few percent only scales its gains, and it
# is the switch's delay that costs tracking.
CONTROL_CONVERGED = {"converged_relative_std": 0.025, "converged_com_std": 0.01}


def estimator_params(sc: Scenario, **overrides) -> EstimatorParams:
    return EstimatorParams(num_agents=sc.num_turrets, sample_time=1.0 / sc.rate_hz, **{**CONTROL_CONVERGED, **overrides})


# -- the reference a closed-loop run tracks ----------------------------------------------------
@dataclass(frozen=True)
class ReferenceProfile:
    """Set points (vx, vy, omega) from given fractions of the run, joined by smooth steps of
    `blend` s: rest while the robots identify the load, then a step in velocity, a turn in
    place and a combined move; the last two fill the last third, where tracking is scored."""
    duration: float
    points: tuple[tuple[float, float, float, float], ...] = (
        (0.0, 0.0, 0.0, 0.0), (0.6, 0.15, 0.0, 0.0), (0.733, 0.0, 0.0, 0.5), (0.867, -0.1, 0.1, -0.3))
    blend: float = 1.5

    def __call__(self, t: float) -> Reference:
        pts = self.points
        value = list(pts[0][1:])
        rate = [0.0, 0.0, 0.0]
        for (_, *prev), (frac, *nxt) in zip(pts, pts[1:]):
            start = frac * self.duration
            if t <= start:
                break
            s, ds = smoothstep((t - start) / self.blend)
            value = [p + s * (q - p) for p, q in zip(prev, nxt)]
            rate = [ds / self.blend * (q - p) for p, q in zip(prev, nxt)]
        return Reference((value[0], value[1]), value[2], (rate[0], rate[1]), rate[2])


def measurements(sample: SensorSample, thrust_coefficient: float, agents) -> dict[int, Measurement]:
    """What the bridge hands robot i (agent i drives turret i)."""
    out = {}
    for a in agents:
        f = turret_force(thrust_coefficient, sample.rotor_speed[a - 1], sample.servo[a - 1], 0.0, sample.yaw)
        out[a] = Measurement(sample.stamp_ns, sample.v_i[a - 1], f, 0.0)
    return out


# -- the runs ---------------------------------------------------------------------------------
@dataclass
class ClosedLoopRecord:
    t: list = field(default_factory=list)
    v_c: list = field(default_factory=list)
    omega: list = field(default_factory=list)
    reference: list = field(default_factory=list)        # (vx, vy, omega)
    force_error: list = field(default_factory=list)      # |net applied - net asked|, N
    torque_error: list = field(default_factory=list)     # applied - asked, about the CoM, N m
    modes: list = field(default_factory=list)            # per sample: robots tracking
    estimates: dict = field(default_factory=dict)        # agent -> [(t, m, J, z_c x, z_c y)]
    switched_at: dict = field(default_factory=dict)      # agent -> t it started tracking
    stopped_at: dict = field(default_factory=dict)       # agent -> t it started stopping the load, or None
    counted: dict = field(default_factory=dict)          # agent -> the robots its law counted at the end (n)
    saturated_fraction: float = 0.0

    def rms(self) -> tuple[float, float]:
        return rms_last_third(self.t, self.v_c, self.omega, self.reference)


def rms_last_third(t, v_c, omega, reference) -> tuple[float, float]:
    """RMS of the v_C and omega tracking errors against the reference (vx, vy, omega) over the
    last third of the run: what `closed-loop` scores."""
    t, v_c, omega, ref = (np.asarray(a, dtype=float) for a in (t, v_c, omega, reference))
    keep = t >= (2.0 / 3.0) * t[-1]
    dv = v_c[keep] - ref[keep, :2]
    return (float(np.sqrt(np.mean(np.sum(dv ** 2, axis=1)))), float(np.sqrt(np.mean((omega[keep] - ref[keep, 2]) ** 2))))


def limits_for(sc: Scenario) -> dict:
    """The actuator limits a platform for this load would have: thrust for about 0.3 g of the
    load's weight shared by its robots (a platform file's rotor_speed_max), servos unlimited."""
    f_max = max(2.0, 0.3 * 9.81 * sc.mass / sc.num_turrets)
    return {"rotor_speed_max": math.sqrt(f_max / sc.thrust_coefficient)}


def excitation_for(sc: Scenario, rotor_speed_max: float) -> ControlParams:
    """Excitation sized from the platform's actuators, not the load: a tenth of a turret's
    thrust for the squeeze and for the common push, at most half of it as the regulators see fit."""
    f_max = sc.thrust_coefficient * rotor_speed_max ** 2
    return ControlParams(excite_squeeze=0.1 * f_max, excite_push=0.1 * f_max, excite_max=0.5 * f_max)


def _torque_about_com(truth: dict, forces) -> float:
    return sum((px - truth["p_c"][0]) * fy - (py - truth["p_c"][1]) * fx
               for (px, py), (fx, fy) in zip(truth["p_i"], forces))


def _setup(sc: Scenario, duration, control, profile, limits):
    """What both runs share: the duration, the control parameters, the reference, a fresh
    plant and the platform's actuators, each from the scenario unless given."""
    duration = duration or sc.duration
    limits = limits or limits_for(sc)
    control = control or excitation_for(sc, limits["rotor_speed_max"])
    actuators = Actuators(sc.thrust_coefficient, [0.0] * sc.num_turrets, limits["rotor_speed_max"])
    return duration, control, profile or ReferenceProfile(duration), Plant(sc), actuators


def closed_loop_run(sc: Scenario, duration: float | None = None, control: ControlParams | None = None,
                    estimator: EstimatorParams | None = None, profile=None, kill: tuple[int, float] | None = None,
                    limits: dict | None = None, join: tuple[int, float, tuple[int, ...]] | None = None,
                    restart: tuple[int, float] | None = None) -> ClosedLoopRecord:
    """The robots' closed loop on the scenario's plant. kill=(agent, t): that robot stops
    sending and pushing at t (its turret idles); the others carry on. join=(agent, t,
    neighbours): that robot is in no graph file (the others run with the scenario's graph
    without it, num_agents one less); its turret idles until t, when its estimator and
    controller (wait_for_team) start with these neighbours, who hear it from its first message
    on (as NetworkRunner.join). restart=(agent, t): that robot's estimator and controller
    (wait_for_team) start again from nothing at t, as a process killed and started again."""
    duration, control, profile, plant, actuators = _setup(sc, duration, control, profile, limits)
    turrets = range(1, sc.num_turrets + 1)
    joiner = join[0] if join is not None else None
    graph = Graph.build([a for a in turrets if a != joiner], [e for e in sc.edges if joiner not in e])
    n = len(graph.agents)
    estimator = estimator or estimator_params(sc)
    if join is not None:
        estimator = replace(estimator, num_agents=n)
    agents = {a: AgentEstimator(a, graph.neighbors(a), estimator) for a in graph.agents}
    controllers = {a: AgentController(a, graph.neighbors(a), n, control) for a in graph.agents}
    followers = {a: ReferenceFollower() for a in turrets}
    rec = ClosedLoopRecord(estimates={a: [] for a in turrets})
    heard: dict[int, tuple[int, ...]] = {}          # per robot: the joiner, once it runs
    started = {a: 0.0 for a in graph.agents}        # a controller's clock starts at its first estimate
    outbox = {}
    steps = int(round(duration * sc.rate_hz))
    for k in range(steps + 1):
        sample = plant.sense()
        truth = plant.truth()
        t = truth["t"]
        ref = profile(t)
        dead = kill[0] if kill is not None and t >= kill[1] else None
        if join is not None and joiner not in agents and t >= join[1]:
            agents[joiner] = AgentEstimator(joiner, join[2], estimator)
            controllers[joiner] = AgentController(joiner, join[2], n, replace(control, wait_for_team=True))
            heard = {j: (joiner,) for j in join[2]}
            started[joiner] = t
        if restart is not None and t >= restart[1]:
            a = restart[0]
            restart = None
            agents[a] = AgentEstimator(a, graph.neighbors(a), estimator)
            controllers[a] = AgentController(a, graph.neighbors(a), n, replace(control, wait_for_team=True))
            started[a] = t
            outbox.pop(a, None)
        meas = measurements(sample, sc.thrust_coefficient, turrets)
        new_outbox, forces = {}, []
        for a in turrets:
            if a == dead or a not in agents:
                forces.append((0.0, 0.0))
                continue
            agent = agents[a]
            inbox = {j: outbox[j] for j in (*agent.neighbors, *heard.get(a, ())) if j in outbox}
            # The dead robot's turret idles, and its sensors still report it: whoever stands
            # for it feeds its (zero) force.
            kept = {j: meas[j] for j in agent.keeping} if agent.keeping else None
            message, est = agent.step(meas[a], inbox, kept)
            new_outbox[a] = message
            follower = followers[a].update(sample.stamp_ns, ref.velocity, ref.omega)
            forces.append(controllers[a].command(est, meas[a].velocity, follower, agent.neighbor_states(),
                                                 agent.team_split))
            if est is not None and k % 10 == 0:
                rec.estimates[a].append((t, est.mass, est.inertia, *est.z_c))
        outbox = new_outbox
        joints, _ = actuators.command(forces, sample.yaw)
        for idle in (dead, *(a for a in turrets if a not in agents)):
            if idle is not None:
                joints[idle - 1] = (0.0, 0.0)
        _record(rec, truth, ref, forces, plant.applied_forces(joints, truth["yaw"]))
        rec.modes.append(sum(c.mode == "track" for c in controllers.values()))
        plant.step(joints)
    rec.switched_at = {a: None if c.switched_at is None else started[a] + c.switched_at for a, c in controllers.items()}
    rec.stopped_at = {a: None if c.stopped_at is None else started[a] + c.stopped_at for a, c in controllers.items()}
    rec.counted = {a: c.n for a, c in controllers.items()}
    rec.saturated_fraction = actuators.saturated / max(1, actuators.commands)
    return rec


def at_rest_from(t, v_c, omega, speed: float = 0.002, rate: float = 0.002) -> float | None:
    """The time from which the load stays below speed (m/s) and rate (rad/s) to the end, None if
    it is moving at the end."""
    t, v, w = np.asarray(t, dtype=float), np.linalg.norm(np.asarray(v_c, dtype=float), axis=1), np.abs(np.asarray(omega))
    moving = np.nonzero((v > speed) | (w > rate))[0]
    if len(moving) and moving[-1] == len(t) - 1:
        return None
    return float(t[moving[-1] + 1]) if len(moving) else float(t[0])


def _record(rec: ClosedLoopRecord, truth, ref: Reference, asked, applied) -> None:
    rec.t.append(truth["t"])
    rec.v_c.append(truth["v_c"])
    rec.omega.append(truth["omega"])
    rec.reference.append((ref.velocity[0], ref.velocity[1], ref.omega))
    rec.force_error.append(math.hypot(sum(f[0] for f in applied) - sum(f[0] for f in asked),
                                      sum(f[1] for f in applied) - sum(f[1] for f in asked)))
    rec.torque_error.append(_torque_about_com(truth, applied) - _torque_about_com(truth, asked))


def law_friction(law, top: float, eps: float) -> tuple[float, float]:
    """The law's friction model (viscous b v + Coulomb c smooth_sign(v)) at its best fit, least
    squares on an even grid of speeds from 0 to top, to one degree of freedom of the plant's
    friction law: the true parameters of the law as written, where the plant's law is another."""
    speeds = np.linspace(0.0, top, 401)[1:]
    a = np.column_stack([speeds, np.tanh(speeds / eps)])
    b, c = np.linalg.lstsq(a, np.array([law.resist(float(v)) for v in speeds]), rcond=None)[0]
    return float(b), float(c)


def known_parameter_run(sc: Scenario, duration: float | None = None, control: ControlParams | None = None,
                        profile=None, limits: dict | None = None, friction: str = "law") -> ClosedLoopRecord:
    """The same law on a twin of the same plant, fed the truth: m, J, z_C, every z_i, v_C and
    omega; the same reference (as the robots receive it), observer, limits, thrust mismatch and
    sample-and-hold. friction "law": the law's own friction model at its true parameters
    (law_friction over 1.25 times the reference's speeds); "exact": the plant's own friction
    law cancelled exactly, which no model of the law's form can do (Stribeck's breakaway)."""
    if friction not in ("law", "exact"):
        raise ValueError(f"friction must be 'law' or 'exact', got {friction!r}")
    duration, control, profile, plant, actuators = _setup(sc, duration, control, profile, limits)
    n = sc.num_turrets
    follower = ReferenceFollower()
    exact = friction == "exact"
    if exact:
        control = replace(control, friction_compensation=False)
        fitted = ((0.0, 0.0), (0.0, 0.0))
    else:
        points = getattr(profile, "points", ((0.0, 0.3, 0.0, 0.5),))
        top_v = 1.25 * max(math.hypot(vx, vy) for _, vx, vy, _ in points) or 0.3
        top_w = 1.25 * max(abs(w) for *_, w in points) or 0.5
        fitted = (law_friction(sc.friction.translation, top_v, SPEED_EPS),
                  law_friction(sc.friction.rotation, top_w, RATE_EPS))
    law = AgentController(1, (), n, control)
    rec = ClosedLoopRecord()
    for _ in range(int(round(duration * sc.rate_hz)) + 1):
        truth = plant.truth()
        ref = profile(truth["t"])
        got = follower.update(plant.stamp_ns, ref.velocity, ref.omega)
        z_norm2 = sum(x * x + y * y for x, y in truth["z_i"])
        model = LoadModel(sc.mass, sc.inertia, truth["z_c"], (0.0, 0.0), z_norm2, truth["v_c"], truth["omega"],
                          *fitted)
        wrench = law.team_wrench(model, got, truth["t"])
        if exact:
            rx, ry, rt = plant.true_friction()
            wrench = (wrench[0] - rx, wrench[1] - ry, wrench[2] - rt)
        forces = [robot_force(replace(model, z_i=z), wrench, n) for z in truth["z_i"]]
        joints, _ = actuators.command(forces, truth["yaw"])
        _record(rec, truth, ref, forces, plant.applied_forces(joints, truth["yaw"]))
        plant.step(joints)
    rec.saturated_fraction = actuators.saturated / max(1, actuators.commands)
    return rec
