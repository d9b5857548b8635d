"""Accuracy of a run against a reference: final and RMS error over the last third, time to converge."""
import math
from dataclasses import dataclass

import numpy as np

from rospo_estimator.core.messages import Estimate

# A quantity has converged once its error stays inside this band to the end of the run.
BANDS = {"mass": 0.05, "inertia": 0.05, "z_c": 0.02, "z_i": 0.02, "omega": 0.05, "v_c": 0.05}
RELATIVE = {"mass", "inertia"}


@dataclass
class Reference:
    """What the estimates are compared with, per sample (truth, or thesis section 3.4 references)."""
    t: np.ndarray                  # s, one row per sample
    mass: float
    inertia: float
    z_c: np.ndarray                # (N, 2)
    z_i: dict[int, np.ndarray]     # agent -> (N, 2)
    omega: np.ndarray              # (N,)
    v_c: np.ndarray                # (N, 2)


def estimate_arrays(estimates: list[Estimate | None]) -> dict[str, np.ndarray]:
    """Columns of one agent's estimates (rows of NaN where a sample produced none)."""
    nan2 = (math.nan, math.nan)
    return {
        "mass": np.array([e.mass if e else math.nan for e in estimates]),
        "inertia": np.array([e.inertia if e else math.nan for e in estimates]),
        "z_c": np.array([e.z_c if e else nan2 for e in estimates]),
        "z_i": np.array([e.z_i if e else nan2 for e in estimates]),
        "omega": np.array([e.omega if e else math.nan for e in estimates]),
        "v_c": np.array([e.v_c if e else nan2 for e in estimates]),
        "mass_std": np.array([e.mass_std if e else math.nan for e in estimates]),
        "inertia_std": np.array([e.inertia_std if e else math.nan for e in estimates]),
        "z_c_std": np.array([e.z_c_std if e else math.nan for e in estimates]),
    }


def _errors(name: str, est: np.ndarray, ref) -> np.ndarray:
    if name in RELATIVE:
        return np.abs(est / ref - 1.0)
    diff = est - ref
    return np.linalg.norm(diff, axis=1) if diff.ndim == 2 else np.abs(diff)


def agent_metrics(columns: dict[str, np.ndarray], ref: Reference, agent: int) -> dict[str, dict]:
    n = len(ref.t)
    tail = slice(2 * n // 3, n)
    targets = {"mass": ref.mass, "inertia": ref.inertia, "z_c": ref.z_c, "z_i": ref.z_i[agent],
               "omega": ref.omega, "v_c": ref.v_c}
    out = {}
    for name, target in targets.items():
        err = _errors(name, columns[name], target)
        tail_err = err[tail]
        finite = tail_err[np.isfinite(tail_err)]
        last = columns[name][-1]
        outside = ~(err <= BANDS[name])                 # NaN counts as outside
        idx = np.nonzero(outside)[0]
        converge = None if outside[-1] else float(ref.t[idx[-1] + 1] if idx.size else ref.t[0])
        out[name] = {
            "final": np.asarray(last).tolist(),
            "final_error": float(err[-1]),
            "rms_error_last_third": float(np.sqrt(np.mean(finite ** 2))) if finite.size else math.nan,
            "valid_fraction_last_third": float(finite.size / max(1, tail_err.size)),
            "converged_at_s": converge,
            "relative": name in RELATIVE,
        }
    return out


def spread(per_agent: dict[int, dict[str, np.ndarray]], name: str) -> float:
    """Largest distance between two agents' final values of one quantity."""
    finals = [np.atleast_1d(cols[name][-1]) for cols in per_agent.values()]
    return float(max(np.linalg.norm(a - b) for a in finals for b in finals))
