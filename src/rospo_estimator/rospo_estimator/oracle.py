"""The centralized oracle: what the measured signals allow, fitted in one batch by one computer.

It sees every robot's measured contact velocity and force at once and fits the same integrated
laws of motion as stages 9 and 11 in one batch least squares, with viscous and Coulomb
friction. The contact layout comes either from the same velocities the robots see (the
integrated relative velocities of a rigid body keep their lengths: `layout_from_velocities`),
which is the reference the decentralized estimate is held to, or from motion-capture positions,
which no robot sees (a stronger reference: what a tracked layout would add). Where the
decentralized estimate and the oracle are both off, the data (or the model) are the limit, not
the consensus.
"""
import math

import numpy as np

RATE_EPS, SPEED_EPS = 0.05, 0.02


def _window_rows(cum: np.ndarray, w: int) -> np.ndarray:
    """Integrals over [k-w, k] for every k >= w, from cumulative integrals (first row 0)."""
    return cum[w:] - cum[:-w]


def _cumulative(increments: np.ndarray) -> np.ndarray:
    return np.concatenate([np.zeros((1,) + increments.shape[1:]), np.cumsum(increments, axis=0)])


def layout_from_velocities(t: np.ndarray, v_i: np.ndarray) -> np.ndarray:
    """Contact positions (N, n, 2) up to one common translation, from velocities alone.

    p_i - p_0 = d_i + D_i(t), D_i the integral of v_i - v_0; on a rigid body |d_i + D_i(t)| is
    constant, so 2 d_i . D_i(t) + (|d_i|^2 - L_i^2) = -|D_i(t)|^2 is linear in d_i: one least
    squares per robot over the whole run (the load must turn)."""
    h = np.diff(t)[:, None, None]
    rel = v_i - v_i[:, :1]
    D = np.concatenate([np.zeros((1,) + rel.shape[1:]), np.cumsum(0.5 * h * (rel[1:] + rel[:-1]), axis=0)])
    p = D.copy()
    for i in range(1, v_i.shape[1]):
        phi = np.column_stack([2.0 * D[:, i, 0], 2.0 * D[:, i, 1], np.ones(len(t))])
        sol, *_ = np.linalg.lstsq(phi, -np.sum(D[:, i] ** 2, axis=1), rcond=None)
        p[:, i] += sol[:2]
    return p


def centralized_fit(t: np.ndarray, v_i: np.ndarray, f_i: np.ndarray, p_i: np.ndarray,
                    window: float = 1.5, mass_window: float = 3.0, start: float = 5.0) -> dict:
    """t (N,), v_i, f_i, p_i (N, n, 2), world frame. Forces are held from one sample to the next."""
    h = float(np.median(np.diff(t)))
    z = p_i - p_i.mean(axis=1, keepdims=True)
    dv = v_i - v_i.mean(axis=1, keepdims=True)
    omega = np.sum(z[..., 0] * dv[..., 1] - z[..., 1] * dv[..., 0], axis=1) / np.sum(z * z, axis=(1, 2))
    # Body rotation since the start: the angle that best turns the first contact layout onto each one.
    z0 = z[0]
    psi = np.unwrap(np.arctan2(np.sum(z0[:, 0] * z[..., 1] - z0[:, 1] * z[..., 0], axis=1),
                               np.sum(z0[:, 0] * z[..., 0] + z0[:, 1] * z[..., 1], axis=1)))
    force = f_i.sum(axis=1)
    eta = np.sum(z[..., 0] * f_i[..., 1] - z[..., 1] * f_i[..., 0], axis=1)
    # Over [k, k+1]: the force of k, the mean rotation of the interval.
    mid = 0.5 * (psi[:-1] + psi[1:])
    c, s = np.cos(mid), np.sin(mid)
    gx, gy = force[:-1, 1], -force[:-1, 0]
    body_g = np.stack([c * gx + s * gy, -s * gx + c * gy], axis=1)
    sign = np.tanh(omega / RATE_EPS)
    inc = np.column_stack([h * body_g, 0.5 * h * (omega[:-1] + omega[1:]), 0.5 * h * (sign[:-1] + sign[1:]),
                           h * eta[:-1]])
    w = max(1, int(round(window / h)))
    rows = _window_rows(_cumulative(inc), w)
    d_omega = omega[w:] - omega[:-w]
    keep = t[w:] >= t[0] + start
    phi = np.column_stack([d_omega, -rows[:, 0], -rows[:, 1], rows[:, 2], rows[:, 3]])[keep]
    theta, *_ = np.linalg.lstsq(phi, rows[:, 4][keep], rcond=None)
    inertia, cx, cy = theta[:3]
    cz, sz = np.cos(psi), np.sin(psi)
    z_c = np.stack([cz * cx - sz * cy, sz * cx + cz * cy], axis=1)
    # The mass: v_C = mean v_i - omega Q z_C (the z_i average to zero).
    v_c = v_i.mean(axis=1) - omega[:, None] * np.stack([-z_c[:, 1], z_c[:, 0]], axis=1)
    speed = np.linalg.norm(v_c, axis=1)
    unit = np.where(speed[:, None] > 0, v_c / np.maximum(speed, 1e-300)[:, None], 0.0)
    sv = np.tanh(speed / SPEED_EPS)[:, None] * unit
    inc = np.concatenate([h * force[:-1], 0.5 * h * (v_c[:-1] + v_c[1:]), 0.5 * h * (sv[:-1] + sv[1:])], axis=1)
    wm = max(1, int(round(mass_window / h)))
    rows = _window_rows(_cumulative(inc), wm)
    dvc = v_c[wm:] - v_c[:-wm]
    keep = t[wm:] >= t[0] + start
    phi = np.concatenate([np.column_stack([dvc[:, a], rows[:, 2 + a], rows[:, 4 + a]])[keep] for a in (0, 1)])
    y = np.concatenate([rows[:, a][keep] for a in (0, 1)])
    mtheta, *_ = np.linalg.lstsq(phi, y, rcond=None)
    return {"mass": float(mtheta[0]), "inertia": float(inertia), "z_c": z_c, "omega": omega,
            "friction": (float(mtheta[1]), float(mtheta[2])), "rotational_friction": (float(theta[3]), float(theta[4])),
            "condition": float(np.linalg.cond(phi / np.linalg.norm(phi, axis=0)))}


