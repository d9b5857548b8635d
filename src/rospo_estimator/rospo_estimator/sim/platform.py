"""Rigid planar load pushed by tilting-rotor turrets, with friction, an operator and sensor noise.

The operator tracks a twist reference (`operator.py`) with the control law of Petitti et al.
(ICRA 2016), knowing the true parameters and friction, plus internal forces that cancel in the
net force and torque. Forces are held over each sample (the actuators update at the sample rate)
and the body is integrated with RK4 substeps of at most 1 ms. Nothing here is shared with the
estimator: the friction laws are the simulator's own (`friction_laws.py`), and the measurements
carry effects the estimator does not model (per-rotor thrust calibration errors).
"""
import math
import random
from dataclasses import dataclass

import numpy as np

from rospo_estimator.sim.operator import Reference
from rospo_estimator.sim.scenario import Scenario

MAX_SUBSTEP = 1e-3     # s


@dataclass
class Trajectory:
    """Truth and measurements per sample; arrays indexed [sample, turret, axis]."""
    scenario: Scenario
    t: np.ndarray              # s
    p_c: np.ndarray            # (N, 2) CoM position, world
    yaw: np.ndarray            # (N,)
    v_c: np.ndarray            # (N, 2)
    omega: np.ndarray          # (N,)
    p_i: np.ndarray            # (N, n, 2) contact points, world
    v_i: np.ndarray            # (N, n, 2)
    f_i: np.ndarray            # (N, n, 2) applied forces, world
    z_i: np.ndarray            # (N, n, 2) p_i - p_G
    z_c: np.ndarray            # (N, 2) p_G - p_C
    rotor_speed: np.ndarray    # (N, n) rad/s, true
    servo: np.ndarray          # (N, n) rad, true, platform frame
    measured: dict             # noisy copies: the keys of _measure

    @property
    def stamps_ns(self) -> np.ndarray:
        return np.round(self.t * 1e9).astype(np.int64)


