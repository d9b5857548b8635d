"""A run's metrics computed sample by sample, so that memory stays flat in the run's length.

The same figures as evaluation.agent_metrics (final error, RMS over the last third, valid
fraction, time to converge) from running sums, and every k-th sample kept for the plots.
The number of samples must be known before the first one (a bag's metadata says it).
"""
import math
from dataclasses import dataclass

import numpy as np

from rospo_estimator.core.messages import Estimate
from rospo_estimator.evaluation import BANDS, RELATIVE, Reference

QUANTITIES = ("mass", "inertia", "z_c", "z_i", "omega", "v_c")
VECTORS = ("z_c", "z_i", "v_c")
NAN2 = (math.nan, math.nan)


@dataclass
class ReferenceRow:
    """What one sample's estimates are compared with."""
    z_c: tuple[float, float]
    z_i: dict[int, tuple[float, float]]
    omega: float
    v_c: tuple[float, float]


class _Quantity:
    """One agent's one quantity: the last value and error, sums over the last third, and when
    the error last left its band."""

    def __init__(self, name: str):
        self.name = name
        self.band = BANDS[name]
        self.last = None
        self.last_error = math.nan
        self.tail_sum2 = 0.0
        self.tail_finite = 0
        self.tail_count = 0
        self.outside_at_end = True
        self.ever_outside = False
        self.inside_since: float | None = None
        self.published = 0                          # samples with a value (not NaN), whole run
        self.worst = (math.nan, math.nan)           # (largest error of a published value, at t)
        self.beyond_band = 0                        # published values off by more than the band

    def add(self, t: float, value, error: float, in_tail: bool) -> None:
        self.last, self.last_error = value, error
        if in_tail:
            self.tail_count += 1
        if math.isfinite(error):
            self.published += 1
            if not error <= self.worst[0]:          # true while worst is NaN
                self.worst = (error, t)
            if error > self.band:
                self.beyond_band += 1
            if in_tail:
                self.tail_finite += 1
                self.tail_sum2 += error * error
        if error <= self.band:
            if self.outside_at_end:              # true before the first sample too
                self.inside_since = t
            self.outside_at_end = False
        else:                                       # NaN counts as outside
            self.outside_at_end = True
            self.ever_outside = True

    def published_result(self, samples: int, t0: float) -> dict:
        """What was published at all, over the whole run: a number is a claim."""
        return {"fraction": self.published / max(1, samples), "worst_error": self.worst[0],
                "worst_at_s": self.worst[1] - t0 if self.published else math.nan,
                "beyond_lab_target": self.beyond_band}

    def result(self, t0: float) -> dict:
        converge = None if self.outside_at_end else (self.inside_since if self.ever_outside else t0)
        return {
            "final": np.asarray(self.last).tolist(),
            "final_error": float(self.last_error),
            "rms_error_last_third": math.sqrt(self.tail_sum2 / self.tail_finite) if self.tail_finite else math.nan,
            "valid_fraction_last_third": self.tail_finite / max(1, self.tail_count),
            "converged_at_s": converge,
            "relative": self.name in RELATIVE,
        }


def _error(name: str, value, target) -> float:
    if name in RELATIVE:
        return abs(value / target - 1.0)
    if name in VECTORS:
        return math.hypot(value[0] - target[0], value[1] - target[1])
    return abs(value - target)


class RunScorer:
    def __init__(self, agents, total_samples: int, mass: float, inertia: float, plot_points: int = 3000):
        self.agents = sorted(agents)
        self.total = max(1, total_samples)
        self.mass, self.inertia = mass, inertia
        self.tail_from = 2 * self.total // 3
        self.every = max(1, math.ceil(self.total / plot_points))
        self.count = 0
        self.t0: float | None = None
        self._q = {a: {name: _Quantity(name) for name in QUANTITIES} for a in self.agents}
        self._plot_t: list[float] = []
        self._plot_ref: list[ReferenceRow] = []
        self._plot_est: list[dict[int, Estimate | None]] = []

    def add(self, t: float, estimates: dict[int, "Estimate | None"], ref: ReferenceRow) -> None:
        """The estimates of one sample (None where an agent published none), in sample order."""
        k = self.count
        self.count += 1
        if self.t0 is None:
            self.t0 = t
        in_tail = k >= self.tail_from
        targets = {"mass": self.mass, "inertia": self.inertia, "z_c": ref.z_c, "omega": ref.omega, "v_c": ref.v_c}
        for a in self.agents:
            e = estimates.get(a)
            for name, q in self._q[a].items():
                value = getattr(e, name) if e is not None else (NAN2 if name in VECTORS else math.nan)
                target = ref.z_i[a] if name == "z_i" else targets[name]
                q.add(t, value, _error(name, value, target), in_tail)
        if k % self.every == 0 or k == self.total - 1:
            self._keep(t, estimates, ref)

    def _keep(self, t, estimates, ref) -> None:
        self._plot_t.append(t)
        self._plot_ref.append(ref)
        self._plot_est.append(dict(estimates))

    def metrics(self) -> dict:
        from rospo_estimator.evaluation import spread
        t0 = self.t0 if self.t0 is not None else 0.0
        finals = {a: {name: np.atleast_1d(np.asarray(self._q[a][name].last, dtype=float))[None, :]
                      for name in ("mass", "inertia", "z_c")} for a in self.agents}
        return {"agents": {str(a): {name: q.result(t0) for name, q in self._q[a].items()} for a in self.agents},
                "spread": {name: spread(finals, name) for name in ("mass", "inertia", "z_c")},
                "reference": {"mass": self.mass, "inertia": self.inertia},
                "samples": self.count,
                # Per agent, m, J, z_C: the share of samples with a value, the largest error of
                # any value published (and when), how many were off by more than the lab
                # targets (5 %, 5 %, 2 cm). NaN is "not ready"; a number is a claim.
                "published": {str(a): {name: self._q[a][name].published_result(self.count, t0)
                                       for name in ("mass", "inertia", "z_c")} for a in self.agents}}

    def plot_data(self) -> tuple[dict[int, dict[str, np.ndarray]], Reference]:
        """The kept samples as evaluation.estimate_arrays columns and a Reference, for the plots."""
        from rospo_estimator.evaluation import estimate_arrays
        columns = {a: estimate_arrays([row.get(a) for row in self._plot_est]) for a in self.agents}
        refs = self._plot_ref
        ref = Reference(t=np.array(self._plot_t), mass=self.mass, inertia=self.inertia,
                        z_c=np.array([r.z_c for r in refs]).reshape(-1, 2),
                        z_i={a: np.array([r.z_i[a] for r in refs]).reshape(-1, 2) for a in self.agents},
                        omega=np.array([r.omega for r in refs]), v_c=np.array([r.v_c for r in refs]).reshape(-1, 2))
        return columns, ref
