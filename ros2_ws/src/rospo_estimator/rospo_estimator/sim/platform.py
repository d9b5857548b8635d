"""Rigid planar load pushed by tilting-rotor turrets, with friction, an operator and sensor noise.

The operator tracks a twist reference with the control law of Petitti et al. (ICRA 2016),
knowing the true parameters and friction; it first keeps omega of one sign (the length
estimates need it), then varies net force and torque. Forces are held over each sample (the
actuators update at the sample rate) and the body is integrated with RK4 substeps.
"""
import math
from dataclasses import dataclass

import numpy as np

from ..core.friction import RATE_EPS, SPEED_EPS, smooth_sign
from .scenario import Scenario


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


def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def reference_twist(t: float, one_sign_until: float) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(v_d, v_d', omega_d, omega_d'): bounded, rich, one-signed omega first."""
    a, w1, w2 = 0.25, 2 * math.pi / 9.0, 2 * math.pi / 13.0
    v = np.array([a * math.sin(w1 * t), a * math.sin(w2 * t + 0.7)])
    dv = np.array([a * w1 * math.cos(w1 * t), a * w2 * math.cos(w2 * t + 0.7)])
    if t < one_sign_until:
        w3 = 2 * math.pi / 7.0
        om, dom = 0.8 + 0.3 * math.sin(w3 * t), 0.3 * w3 * math.cos(w3 * t)
    else:
        s = t - one_sign_until
        w4, w5 = 2 * math.pi / 11.0, 2 * math.pi / 3.7
        ramp = min(1.0, s / 2.0)
        om = 0.8 * math.cos(w4 * s) * 1.0 + 0.35 * math.sin(w5 * s) * ramp
        dom = -0.8 * w4 * math.sin(w4 * s) + 0.35 * w5 * math.cos(w5 * s) * ramp
    return v, dv, om, dom


class PlatformSimulator:
    def __init__(self, scenario: Scenario):
        self.sc = scenario
        self.body = np.array(scenario.turret_positions, dtype=float)   # (n, 2), relative to CoM
        self.centroid_body = self.body.mean(axis=0)                      # p_G - p_C in the body frame

    def _accel(self, state: np.ndarray, forces: np.ndarray) -> np.ndarray:
        sc, fr = self.sc, self.sc.friction
        _, _, yaw, vx, vy, om = state
        r = self.body @ _rot(yaw).T                          # p_i - p_C, world
        net = forces.sum(axis=0)
        torque = float(np.sum(r[:, 0] * forces[:, 1] - r[:, 1] * forces[:, 0]))
        speed = math.hypot(vx, vy)
        drag = -fr.viscous * np.array([vx, vy])
        if speed > 0.0:
            drag -= fr.coulomb * smooth_sign(speed, SPEED_EPS) * np.array([vx, vy]) / speed
        torque += -fr.rot_viscous * om - fr.rot_coulomb * smooth_sign(om, RATE_EPS)
        acc = (net + drag) / sc.mass
        return np.array([vx, vy, om, acc[0], acc[1], torque / sc.inertia])

    def _operator(self, t: float, state: np.ndarray) -> np.ndarray:
        sc, fr = self.sc, self.sc.friction
        _, _, yaw, vx, vy, om = state
        v = np.array([vx, vy])
        v_d, dv_d, om_d, dom_d = reference_twist(t, sc.one_sign_until)
        u_c = dv_d + 2.0 * (v_d - v)
        u_w = dom_d + 4.0 * (om_d - om)
        speed = math.hypot(vx, vy)
        comp = fr.viscous * v + (fr.coulomb * smooth_sign(speed, SPEED_EPS) * v / speed if speed > 0 else 0.0)
        comp_torque = fr.rot_viscous * om + fr.rot_coulomb * smooth_sign(om, RATE_EPS)
        rot = _rot(yaw)
        z = (self.body - self.centroid_body) @ rot.T          # z_i, world
        z_c = self.centroid_body @ rot.T                       # p_G - p_C, world
        net = sc.mass * u_c + comp
        torque = sc.inertia * u_w + comp_torque
        lam = (torque - (z_c[0] * net[1] - z_c[1] * net[0])) / float(np.sum(z * z))
        n = sc.num_turrets
        return net / n + lam * np.stack([-z[:, 1], z[:, 0]], axis=1)

    def run(self) -> Trajectory:
        sc = self.sc
        steps = int(round(sc.duration * sc.rate_hz)) + 1
        ts = 1.0 / sc.rate_hz
        h = ts / sc.substeps
        state = np.zeros(6)
        state[2] = 0.3                                   # initial yaw
        v_d, _, om_d, _ = reference_twist(0.0, sc.one_sign_until)
        state[3:5], state[5] = v_d, om_d
        out = {k: [] for k in ("p_c", "yaw", "v_c", "omega", "f_i")}
        for k in range(steps):
            t = k * ts
            forces = self._operator(t, state)
            for name, value in (("p_c", state[0:2].copy()), ("yaw", state[2]), ("v_c", state[3:5].copy()),
                                ("omega", state[5]), ("f_i", forces)):
                out[name].append(value)
            for _ in range(sc.substeps):
                k1 = self._accel(state, forces)
                k2 = self._accel(state + 0.5 * h * k1, forces)
                k3 = self._accel(state + 0.5 * h * k2, forces)
                k4 = self._accel(state + h * k3, forces)
                state = state + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        t = np.arange(steps) * ts
        yaw = np.array(out["yaw"])
        p_c, v_c, omega = np.array(out["p_c"]), np.array(out["v_c"]), np.array(out["omega"])
        f_i = np.array(out["f_i"])
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)     # (N, 2, 2)
        r = np.einsum("kab,nb->kna", rot, self.body)                          # p_i - p_C
        p_i = p_c[:, None, :] + r
        v_i = v_c[:, None, :] + omega[:, None, None] * np.stack([-r[..., 1], r[..., 0]], -1)
        z_c = np.einsum("kab,b->ka", rot, self.centroid_body)
        z_i = r - z_c[:, None, :]
        body_force = np.einsum("kba,knb->kna", rot, f_i)                     # R^T f
        rotor = np.sqrt(np.linalg.norm(body_force, axis=2) / sc.thrust_coefficient)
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
    """World forces from the noisy rotor speeds, servo angles and yaw, as the bridge computes them."""
    m = traj.measured
    mag = traj.scenario.thrust_coefficient * m["rotor_speed"] ** 2
    ang = m["servo"] + m["yaw"][:, None]
    return np.stack([mag * np.cos(ang), mag * np.sin(ang)], -1)