class PlatformSimulator:
    def __init__(self, scenario: Scenario):
        self.sc = scenario
        self.body = [tuple(map(float, p)) for p in scenario.turret_positions]   # relative to the CoM
        n = len(self.body)
        self.centroid_body = (sum(p[0] for p in self.body) / n, sum(p[1] for p in self.body) / n)
        self.z_body = [(p[0] - self.centroid_body[0], p[1] - self.centroid_body[1]) for p in self.body]
        self.z_norm2 = sum(x * x + y * y for x, y in self.z_body)
        rng = random.Random(scenario.seed * 7919 + 17)
        mismatch = scenario.noise.thrust_mismatch
        self.thrust_true = [scenario.thrust_coefficient * (1.0 + (rng.gauss(0.0, mismatch) if mismatch else 0.0))
                            for _ in self.body]
        op = scenario.operator
        self._internal = [(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.05, 0.3), rng.uniform(0, 6.3))
                          for _ in range(2 * n)] if op.internal else []
        self.reference = Reference(op, scenario.duration)
        self._arrivals = {int(i): float(at) for i, at in scenario.arrivals}

    # -- physics ------------------------------------------------------------------------------
    def _friction(self, vx: float, vy: float, om: float) -> tuple[float, float, float]:
        """Friction force (x, y) and torque, opposing the motion."""
        fr = self.sc.friction
        speed = math.hypot(vx, vy)
        fx = fy = 0.0
        if speed > 0.0:
            mag = fr.translation.resist(speed)
            fx, fy = -mag * vx / speed, -mag * vy / speed
        return fx, fy, -fr.rotation.resist(om)

    def _deriv(self, state, net, a_cross, b_dot):
        _, _, yaw, vx, vy, om = state
        c, s = math.cos(yaw), math.sin(yaw)
        fx, fy, tq = self._friction(vx, vy, om)
        torque = c * a_cross - s * b_dot + tq          # sum (R b_i) x f_i, plus friction
        return (vx, vy, om, (net[0] + fx) / self.sc.mass, (net[1] + fy) / self.sc.mass, torque / self.sc.inertia)

    # -- the operator -------------------------------------------------------------------------
    def _forces(self, t: float, state) -> list[tuple[float, float]]:
        sc = self.sc
        _, _, yaw, vx, vy, om = state
        (vdx, vdy), (dvx, dvy), om_d, dom_d = self.reference(t)
        ucx, ucy = dvx + 2.0 * (vdx - vx), dvy + 2.0 * (vdy - vy)
        u_w = dom_d + 4.0 * (om_d - om)
        fx, fy, tq = self._friction(vx, vy, om)
        net = (sc.mass * ucx - fx, sc.mass * ucy - fy)
        torque = sc.inertia * u_w - tq
        c, s = math.cos(yaw), math.sin(yaw)
        (gx, gy), z_body, z_norm2, n = self._pushing(t)
        zcx, zcy = c * gx - s * gy, s * gx + c * gy            # p_G - p_C, world
        lam = (torque - (zcx * net[1] - zcy * net[0])) / z_norm2
        out = []
        for z in z_body:
            if z is None:                                      # not at the load yet
                out.append((0.0, 0.0))
                continue
            zx, zy = c * z[0] - s * z[1], s * z[0] + c * z[1]
            out.append((net[0] / n - lam * zy, net[1] / n + lam * zx))
        if self._internal and n == len(self.body):
            out = self._add_internal(t, out, c, s)
        return out

    def _pushing(self, t: float):
        """The turrets at the load by time t (see Scenario.arrivals), among which the operator's
        wrench is shared least-norm: their centroid less the CoM (body frame), each turret's
        offset from it (None for one not there yet), the sum of their squares, how many."""
        if not (self._arrivals and any(t < at for at in self._arrivals.values())):
            return self.centroid_body, self.z_body, self.z_norm2, len(self.body)
        here = [i for i in range(len(self.body)) if t >= self._arrivals.get(i + 1, 0.0)]
        gx = sum(self.body[i][0] for i in here) / len(here)
        gy = sum(self.body[i][1] for i in here) / len(here)
        z_body = [(bx - gx, by - gy) if i in here else None for i, (bx, by) in enumerate(self.body)]
        norm2 = sum(z[0] * z[0] + z[1] * z[1] for z in z_body if z is not None)
        return (gx, gy), z_body, norm2, len(here)

    def _add_internal(self, t, forces, c, s):
        """Squeeze forces: any pattern with zero sum and zero torque about the CoM."""
        amp = self.sc.operator.internal
        n = len(forces)
        g = []
        for i in range(n):
            ax, ay, f, ph = self._internal[2 * i]
            g.append((amp * ax * math.sin(2 * math.pi * f * t + ph), amp * ay * math.cos(2 * math.pi * f * t + ph)))
        mx, my = sum(x for x, _ in g) / n, sum(y for _, y in g) / n
        g = [(x - mx, y - my) for x, y in g]
        zs = [(c * bx - s * by, s * bx + c * by) for bx, by in self.z_body]
        gx, gy = self.centroid_body
        rs = [(zx + c * gx - s * gy, zy + s * gx + c * gy) for zx, zy in zs]
        torque = sum(rx * y - ry * x for (rx, ry), (x, y) in zip(rs, g))
        mu = torque / self.z_norm2
        return [(fx + x + mu * zy, fy + y - mu * zx) for (fx, fy), (x, y), (zx, zy) in zip(forces, g, zs)]

    # -- the run ------------------------------------------------------------------------------
    def advance(self, state, forces, ts: float):
        """The state (x, y, yaw, vx, vy, omega) after ts s of world forces held at the contacts."""
        sub = max(1, math.ceil(ts / MAX_SUBSTEP - 1e-9))
        h = ts / sub
        net = (sum(f[0] for f in forces), sum(f[1] for f in forces))
        # Torque of the held forces about the CoM, for any yaw: c * A - s * B.
        a_cross = sum(bx * fy - by * fx for (bx, by), (fx, fy) in zip(self.body, forces))
        b_dot = sum(bx * fx + by * fy for (bx, by), (fx, fy) in zip(self.body, forces))
        for _ in range(sub):
            k1 = self._deriv(state, net, a_cross, b_dot)
            k2 = self._deriv(tuple(x + 0.5 * h * d for x, d in zip(state, k1)), net, a_cross, b_dot)
            k3 = self._deriv(tuple(x + 0.5 * h * d for x, d in zip(state, k2)), net, a_cross, b_dot)
            k4 = self._deriv(tuple(x + h * d for x, d in zip(state, k3)), net, a_cross, b_dot)
            state = tuple(x + (h / 6.0) * (a + 2 * b + 2 * c + d) for x, a, b, c, d in zip(state, k1, k2, k3, k4))
        return state

    def run(self) -> Trajectory:
        sc = self.sc
        steps = int(round(sc.duration * sc.rate_hz)) + 1
        ts = 1.0 / sc.rate_hz
        v_d, _, om_d, _ = self.reference(0.0)
        state = (0.0, 0.0, 0.3, v_d[0], v_d[1], om_d)          # initial yaw 0.3 rad
        p_c, yaw, v_c, omega, f_i = [], [], [], [], []
        for k in range(steps):
            forces = self._forces(k * ts, state)
            p_c.append(state[0:2])
            yaw.append(state[2])
            v_c.append(state[3:5])
            omega.append(state[5])
            f_i.append(forces)
            state = self.advance(state, forces, ts)
        return self._trajectory(np.arange(steps) * ts, np.array(p_c), np.array(yaw), np.array(v_c),
                                np.array(omega), np.array(f_i))

    def _trajectory(self, t, p_c, yaw, v_c, omega, f_i) -> Trajectory:
        sc = self.sc
        body = np.array(self.body)
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)     # (N, 2, 2)
        r = np.einsum("kab,nb->kna", rot, body)                               # p_i - p_C
        p_i = p_c[:, None, :] + r
        v_i = v_c[:, None, :] + omega[:, None, None] * np.stack([-r[..., 1], r[..., 0]], -1)
        z_c = np.einsum("kab,b->ka", rot, np.array(self.centroid_body))
        z_i = r - z_c[:, None, :]
        body_force = np.einsum("kba,knb->kna", rot, f_i)                     # R^T f
        rotor = np.sqrt(np.linalg.norm(body_force, axis=2) / np.array(self.thrust_true)[None, :])
        servo = np.arctan2(body_force[..., 1], body_force[..., 0])
        traj = Trajectory(sc, t, p_c, yaw, v_c, omega, p_i, v_i, f_i, z_i, z_c, rotor, servo, {})
        traj.measured = _measure(traj, np.random.default_rng(sc.seed))
        return traj


