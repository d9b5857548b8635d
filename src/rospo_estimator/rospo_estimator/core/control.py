"""The decentralized control law on the estimates (thesis 2.3, Petitti et al. 2016), per robot.

    f_i = (m/n) u_c + lambda z_i^perp,   lambda = (J u_w - z_C x (m u_c)) / sum_k |z_k|^2
    u_c = dv_d + k_v (v_d - v_C) - d_v,  u_w = dw_d + k_w (w_d - w) - d_w

v_C, w, d_v and d_w come from each robot's TwistObserver: the estimator's v_C and w carry the
motion capture's noise (on rospo_noisy 8.7 mm/s and 12 mrad/s RMS), which feedback passes into
the load; the observer predicts them with the accelerations the law asked for, corrects at its
own bandwidth, and d_v, d_w are the accelerations the prediction keeps missing (the friction
the estimator's model lacks, thrust mismatch), which the law cancels.

Sum over the team: sum f_i = m u_c (sum z_i = 0), and the torque about the CoM is J u_w. Where
the estimator found friction, its model (viscous plus Coulomb on v_C and w) is compensated:
m u_c becomes m u_c + b v_C + c sgn(v_C), J u_w likewise.

Before its estimates are converged a robot cannot justify the law (with a wrong m or J it is a
different controller, with a wrong z_C a wrong torque). rospo's choice: it *excites*, with a
pattern that needs no estimate at all, so that the estimator gets the data it needs:
- a couple on every edge (i, j): its two ends push opposite, first along a world direction
  that turns at the excitation rate (the forces cancel, the torque does not: it starts the
  load turning whatever the geometry), then along the ends' relative velocity, which keeps the
  turn's sense (the lengths need omega of one sign), regulated to a wobbling speed;
- a common push, the same force on every robot along a direction turning at another rate, so
  that the CoM accelerates (the mass and z_C need that);
- once the robot's z_i, omega and sum |z_k|^2 are known: the law's own structure with PIs in
  place of m and J, tracking an exciting twist like an operator's.
Every force is bounded by excite_max. Once every robot's m, J and z_C are flagged converged
(the estimator's converged bits, held 5 s, and min-flooded over the graph like the settling
count) all robots switch to the law, for good, with m, J and the friction as they were then.
Nothing here knows the geometry, the graph beyond the robot's edges, or n beyond num_agents
and the robots the estimator's totals count once one joins (team_size). A robot that joins
while the others track (wait_for_team) pushes nothing until every robot's estimates are
converged again, and until then the others keep the model of the team they were.

A death that cuts the graph in parts (the middle robot of a path) leaves the law without a
model: a part cannot know who still pushes in the others (a robot cut off alone has no rate
and pushes nothing), so its n, centroid and sum |z_k|^2 are wrong, and the load was driven
110 mm/s off its reference. The estimator says so (AgentEstimator.team_split: the robots its
consensus counts fall short of n). Once that has held for SPLIT_HOLD, the robot *stops* the
load, for good: it pushes against its own contact point's velocity, f_i = -k v_i, saturated.
Every such force takes energy out of the load whatever the geometry and whoever else pushes
so (sum f_i . v_i <= 0), so the load comes to rest on any team.
"""
import math
from dataclasses import dataclass, replace

from rospo_estimator.core.friction import RATE_EPS, SPEED_EPS, smooth_sign
from rospo_estimator.core.messages import Estimate
from rospo_estimator.core.planar import is_finite, rotate, velocity_at

EXCITE, TRACK, STOP = "excite", "track", "stop"
_NAN2 = (math.nan, math.nan)
SPLIT_HOLD = 0.5      # s the team must be found split before the robots stop the load
BRAKE_TIME = 1.0      # s: the brake's gain is m / (n BRAKE_TIME), the load's own time constant


