"""Recursive least squares over nested models, with forgetting, model selection and covariance.

Stages 9 and 11 fit constants (J, z_C, m and friction) that enter linearly. Rows come in
batches (one numpy update per batch keeps the per-sample cost of the agent flat). The models
are nested: model q uses the first q columns, so one information matrix serves them all. A
friction column enters only when it explains the data: the larger model must cut the residual
by more than chance would (an F test on the independent windows), so friction terms cost
nothing where there is no friction.
"""
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Fit:
    theta: np.ndarray            # full length; columns outside the chosen model are 0
    covariance: np.ndarray       # of theta, same shape squared (0 outside the model)
    columns: int                 # size of the chosen model
    excitation: float            # smallest eigenvalue of the chosen model's normalized information
    residual_rms: float          # per row
    rows: float                  # effective number of rows (with forgetting)

    def std(self, i: int) -> float:
        return math.sqrt(max(0.0, float(self.covariance[i, i])))


class NestedLeastSquares:
    def __init__(self, dimension: int, models: tuple[int, ...], memory_rows: float,
                 rows_per_window: float, f_critical: float = 10.0, ridge: float = 1e-6,
                 min_gain: float = 0.05, batch: int = 1):
        """memory_rows: time constant of the forgetting, in rows (inf: none). rows_per_window:
        how many consecutive rows share most of their data (overlapping windows), which the
        covariance and the selection test must not count as independent."""
        if sorted(set(models)) != list(models) or models[-1] > dimension or models[0] < 1:
            raise ValueError(f"models must be increasing column counts up to {dimension}, got {models}")
        self.p = dimension
        self.models = models
        self.forget = math.exp(-1.0 / memory_rows) if math.isfinite(memory_rows) else 1.0
        self.kappa = max(1.0, rows_per_window)
        self.f_critical = f_critical
        self.ridge = ridge
        self.min_gain = min_gain
        self.batch = max(1, batch)
        self._pending_phi: list = []
        self._pending_y: list = []
        self.a = np.zeros((dimension, dimension))
        self.b = np.zeros(dimension)
        self.yy = 0.0
        self.count = 0.0

    def queue(self, rows, ys) -> "Fit | None | bool":
        """Hold rows until `batch` of them are in, then add them in one update and solve.
        Returns the new Fit (or None if nothing is identified yet) after a solve, else False."""
        self._pending_phi.extend(rows)
        self._pending_y.extend(ys)
        if len(self._pending_y) < self.batch:
            return False
        self.add(np.array(self._pending_phi), np.array(self._pending_y))
        self._pending_phi.clear()
        self._pending_y.clear()
        return self.solve()

    def add(self, phi: np.ndarray, y: np.ndarray) -> None:
        """Rows phi (k, p) and observations y (k,), oldest first."""
        k = len(y)
        if k == 0:
            return
        lam = self.forget
        if lam < 1.0:
            w = lam ** np.arange(k - 1, -1, -1, dtype=float)
            decay = lam ** k
            self.a *= decay
            self.b *= decay
            self.yy *= decay
            self.count *= decay
        else:
            w = np.ones(k)
        wphi = phi * w[:, None]
        self.a += wphi.T @ phi
        self.b += wphi.T @ y
        self.yy += float(w @ (y * y))
        self.count += float(w.sum())

    def _solve(self, q: int):
        a = self.a[:q, :q]
        scale = np.sqrt(np.diag(a))
        if not np.all(scale > 0.0):
            return None
        norm = a / np.outer(scale, scale)
        norm[np.diag_indices(q)] += self.ridge
        try:
            chol = np.linalg.cholesky(norm)
        except np.linalg.LinAlgError:
            return None
        rhs = self.b[:q] / scale
        theta = np.linalg.solve(chol.T, np.linalg.solve(chol, rhs)) / scale
        rss = max(0.0, self.yy - 2.0 * float(theta @ self.b[:q]) + float(theta @ a @ theta))
        return theta, rss, norm, scale

    def solve(self) -> Fit | None:
        """The smallest model the data do not reject in favour of a larger one; None before
        every column of the smallest model has been excited."""
        independent = self.count / self.kappa
        chosen = None
        for q in self.models:
            got = self._solve(q)
            if got is None:
                break
            if chosen is None:
                chosen = (q, *got)
                continue
            q0, _, rss0, *_ = chosen
            _, rss1, *_ = got
            dof = independent - q
            if dof <= 1.0:
                break
            gain = rss0 - rss1
            if gain <= 1e-12 * max(self.yy, 1e-300):
                continue
            f_stat = (gain / (q - q0)) / max(rss1 / dof, 1e-300)
            # Significant beyond chance, and worth it: a term that takes out less than a
            # twentieth of the misfit only models the discretization or the consensus error.
            if f_stat > self.f_critical and gain > self.min_gain * rss0:
                chosen = (q, *got)
        if chosen is None:
            return None
        q, theta_q, rss, norm, scale = chosen
        dof = max(1.0, self.count - self.kappa * q)
        sigma2 = rss / dof
        inv_norm = np.linalg.inv(norm)
        cov_q = self.kappa * sigma2 * inv_norm / np.outer(scale, scale)
        theta = np.zeros(self.p)
        theta[:q] = theta_q
        cov = np.zeros((self.p, self.p))
        cov[:q, :q] = cov_q
        excitation = float(np.linalg.eigvalsh(norm)[0])
        return Fit(theta, cov, q, excitation, math.sqrt(rss / max(self.count, 1.0)), self.count)