def oracle_errors(traj, last_third: bool = True, layout: str = "velocities") -> dict:
    """The oracle on a simulated Trajectory's measured signals, scored against its truth; the
    contact layout from the measured velocities (what the robots see) or from "mocap". One fit
    of the whole run: at every sample of the last third it knows the samples still to come."""
    from rospo_estimator.sim.platform import measured_forces
    m = traj.measured
    if layout not in ("velocities", "mocap"):
        raise ValueError(f"layout must be 'velocities' or 'mocap', got {layout!r}")
    p_i = m["p_i"] if layout == "mocap" else layout_from_velocities(traj.t, m["v_i"])
    fit = centralized_fit(traj.t, m["v_i"], measured_forces(traj), p_i)
    sc = traj.scenario
    n = len(traj.t)
    tail = slice(2 * n // 3 if last_third else 0, n)
    zc_err = np.linalg.norm(fit["z_c"][tail] - traj.z_c[tail], axis=1)
    return {"mass": abs(fit["mass"] / sc.mass - 1.0), "inertia": abs(fit["inertia"] / sc.inertia - 1.0),
            "z_c": float(math.sqrt(np.mean(zc_err ** 2)))}


def causal_oracle_errors(traj, points: int = 6) -> dict:
    """The oracle as the robots could run it: at `points` times through the last third, one
    fit of the samples up to then (layout too), scored at that time; the RMS over those
    times, as the robots' errors are (oracle_errors' single fit of the whole run sees the
    future, and its one value can fall near the truth by chance)."""
    from rospo_estimator.sim.platform import measured_forces
    m = traj.measured
    sc = traj.scenario
    f_i = measured_forces(traj)
    n = len(traj.t)
    errors: dict[str, list[float]] = {"mass": [], "inertia": [], "z_c": []}
    for k in np.linspace(2 * n // 3, n, points).astype(int):
        t = traj.t[:k]
        fit = centralized_fit(t, m["v_i"][:k], f_i[:k], layout_from_velocities(t, m["v_i"][:k]))
        errors["mass"].append(fit["mass"] / sc.mass - 1.0)
        errors["inertia"].append(fit["inertia"] / sc.inertia - 1.0)
        errors["z_c"].append(float(np.linalg.norm(fit["z_c"][-1] - traj.z_c[k - 1])))
    return {q: float(math.sqrt(np.mean(np.square(e)))) for q, e in errors.items()}