@dataclass(frozen=True)
class ControlParams:
    gain_velocity: float = 2.0        # k_v, 1/s
    gain_rate: float = 4.0            # k_w, 1/s
    # The TwistObserver's bandwidths (rad/s; 0: feed the estimator's v_C or w back as it is,
    # with no disturbance estimate). A bias D the law's model misses (its friction fit's error)
    # leaves D (1 + 2b/k) / (2b + b^2 T) of steady error (k the law's gain, T
    # DISTURBANCE_MEMORY): D/12 for the rate at b = 2, D/16 at 2.5; the measurement's noise
    # passes up to b. Lab-noise family with friction (seeds 7000-7007), omega median at b = 2,
    # 2.5, 3, 4, 5: 1.25, 1.02, 0.99, 0.99, 1.00 mrad/s; on rospo_noisy 1.38-1.39 throughout,
    # where the known-parameter controller, fed the true rate, gains from it (1.00, 0.93,
    # 0.89 mrad/s). At 1.5 two of the family's runs went unstable (20 mrad/s). For v_C, 5 was
    # no better than 3.
    observer_velocity: float = 3.0
    observer_rate: float = 2.5
    # The excitation before convergence: couple force per edge end (N), common push (N), and
    # the rates at which their directions turn (rad/s), the couples' ramping up over
    # excite_ramp s. The speeds the excitation regulates to wobble by +-excite_wobble of
    # themselves over excite_period s (J needs d omega / dt, m needs d v / dt), and what it
    # feeds back is low-passed over excite_filter s. The defaults are what
    # closed_loop.excitation_for gives ROSPO (a tenth of a turret's 4 N for both, at most half).
    excite_squeeze: float = 0.4
    excite_push: float = 0.4
    excite_rate: float = 0.5
    excite_push_rate: float = -1.0
    excite_ramp: float = 8.0
    excite_wobble: float = 0.7
    excite_period: float = 6.0
    excite_filter: float = 0.5
    # Friction the user does not know may hold the load still, or nothing may slow it: each
    # robot regulates its couples so that its edges' ends part at excite_edge_speed (m/s), and
    # its push so that the centroid (once its own z_i is known) follows a circle in velocity
    # of radius excite_speed (m/s), turning at excite_push_rate,
    # never beyond excite_max (N, per robot: the platform's thrust budget).
    excite_speed: float = 0.3
    excite_edge_speed: float = 0.25
    excite_max: float = 2.0
    friction_compensation: bool = True
    # A robot that starts while the team may already be tracking (one that joins mid-run): it
    # pushes nothing until the team's estimates, its own included, are converged again (the
    # flooded count), then the law with the others; its excitation would be a disturbance to
    # their law, and it has no m or J of its own to push the law with.
    wait_for_team: bool = False

    def __post_init__(self):
        for name in ("gain_velocity", "gain_rate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        for name in ("excite_speed", "excite_edge_speed"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        for name in ("excite_squeeze", "excite_push", "excite_ramp", "observer_velocity", "observer_rate"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be at least 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class Reference:
    """A twist to track, world frame, with its derivatives (the feed-forward)."""
    velocity: tuple[float, float] = (0.0, 0.0)
    omega: float = 0.0
    acceleration: tuple[float, float] = (0.0, 0.0)
    angular_acceleration: float = 0.0


@dataclass(frozen=True)
class LoadModel:
    """What the law needs of the load and of this robot, in the world frame."""
    mass: float
    inertia: float
    z_c: tuple[float, float]
    z_i: tuple[float, float]
    z_norm2_sum: float
    v_c: tuple[float, float]
    omega: float
    friction: tuple[float, float] = (0.0, 0.0)              # viscous, Coulomb (translation)
    rotational_friction: tuple[float, float] = (0.0, 0.0)


def accelerations(model: LoadModel, ref: Reference, p: ControlParams,
                  disturbance: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> tuple[float, float, float]:
    """u_c (x, y) and u_w: the accelerations the law asks of the load."""
    return (ref.acceleration[0] + p.gain_velocity * (ref.velocity[0] - model.v_c[0]) - disturbance[0],
            ref.acceleration[1] + p.gain_velocity * (ref.velocity[1] - model.v_c[1]) - disturbance[1],
            ref.angular_acceleration + p.gain_rate * (ref.omega - model.omega) - disturbance[2])


def team_wrench(model: LoadModel, ref: Reference, p: ControlParams) -> tuple[float, float, float]:
    """The net force and the torque about the CoM the team must apply."""
    return wrench_for(model, accelerations(model, ref, p), p)


def wrench_for(model: LoadModel, u: tuple[float, float, float], p: ControlParams) -> tuple[float, float, float]:
    fx, fy, tq = model.mass * u[0], model.mass * u[1], model.inertia * u[2]
    if p.friction_compensation:
        fx, fy, tq = _add_friction(model, fx, fy, tq)
    return fx, fy, tq


def _add_friction(model: LoadModel, fx, fy, tq):
    """The estimator's friction model (mass_fit.py, rotation_fit.py), cancelled."""
    b, c = (0.0 if not math.isfinite(v) else v for v in model.friction)
    br, cr = (0.0 if not math.isfinite(v) else v for v in model.rotational_friction)
    vx, vy = model.v_c
    speed = math.hypot(vx, vy)
    k = c * smooth_sign(speed, SPEED_EPS) / speed if speed > 0.0 else 0.0
    return (fx + b * vx + k * vx, fy + b * vy + k * vy,
            tq + br * model.omega + cr * smooth_sign(model.omega, RATE_EPS))


def robot_force(model: LoadModel, wrench: tuple[float, float, float], n: int) -> tuple[float, float]:
    """f_i = F / n + lambda z_i^perp: robot i's share of the team wrench."""
    fx, fy, tq = wrench
    zcx, zcy = model.z_c
    lam = (tq - (zcx * fy - zcy * fx)) / model.z_norm2_sum
    zx, zy = model.z_i
    return (fx / n - lam * zy, fy / n + lam * zx)


def control_force(model: LoadModel, ref: Reference, p: ControlParams, n: int) -> tuple[float, float]:
    return robot_force(model, team_wrench(model, ref, p), n)


# How long the observer's disturbance remembers, s. The load follows the team's mean command,
# not any one robot's: each robot's d can find the team's common disturbance, but the robots'
# differences are unobservable to them, and left alone they persist. Robots that had drifted
# apart at the switch pushed a standing torque (omega 1.8 mrad/s off at constant velocity on
# rospo_ideal); forgotten over this time, they decay, at the cost of d / (b^2 T) of steady
# error where proportional feedback alone leaves d / k_v (b = 3 rad/s: 22 times less). On
# rospo_noisy over 2, 5, 20 and 60 s: omega 1.32, 1.39, 1.50, 1.56 mrad/s, v_C 1.6 mm/s.
DISTURBANCE_MEMORY = 5.0


class TwistObserver:
    """(v_C x, v_C y, w) for the law's feedback, and the accelerations the law's model misses.

    Per axis, x' = u + d, with u what the law asked for (its u_c or u_w, d taken out again),
    predicted over each sample and corrected by the measurement with the gains of a critically
    damped pair of poles at the bandwidth, so that the measurement's noise reaches the feedback
    only below it; d is forgotten over DISTURBANCE_MEMORY. Not predicted with the team's
    measured wrench (the consensus of stages 7-8), which is the better model on a small fast
    graph: the consensus lags on large slow ones, and the loop through it went unstable on a
    9-robot team at 50 Hz (v_C 32 mm/s off). A measurement may be of the previous update (the
    estimator's omega is the rate at the previous stamp): it corrects the state of then, which
    is then predicted on. d is held within `limit` (the thrust the team has, as an
    acceleration): a saturated actuator must not wind it up. When a robot dies, d takes up
    its share until the team finds it gone (four neighbor_timeouts), then forgets it: held there instead,
    the kill of an end robot on rospo_ideal left v_C 6.7 mm/s off, against 0.6 mm/s.
    A bandwidth of 0 passes the measurement through, no d."""

    def __init__(self, bandwidths: tuple[float, float, float]):
        self.bandwidths = bandwidths
        self.state: list[float] | None = None
        self.disturbance = [0.0, 0.0, 0.0]
        self._asked = [0.0, 0.0, 0.0]

    def update(self, axis: int, dt: float, measured: float, limit: float, late: bool = False) -> float:
        """The state of `axis` now; late: `measured` is of the previous update."""
        state = self.state
        b = self.bandwidths[axis]
        if not b > 0 or not math.isfinite(state[axis]):
            state[axis], self.disturbance[axis] = measured, 0.0
            return measured
        a = self._asked[axis]
        x, d = state[axis], self.disturbance[axis]
        if not late:
            x += dt * (a + d)
        r = measured - x
        x += min(1.0, 2.0 * b * dt) * r
        d = min(limit, max(-limit, d + b * b * dt * r - d * dt / DISTURBANCE_MEMORY))
        if late:
            x += dt * (a + d)
        state[axis], self.disturbance[axis] = x, d
        return x

    def asked(self, u) -> None:
        """What the law asked for in this sample (u_c, u_w, the disturbance taken out)."""
        self._asked = list(u)


class _SpeedRegulator:
    """A PI on a speed, in newtons: full `size` at standstill, integral over 2 s, within
    [low, high] (anti-windup by clamping)."""

    def __init__(self, size: float, target: float, low: float, high: float):
        self.kp = size / target
        self.integral = 0.0
        self.low, self.high = low, high

    def __call__(self, error: float, dt: float) -> float:
        self.integral = min(self.high, max(self.low, self.integral + 0.5 * self.kp * error * dt))
        return min(self.high, max(self.low, self.kp * error + self.integral))


class Excitation:
    """The estimate-free excitation of the module docstring; its phases advance with the stamps."""

    def __init__(self, agent_id: int, neighbors, p: ControlParams):
        self.signs = {j: 1.0 if agent_id < j else -1.0 for j in neighbors}
        self.p = p
        self._t = None
        self._spin = 0.0
        self._push = 0.0
        self._edges: dict[int, _SpeedRegulator] = {}
        self._track: _Tracking | None = None

    def force(self, t: float, velocity, neighbors: dict, degree: int):
        """neighbors: j -> (its degree, its newest velocity). Per edge, a couple: while the ends
        hardly move apart, along a world direction turning at excite_rate (it starts the load
        turning whatever the geometry); then along the ends' relative velocity, which keeps the
        turn's sense, regulated so that the ends part at excite_edge_speed (wobbling around it:
        J needs d omega / dt)."""
        p = self.p
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t
        ramp = min(1.0, t / p.excite_ramp) if p.excite_ramp > 0 else 1.0
        self._spin += p.excite_rate * ramp * dt
        self._push += p.excite_push_rate * dt
        target = p.excite_edge_speed * (1.0 + p.excite_wobble * math.sin(2.0 * math.pi * t / p.excite_period))
        fx = fy = 0.0
        for j, sign in self.signs.items():
            their_degree, theirs = neighbors.get(j, (degree, None))
            size = p.excite_squeeze / max(degree, their_degree)
            rel = None if theirs is None else (velocity[0] - theirs[0], velocity[1] - theirs[1])
            speed = math.hypot(*rel) if rel is not None else 0.0
            if speed < p.excite_edge_speed / 4.0 and j not in self._edges:
                a, ux, uy = size, sign * math.cos(self._spin), sign * math.sin(self._spin)
            elif speed > 0.0:
                pi = self._edges.get(j)
                if pi is None:
                    pi = self._edges[j] = _SpeedRegulator(size, p.excite_edge_speed, -p.excite_max, p.excite_max)
                    pi.integral = size
                a, ux, uy = pi(target - speed, dt), rel[0] / speed, rel[1] / speed
            else:
                continue
            fx, fy = fx + a * ux, fy + a * uy
        b = p.excite_push
        return (fx + b * math.cos(self._push), fy + b * math.sin(self._push))

    def tracking(self, t: float, velocity, omega: float, z_i, z_norm2_sum: float, n: int):
        """Once z_i, omega and sum |z_k|^2 are known: the law's own structure (F/n + lambda
        z_i^perp) with PIs in place of m and J, tracking an exciting twist like an operator's
        (velocity sines; omega keeps its sign, then swings through zero: J and the friction
        need both)."""
        p = self.p
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t
        if self._track is None:
            scale = math.sqrt(z_norm2_sum)
            self._track = _Tracking(t, math.copysign(1.0, omega or 1.0),
                                    _SpeedRegulator(n * p.excite_push, p.excite_speed, -n * p.excite_max, n * p.excite_max),
                                    _SpeedRegulator(n * p.excite_push, p.excite_speed, -n * p.excite_max, n * p.excite_max),
                                    _SpeedRegulator(p.excite_squeeze * scale, p.excite_rate,
                                                    -p.excite_max * scale, p.excite_max * scale))
        tr = self._track
        s = t - tr.start
        a, w1, w2 = p.excite_speed, 2 * math.pi / (0.8 * p.excite_period), 2 * math.pi / (1.2 * p.excite_period)
        ref_v = (a * math.sin(w1 * s), a * math.sin(w2 * s))
        r = p.excite_rate
        ref_w = tr.sign * r * ((1.0 + 0.375 * math.sin(2 * math.pi * s / 7.0)) if s < 20.0 else
                               math.cos(2 * math.pi * (s - 20.0) / 11.0) + 0.44 * math.sin(2 * math.pi * (s - 20.0) / 3.7))
        zx, zy = z_i
        vgx, vgy = velocity_at(velocity, omega, z_i)      # the centroid's velocity
        # Fed back low-passed (over excite_filter s) and gently: forces that follow the
        # velocity noise would correlate the fits' regressors with their noise.
        a_lp = min(1.0, dt / p.excite_filter) if p.excite_filter > 0 else 1.0
        lp = tr.filtered = (vgx, vgy, omega) if tr.filtered is None else tuple(
            f + a_lp * (x - f) for f, x in zip(tr.filtered, (vgx, vgy, omega)))
        force_x, force_y = tr.vx(ref_v[0] - lp[0], dt), tr.vy(ref_v[1] - lp[1], dt)
        lam = tr.w(ref_w - lp[2], dt) / z_norm2_sum
        return (force_x / n - lam * zy, force_y / n + lam * zx)


@dataclass
class _Tracking:
    start: float
    sign: float
    vx: "_SpeedRegulator"
    vy: "_SpeedRegulator"
    w: "_SpeedRegulator"
    filtered: tuple | None = None


class AgentController:
    """Robot i's force command at each of its samples: excite until converged, then the law."""

    def __init__(self, agent_id: int, neighbors, num_agents: int, params: ControlParams):
        self.agent_id = agent_id
        self.n = num_agents
        self.degree = len(tuple(neighbors))
        self.params = params
        self.excitation = Excitation(agent_id, tuple(neighbors), params)
        self.mode = EXCITE
        self.switched_at: float | None = None
        self._t0: int | None = None
        self._held: tuple | None = None    # m, J, friction at the switch
        self._z_c = _TurningHold()
        self._z_i = _TurningHold()
        self._last = (0.0, 0.0)
        self.pushing = num_agents        # robots still pushing, as far as this one knows
        self.observer = TwistObserver((params.observer_velocity, params.observer_velocity, params.observer_rate))
        self._observed_t = 0.0
        self._split_since: float | None = None
        self.stopped_at: float | None = None    # t the robot started stopping the load (STOP)
        self._z_norm2 = math.nan                # sum |z_k|^2 the law last used
        self._frozen: float | None = None       # ... held from a join while tracking, until the team converges
        self._unready_since_join = False

    def command(self, estimate: Estimate | None, velocity: tuple[float, float], ref: Reference,
                neighbors: dict | None = None, team_split: bool = False) -> tuple[float, float]:
        """The world force for this sample; estimate None (a rejected sample) holds the last one.
        team_split: the estimator's AgentEstimator.team_split at this sample."""
        if estimate is None:
            return self._last
        self._count_joined(estimate)
        if self._t0 is None:
            self._t0 = estimate.stamp_ns
        t = (estimate.stamp_ns - self._t0) * 1e-9
        if self.mode == TRACK:
            if not team_split:
                self._split_since = None
            elif self._split_since is None:
                self._split_since = t
            elif t - self._split_since >= SPLIT_HOLD:
                self.mode = STOP
                self.stopped_at = t
        if self.mode == STOP:
            self._last = self._brake(velocity)
            return self._last
        if self.mode == EXCITE and _ready(estimate, self.n):
            self.mode = TRACK
            self.switched_at = t
            # m, J and the friction are kept from now on: under the law's feedback the forces
            # follow the velocity noise, which would bias the fits' regressors (closed-loop
            # identification); z_C keeps coming from the estimator, which turns it with the load.
            self._held = (estimate.mass, estimate.inertia, estimate.friction, estimate.rotational_friction)
        if self.mode == EXCITE and self.params.wait_for_team:
            force = (0.0, 0.0)
        elif self.mode == EXCITE:
            e = estimate
            if math.isfinite(e.omega + e.z_i[0] + e.z_norm2_sum) and e.z_norm2_sum > 0:
                force = self.excitation.tracking(t, velocity, e.omega, e.z_i, e.z_norm2_sum, self.n)
            else:
                force = self.excitation.force(t, velocity, neighbors or {}, self.degree)
        else:
            model = self._model(estimate, velocity, t)
            force = (0.0, 0.0) if model is None else self._law(model, ref, t, velocity)
        if not is_finite(*force):
            return self._last       # never a NaN to the actuators (_model should leave none)
        self._last = force
        return force

    def _count_joined(self, e: Estimate) -> None:
        """A robot that joined pushes too, once the estimator's totals count it (team_size):
        the law's share F / n and n' after a death are then the team's, not the graph file's.
        While the team excites, at once. While it tracks, the joiner pushes nothing until the
        team's estimates are converged again (wait_for_team), and in between the estimator's
        z_i and z_C move to the new team's centroid once the joiner's kinematics settle, and
        sum |z_k|^2 goes through the consensus' transient (to -2659 m^2 at the join on
        rospo_ideal): so the law keeps the team it had, its model frozen (z_i and z_C held and
        turned by omega, sum |z_k|^2 as before the join), and takes the new team's once the
        flooded count says every robot's estimates are converged again."""
        size = e.team_size
        if size <= self.n:
            return
        if self.mode == TRACK:
            if self._frozen is None:
                self._frozen = self._z_norm2
                self._unready_since_join = False
            if not _ready(e, size):
                self._unready_since_join = True
                return
            if not self._unready_since_join:
                return         # the converged count of before the join, not yet reset
            self._frozen = None
        self.pushing += size - self.n
        self.n = size

    def _brake(self, velocity: tuple[float, float]) -> tuple[float, float]:
        """-k v_i within excite_max: its direction is kept, so it still takes energy out."""
        gain = self._held[0] / (self.n * BRAKE_TIME) if self._held else 0.0
        fx, fy = -gain * velocity[0], -gain * velocity[1]
        norm = math.hypot(fx, fy)
        top = self.params.excite_max
        return (fx * top / norm, fy * top / norm) if norm > top else (fx, fy)

    def _law(self, model: LoadModel, ref: Reference, t: float, velocity) -> tuple[float, float]:
        return robot_force(model, self.team_wrench(model, ref, t, velocity), self.pushing)

    def team_wrench(self, model: LoadModel, ref: Reference, t: float, own_velocity=None) -> tuple[float, float, float]:
        """The law's net force and torque about the CoM, on the observer's v_C and omega.
        own_velocity: this robot's measured velocity, given where model.omega is the
        estimator's, the rate at the previous stamp: v_C is then taken at the observer's omega
        of now (the estimator's, with that omega, was 1.2 mm/s off while the load spun up)."""
        p = self.params
        obs = self.observer
        if obs.state is None:
            obs.state = [*model.v_c, model.omega]
            self._observed_t = t
        dt = min(max(0.0, t - self._observed_t), 0.1)
        self._observed_t = t
        # As accelerations: the thrust the team has (excite_max each).
        a_max = self.pushing * p.excite_max / model.mass
        w_max = self.pushing * p.excite_max * math.sqrt(model.z_norm2_sum) / model.inertia
        w = obs.update(2, dt, model.omega, w_max, late=own_velocity is not None)
        v_c = model.v_c if own_velocity is None else \
            velocity_at(own_velocity, w, (model.z_i[0] + model.z_c[0], model.z_i[1] + model.z_c[1]))
        vx = obs.update(0, dt, v_c[0], a_max)
        vy = obs.update(1, dt, v_c[1], a_max)
        model = replace(model, v_c=(vx, vy), omega=w)
        u = accelerations(model, ref, p, obs.disturbance)
        obs.asked(u)
        return wrench_for(model, u, p)

    def _model(self, e: Estimate, velocity, t: float) -> LoadModel | None:
        """The estimates, the last converged m, J, z_C standing in where they went NaN (z_C
        turned on by omega since). While a join froze the model (_count_joined), the team of
        before: z_i and z_C held and turned, its sum |z_k|^2, v_C from this robot's velocity."""
        omega = e.omega
        frozen = self._frozen is not None
        z_norm2 = self._frozen if frozen else e.z_norm2_sum
        if not (math.isfinite(omega) and math.isfinite(z_norm2) and z_norm2 > 0 and self._held):
            return None
        z_c = self._z_c.update(_NAN2 if frozen else e.z_c, omega, t)
        # z_i goes unpublished for a while where the estimator cannot vouch for it (its spread,
        # an edge's sign lost over a gap): held as z_C is. Fed as NaN, it made the law's force
        # NaN (once in a live run).
        z_i = self._z_i.update(_NAN2 if frozen else e.z_i, omega, t)
        if z_c is None or z_i is None:
            return None
        v_c = e.v_c if not frozen and math.isfinite(e.v_c[0]) else \
            velocity_at(velocity, omega, (z_i[0] + z_c[0], z_i[1] + z_c[1]))
        mass, inertia, friction, rotational_friction = self._held
        if not frozen and e.departed:
            got = self._without(e, z_i, z_c, velocity, omega)
            if got is None:
                return None
            z_i, z_c, z_norm2, v_c = got
        elif not frozen:
            self._z_norm2 = z_norm2
        return LoadModel(mass, inertia, z_c, z_i, z_norm2, v_c, omega, friction, rotational_friction)

    def _without(self, e: Estimate, z_i, z_c, velocity, omega: float):
        """The law for the robots still pushing, once some are known gone (the estimator floods
        who and where): n' robots, z_i and z_C about their centroid, which is
        delta = -(sum of the gone robots' z) / n' from the old one, and sum |z_k|^2 over them.
        The estimator's z_i, z_C and sum |z_k|^2 stay about the old centroid of all n (a
        survivor stands in for each gone robot in the centroid's mean: agent.py, _custody)."""
        n_left = self.n - len(e.departed)
        self.pushing = n_left
        if n_left < 2:
            return None
        zi, zc, s = z_i, z_c, e.z_norm2_sum
        sx = sum(z[0] for z in e.departed.values())
        sy = sum(z[1] for z in e.departed.values())
        dx, dy = -sx / n_left, -sy / n_left
        s_left = s - sum(z[0] ** 2 + z[1] ** 2 for z in e.departed.values()) - n_left * (dx * dx + dy * dy)
        if not s_left > 0.0:
            # The consensus' sum of |z_k|^2 in a transient after the death, below the gone
            # robots' share (with four consensus stages it went so; the law took its root).
            return None
        v_c = velocity_at(velocity, omega, (zi[0] + zc[0], zi[1] + zc[1]))
        return (zi[0] - dx, zi[1] - dy), (zc[0] + dx, zc[1] + dy), s_left, v_c


class _TurningHold:
    """A vector that turns with the load (z_C, z_i, world frame), held where the estimator
    leaves it NaN and turned on by omega since."""

    def __init__(self):
        self.value: tuple[float, float] | None = None
        self._t = 0.0

    def update(self, value: tuple[float, float], omega: float, t: float) -> tuple[float, float] | None:
        if is_finite(*value):
            self.value, self._t = value, t
        elif self.value is not None:
            self.value, self._t = rotate(self.value, omega * (t - self._t)), t
        return self.value


def _ready(e: Estimate, n: int) -> bool:
    """Every robot's m, J and z_C converged, as far as the flooded count can tell: a count of
    n exceeds the graph's diameter, so no robot is still unconverged (the count includes this
    robot's own, which is 0 unless its converged bits are set)."""
    return (e.team_converged_age >= n and math.isfinite(e.z_norm2_sum) and math.isfinite(e.mass)
            and math.isfinite(e.inertia))


class ReferenceFollower:
    """A twist reference as the robots receive it (a TwistStamped stream), with the feed-forward
    by finite differences of consecutive samples: what a user publishes is enough."""

    def __init__(self):
        self._last: tuple[int, tuple[float, float], float] | None = None
        self.value = Reference()

    @property
    def newest_ns(self) -> int | None:
        """The stamp of the newest reference sample taken, None before the first."""
        return None if self._last is None else self._last[0]

    def update(self, stamp_ns: int, velocity: tuple[float, float], omega: float) -> Reference:
        last = self._last
        if last is not None and stamp_ns <= last[0]:
            return self.value
        acc, dom = (0.0, 0.0), 0.0
        if last is not None:
            dt = (stamp_ns - last[0]) * 1e-9
            acc = ((velocity[0] - last[1][0]) / dt, (velocity[1] - last[1][1]) / dt)
            dom = (omega - last[2]) / dt
        self._last = (stamp_ns, velocity, omega)
        self.value = Reference(velocity, omega, acc, dom)
        return self.value