def _measure(traj: Trajectory, rng: np.random.Generator) -> dict:
    nz = traj.scenario.noise

    def noisy(x, sigma):
        return x + rng.normal(0.0, sigma, np.shape(x)) if sigma else np.array(x, dtype=float)

    return {
        "p_c": noisy(traj.p_c, nz.position),
        "yaw": noisy(traj.yaw, nz.yaw),
        "v_c": noisy(traj.v_c, nz.platform_velocity),
        "omega": noisy(traj.omega, nz.platform_rate),
        "p_i": noisy(traj.p_i, nz.position),
        "v_i": noisy(traj.v_i, nz.turret_velocity),
        "rotor_speed": traj.rotor_speed * (1.0 + (rng.normal(0.0, nz.rotor_relative, traj.rotor_speed.shape)
                                                  if nz.rotor_relative else 0.0)),
        "servo": noisy(traj.servo, nz.servo),
    }


def measured_forces(traj: Trajectory) -> np.ndarray:
    """World forces from the noisy rotor speeds, servo angles and yaw, as the bridge computes them
    (with the platform file's thrust coefficient, not the rotors' true ones)."""
    m = traj.measured
    mag = traj.scenario.thrust_coefficient * m["rotor_speed"] ** 2
    ang = m["servo"] + m["yaw"][:, None]
    return np.stack([mag * np.cos(ang), mag * np.sin(ang)], -1)
