"""One family member through the in-process network (lockstep semantics) and the oracle, scored.

Errors are relative for m and J and in metres for z_C, so that an estimate of zero (or of the
initial guess) fails. A number published NaN counts as not ready, never as right.
"""
import math

import numpy as np

from rospo_estimator.core.graph import Graph
from rospo_estimator.core.messages import CONVERGED_INERTIA, CONVERGED_MASS, CONVERGED_Z_C
from rospo_estimator.core.network import NetworkRunner
from rospo_estimator.core.params import EstimatorParams
from rospo_estimator.evaluation import BANDS
from rospo_estimator.oracle import causal_oracle_errors, oracle_errors
from rospo_estimator.sim.inputs import agent_samples
from rospo_estimator.sim.platform import PlatformSimulator
from rospo_estimator.sim.scenario import Scenario

# (mass, inertia, z_C) targets per noise class: noise-free 1 %, 1 %, 5 mm; lab (and heavy) the
# lab-noise bands of the live scorer, 5 %, 5 %, 2 cm.
LAB = (BANDS["mass"], BANDS["inertia"], BANDS["z_c"])
TARGETS = {"none": (0.01, 0.01, 0.005), "lab": LAB, "heavy": LAB}
WRONG = LAB                         # a converged flag, or a value at all, off by more is a false claim
DIVERGED = 0.5                      # relative (m, J) error, or |z_C| error / max(|z_C|, 5 cm)


def judge(sc: Scenario, **params) -> dict:
    traj = PlatformSimulator(sc).run()
    n = sc.num_turrets
    graph = Graph.build(range(1, n + 1), sc.edges)
    net = NetworkRunner(graph, EstimatorParams(num_agents=n, sample_time=1.0 / sc.rate_hz, **params))
    N = len(traj.t)
    mass = np.full((N, n), math.nan)
    inertia = np.full((N, n), math.nan)
    z_c = np.full((N, n, 2), math.nan)
    conv = np.zeros((N, n), dtype=np.int64)
    std = np.full((N, n, 3), math.nan)
    for k, sample in enumerate(agent_samples(traj)):
        for a, e in net.step(sample).items():
            mass[k, a - 1], inertia[k, a - 1], z_c[k, a - 1], conv[k, a - 1] = e.mass, e.inertia, e.z_c, e.converged
            std[k, a - 1] = e.mass_std / sc.mass, e.inertia_std / sc.inertia, e.z_c_std
    errors = {"mass": np.abs(mass / sc.mass - 1.0), "inertia": np.abs(inertia / sc.inertia - 1.0),
              "z_c": np.linalg.norm(z_c - traj.z_c[:, None, :], axis=2)}
    bits = {"mass": CONVERGED_MASS, "inertia": CONVERGED_INERTIA, "z_c": CONVERGED_Z_C}
    tail = slice(2 * N // 3, N)
    out = {"name": sc.name, "seed": sc.seed, "n": n, "rate_hz": sc.rate_hz, "graph": sc.graph_kind,
           "noise": sc.noise_class, "friction": sc.friction.label, "operator": sc.operator.style,
           "mass_kg": sc.mass, "com_offset_m": sc.com_offset, "oracle": oracle_errors(traj),
           "oracle_mocap": oracle_errors(traj, layout="mocap"), "oracle_causal": causal_oracle_errors(traj)}
    target = TARGETS[sc.noise_class]
    for i, (q, (err, tgt, wrong)) in enumerate(zip(("mass", "inertia", "z_c"), zip(errors.values(), target, WRONG))):
        t_err = err[tail]
        rms = np.sqrt(np.nanmean(t_err ** 2, axis=0)) if np.isfinite(t_err).any() else np.full(n, math.nan)
        flagged = (conv & bits[q]) != 0
        scale = 1.0 if q != "z_c" else max(sc.com_offset, 0.05)
        inside = np.isfinite(err) & (err <= tgt)
        out[q] = {
            "rms_last_third": float(np.max(rms)) if np.all(np.isfinite(rms)) else math.nan,   # worst agent
            "max_last_third": float(np.nanmax(t_err)) if np.isfinite(t_err).any() else math.nan,
            "final": float(np.max(err[-1])),
            "ready_last_third": float(np.mean(np.isfinite(t_err))),
            "converged_last_third": float(np.mean(flagged[tail])),
            "converged_wrong": int(np.sum(flagged & ~(err <= wrong))),
            # A number is a claim: values published (not NaN) off by more than the lab targets.
            "published_wrong": int(np.sum(np.isfinite(err) & (err > wrong))),
            # ... and of those, off by more than three of their own standard deviations too.
            "published_overconfident": int(np.sum(np.isfinite(err) & (err > wrong) & (err > 3.0 * std[..., i]))),
            # How honest the std is: the median of |error| / std over the values published in
            # the last third (about 0.67 for a calibrated Gaussian std; far below, pessimistic).
            "error_per_std": _median_ratio(t_err, std[tail][..., i]),
            "diverged": bool(np.nanmax(t_err, initial=0.0) / scale > DIVERGED),
            "settle_s": _settle_time(inside, traj.t),
            "within_target": bool(np.all(np.isfinite(rms)) and np.max(rms) <= tgt),
        }
    return out


def _median_ratio(err: np.ndarray, std: np.ndarray) -> float:
    ok = np.isfinite(err) & np.isfinite(std) & (std > 0)
    return float(np.median(err[ok] / std[ok])) if ok.any() else math.nan


def _settle_time(inside: np.ndarray, t: np.ndarray) -> float:
    """First time after which every agent stays inside the target to the end (NaN: never)."""
    ok_all = inside.all(axis=1)
    if not ok_all[-1]:
        return math.nan
    outside = np.nonzero(~ok_all)[0]
    return float(t[outside[-1] + 1] if outside.size else t[0])
