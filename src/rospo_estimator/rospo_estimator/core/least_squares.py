"""Recursive least squares over nested models, with forgetting, model selection and covariance.

Stages 9 and 11 fit constants (J, z_C, m and friction) that enter linearly. Rows come in
batches (one update per batch keeps the per-sample cost of the agent flat). The matrices are at
most 5 x 5: plain Python on lists is several times cheaper than numpy's per-call overhead, and
one Cholesky factor serves every model (a leading block of it is the smaller model's factor). The models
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
    theta: tuple[float, ...]                 # full length; columns outside the chosen model are 0
    covariance: tuple[tuple[float, ...], ...]   # of theta, same shape squared (0 outside the model)
    columns: int                 # size of the chosen model
    excitation: float            # smallest eigenvalue of the chosen model's normalized information
    residual_rms: float          # per row
    rows: float                  # effective number of rows (with forgetting)

    def std(self, i: int) -> float:
        return math.sqrt(max(0.0, self.covariance[i][i]))


class NestedLeastSquares:
    def __init__(self, dimension: int, models: tuple[int, ...], memory_rows: float,
                 rows_per_window: float, f_critical: float = 10.0, ridge: float = 1e-6,
                 min_gain: float = 0.05, batch: int = 1, interleave: int = 0, end_rows: float = 1.0):
        """memory_rows: time constant of the forgetting, in rows (inf: none). rows_per_window:
        how many rows of one equation share most of their data (overlapping windows), which the
        covariance and the selection test must not count as independent. interleave: rows come
        in groups of this many equations (x and y), and the covariance tells the noise at the
        windows' ends from the rest by differencing a row with the one `interleave` back
        (_noise_variance); 0: all of the residual counts rows_per_window times. end_rows: over
        how many rows of one equation the noise at the windows' ends is shared (the moving
        average of moving_average.py spans this many; 1: none)."""
        if sorted(set(models)) != list(models) or models[-1] > dimension or models[0] < 1:
            raise ValueError(f"models must be increasing column counts up to {dimension}, got {models}")
        self.p = dimension
        self.models = models
        self.forget = math.exp(-1.0 / memory_rows) if math.isfinite(memory_rows) else 1.0
        self.kappa = max(1.0, rows_per_window)
        self.end_rows = max(1.0, end_rows)
        self.f_critical = f_critical
        self.ridge = ridge
        self.min_gain = min_gain
        self.batch = max(1, batch)
        self._pending_phi: list = []
        self._pending_y: list = []
        self._pending_w: list = []
        self._pending_h: list = []
        self.a = [[0.0] * dimension for _ in range(dimension)]   # information matrix (upper triangle)
        self.b = [0.0] * dimension
        self.bh = [0.0] * dimension        # sum of w phi h: the rows against their sensitivities h
        self.yy = 0.0
        self.count = 0.0
        self.fit: Fit | None = None        # the latest solve's, kept by queue()
        self._columns = 0                  # of the model chosen at the last solve
        # The same sums over the differences of neighbouring rows (see _noise_variance).
        self.interleave = interleave
        self.da = [[0.0] * dimension for _ in range(dimension)]
        self.db = [0.0] * dimension
        self.dyy = 0.0
        self.dcount = 0.0
        self._previous: list = [None] * interleave   # (row, y, weight) last added per equation
        self._slot = 0

    def gap(self) -> None:
        """The rows that follow share no data with those before: no difference spans the gap."""
        self._previous = [None] * self.interleave
        self._slot = 0

    def queue(self, rows, ys, solve: bool = True, weight: float = 1.0, hs=None) -> bool:
        """Hold rows until `batch` of them are in, then add them in one update and solve (unless
        not `solve`: the caller solves sums of its own). True once a batch is added: `fit` is
        then the new Fit (None if nothing is identified yet). `weight`: of each of these rows,
        in the sums and in the row count alike. `hs`: each row's sensitivity (bh), 0 if None."""
        self._pending_phi.extend(rows)
        self._pending_y.extend(ys)
        self._pending_w.extend([weight] * len(ys))
        self._pending_h.extend(hs if hs is not None else [0.0] * len(ys))
        if len(self._pending_y) < self.batch:
            return False
        self.add(self._pending_phi, self._pending_y, self._pending_w, self._pending_h)
        self._pending_phi.clear()
        self._pending_y.clear()
        self._pending_w.clear()
        self._pending_h.clear()
        if solve:
            self.fit = self.solve()
        return True

    @staticmethod
    def sums_size(dimension: int, models: tuple[int, ...]) -> int:
        """How many numbers sums() gives (no interleave)."""
        return triangle_size(dimension) + dimension + 2 + len(models)

    def sums(self) -> list[float]:
        """The information matrix (upper triangle, by rows), the right-hand side, sum y^2, the
        row count, and the residual sum of each model fitted to these rows alone (yy where
        the rows do not identify it yet), flat: what solve(sums) takes."""
        flat = flat_upper(self.a)
        flat.extend(self.b)
        flat.append(self.yy)
        flat.append(self.count)
        usable, scale, _, chol = self._factor(self.models[-1], self.a)
        forward = self._forward(usable, scale, chol, self.b)
        for q in self.models:
            flat.append(self._theta(q, scale, chol, forward, self.a, self.b, self.yy)[1] if q <= usable else self.yy)
        return flat

    def _forward(self, usable: int, scale, chol, b) -> list[float]:
        """L y = b / scale: its leading entries serve every model."""
        forward: list[float] = []
        for i in range(usable):
            s = b[i] / scale[i]
            ci = chol[i]
            for t in range(i):
                s -= ci[t] * forward[t]
            forward.append(s / ci[i])
        return forward

    def add(self, phi, y, weights=None, hs=None) -> None:
        """Rows phi (k rows of p) and observations y (k), oldest first, each of its weight
        (1 without weights), and of its sensitivity h (bh; none without). A row of weight 0
        counts for nothing, not even as a row."""
        k = len(y)
        if k == 0:
            return
        p = self.p
        a, b = self.a, self.b
        lam = self.forget
        g = self.interleave
        if lam < 1.0:
            decay = lam ** k
            _scale(a, b, decay)
            if hs is not None:
                bh = self.bh
                for i in range(p):
                    bh[i] *= decay
            self.yy *= decay
            self.count *= decay
            if g:
                _scale(self.da, self.db, decay)
                self.dyy *= decay
                self.dcount *= decay
        yy = count = dyy = dcount = 0.0
        previous = self._previous
        slot = self._slot
        for r in range(k):
            weight = 1.0 if weights is None else float(weights[r])
            w = (lam ** (k - 1 - r) if lam < 1.0 else 1.0) * weight
            row = [float(v) for v in phi[r]]
            yr = float(y[r])
            _accumulate(a, b, row, yr, w)
            if hs is not None:
                hr = float(hs[r])
                if hr != 0.0:
                    bh = self.bh
                    for i in range(p):
                        bh[i] += w * row[i] * hr
            yy += w * yr * yr
            count += w
            if g == 0:
                continue
            last = previous[slot]
            previous[slot] = (row, yr, weight)
            slot = slot + 1 if slot + 1 < g else 0
            if last is not None:
                if last[2] < weight:
                    w *= last[2] / weight
                dy = yr - last[1]
                _accumulate(self.da, self.db, [row[i] - last[0][i] for i in range(p)], dy, w)
                dyy += w * dy * dy
                dcount += w
        self._slot = slot
        self.yy += yy
        self.count += count
        self.dyy += dyy
        self.dcount += dcount

    def _factor(self, q: int, a: list):
        """Scale, normalized information (with the ridge) and its Cholesky factor for the
        largest leading block of at most q columns that can be factored; its size first."""
        scale = []
        for i in range(q):
            d = a[i][i]
            if not d > 0.0:
                break
            scale.append(math.sqrt(d))
        q = len(scale)
        norm = [[(a[i][j] if j >= i else a[j][i]) / (scale[i] * scale[j]) for j in range(q)] for i in range(q)]
        for i in range(q):
            norm[i][i] += self.ridge
        chol = [[0.0] * q for _ in range(q)]
        for i in range(q):
            ci = chol[i]
            for j in range(i + 1):
                cj = chol[j]
                s = norm[i][j]
                for t in range(j):
                    s -= ci[t] * cj[t]
                if i == j:
                    if not s > 0.0:
                        return i, scale, norm, chol
                    ci[i] = math.sqrt(s)
                else:
                    ci[j] = s / cj[j]
        return q, scale, norm, chol

    def _theta(self, q: int, scale, chol, forward, a: list, b: list, yy: float) -> tuple[list[float], float]:
        """Model q's coefficients (back substitution on the leading block) and residual sum."""
        x = [0.0] * q
        for i in range(q - 1, -1, -1):
            s = forward[i]
            for t in range(i + 1, q):
                s -= chol[t][i] * x[t]
            x[i] = s / chol[i][i]
        theta = [x[i] / scale[i] for i in range(q)]
        return theta, _residual_sum(a, b, yy, theta, q)

    def _noise_variance(self, q: int, theta, row_variance: float, own: bool) -> float:
        """The residual variance to scale the inverse information by, counting how it correlates.

        A row's residual has two parts. Noise in the integrand (forces, torques) is shared by
        the kappa overlapping windows a sample lies in, and counts kappa times. Noise at a
        window's two ends (the measured velocities or rates) is a sample's own: the score it
        adds, sum over rows of phi_t (e(t) - e(t-W)), is a sum of independent terms, and it
        counts once. Counting all of it kappa times made the mass std 4-6 times too large
        (median |error| / std 0.06-0.17 over the family). Neighbouring rows share all of the first
        part but for 1/kappa of it and none of the second, so half the variance of their
        difference is the second part's (and a little of the first: on the safe side).

        Where the ends are a moving average over r = end_rows rows, neighbouring rows share all
        of their ends' noise but 1/r of it: half their difference's variance is a row's end
        noise over r, and that noise counts r times (r^2 in all). Left out, a v_C averaged
        over 0.1 s gave a mass std four times its error (median |error| / std 0.25)."""
        kappa = self.kappa
        if not own or self.dcount <= 1.0 or kappa <= 1.0:
            return kappa * row_variance
        r = self.end_rows
        end_variance = min(row_variance,
                           r * 0.5 * _residual_sum(self.da, self.db, self.dyy, theta, q) / self.dcount)
        return r * end_variance + kappa * (row_variance - end_variance)

    def solve(self, sums: list[float] | None = None, sandwich: list[float] | None = None) -> Fit | None:
        """The smallest model the data do not reject in favour of a larger one; None before
        every column of the smallest model has been excited. Of this fit's own rows, or of
        `sums` as sums() gives them, the team's mean of every robot's.

        The team's mean differs from one robot's rows in what the residual holds. Each robot's
        totals carry the consensus' error, which the mean cancels to first order but whose
        squares stay in the mean residual: taken as noise, it made the std 6 times the error
        with messages 100 ms late. So the noise variance is the mean of each robot's residual
        about its own fit instead, which holds the noise and only the part of the consensus
        error that no model coefficient takes up (never less than the noise).

        `sandwich`: a symmetric p x p matrix S (upper triangle by rows), the covariance of the
        right-hand side A^T y from errors no residual shows; P S P is added, P the inverse
        information of the chosen model."""
        p = self.p
        own_rss: list[float] | None = None
        if sums is None:
            a, b, yy, count = self.a, self.b, self.yy, self.count
        else:
            a, k = symmetric_from_flat(sums, p)
            b = list(sums[k:k + p])
            yy, count = sums[k + p], sums[k + p + 1]
            own_rss = list(sums[k + p + 2:])
        usable, scale, norm, chol = self._factor(self.models[-1], a)
        forward = self._forward(usable, scale, chol, b)
        independent = count / self.kappa
        chosen: tuple[int, list[float], float] | None = None
        largest: tuple[int, list[float], float] | None = None
        for q in self.models:
            if q > usable:
                break
            theta, rss1 = self._theta(q, scale, chol, forward, a, b, yy)
            if chosen is None:
                chosen = largest = (q, theta, rss1)
                continue
            q0, _, rss0 = chosen
            dof = independent - q
            if dof <= 1.0:
                break
            largest = (q, theta, rss1)
            gain = rss0 - rss1
            if gain <= 1e-12 * max(yy, 1e-300):
                continue
            f_stat = (gain / (q - q0)) / max(rss1 / dof, 1e-300)
            # Significant beyond chance, and worth it: a term that takes out less than a
            # twentieth of the misfit only models the discretization or the consensus error.
            # A term chosen at the last solve stays at half the bar (hysteresis): a term whose F
            # hovers at the bar switched in and out solve after solve, the value and the std
            # with it, and the agreement average spiked by 10 % on a weight switching so.
            bar = 0.5 if q <= self._columns else 1.0
            if f_stat > bar * self.f_critical and gain > bar * self.min_gain * rss0:
                chosen = (q, theta, rss1)
        if chosen is None:
            return None
        q, theta_q, rss = chosen
        self._columns = q
        if own_rss is not None and own_rss[self.models.index(q)] >= 0.0:
            # (A team mean of residuals can pass below zero while the consensus is in a
            # transient: then the mean sums' own residual.)
            rss = min(rss, own_rss[self.models.index(q)])
        rss = max(rss, 0.0)      # rounding: y'y less what the fit explains
        dof = max(1.0, count - self.kappa * q)
        c = self._noise_variance(q, theta_q, rss / dof, sums is None)
        # (L L^T)^-1 = L^-T L^-1, L^-1 by forward substitution on the leading block.
        inv_l = [[0.0] * q for _ in range(q)]
        for col in range(q):
            for i in range(col, q):
                s = 1.0 if i == col else 0.0
                ci = chol[i]
                for t in range(col, i):
                    s -= ci[t] * inv_l[t][col]
                inv_l[i][col] = s / ci[i]
        cov = [[0.0] * p for _ in range(p)]
        inverse = [[0.0] * q for _ in range(q)]        # P, the inverse information
        for i in range(q):
            for j in range(i, q):
                s = 0.0
                for t in range(j, q):
                    s += inv_l[t][i] * inv_l[t][j]
                inverse[i][j] = inverse[j][i] = s / (scale[i] * scale[j])
                cov[i][j] = cov[j][i] = c * s / (scale[i] * scale[j])
        if sandwich is not None:
            full, _ = symmetric_from_flat(sandwich, p)
            ps = [[sum(inverse[i][t] * full[t][j] for t in range(q)) for j in range(q)] for i in range(q)]
            for i in range(q):
                for j in range(q):
                    cov[i][j] += sum(ps[i][t] * inverse[t][j] for t in range(q))
        # The model's uncertainty: where the largest model the data identify fits better than
        # chance (F above 1) but not yet well enough to be chosen, the chosen model's values may
        # be off by as much as the two differ, whatever its residuals say. The squared
        # difference d d^T less its share of noise (1/F of it) counts as a squared bias. A fit that
        # left out a Coulomb term so published z_C 2.4 cm off with a std of 5 mm, the models 2 cm apart.
        if largest is not None and largest[0] > q:
            q1, theta_1, rss_1 = largest
            dof_1 = independent - q1
            if dof_1 > 1.0 and rss_1 > 0.0:
                f_stat = ((rss - rss_1) / (q1 - q)) / (rss_1 / dof_1)
                if f_stat > 1.0:
                    share = 1.0 - 1.0 / f_stat
                    d = [theta_1[i] - theta_q[i] for i in range(q)]
                    for i in range(q):
                        for j in range(q):
                            cov[i][j] += share * d[i] * d[j]
        theta_full = tuple(theta_q) + (0.0,) * (p - q)
        excitation = float(np.linalg.eigvalsh(np.array([row[:q] for row in norm[:q]]))[0])
        return Fit(theta_full, tuple(map(tuple, cov)), q, excitation, math.sqrt(rss / max(count, 1.0)), count)


def triangle_size(p: int) -> int:
    """How many numbers the upper triangle of a symmetric p x p matrix holds."""
    return p * (p + 1) // 2


def flat_upper(a) -> list[float]:
    """A square matrix's upper triangle, by rows: the layout of sums() and of thrust blocks."""
    p = len(a)
    return [a[i][j] for i in range(p) for j in range(i, p)]


def outer_upper(v, scale: float) -> list[float]:
    """scale v v^T, upper triangle by rows: what a robot whose rows move by mu v, mu of
    variance `scale`, adds to the covariance of their sums (the fits' thrust blocks)."""
    p = len(v)
    return [scale * v[i] * v[j] for i in range(p) for j in range(i, p)]


def symmetric_from_flat(flat, p: int) -> tuple[list[list[float]], int]:
    """The symmetric p x p matrix whose upper triangle, by rows, leads `flat` (sums()), and
    the index after it."""
    a = [[0.0] * p for _ in range(p)]
    k = 0
    for i in range(p):
        for j in range(i, p):
            a[i][j] = a[j][i] = flat[k]
            k += 1
    return a, k


def _scale(a: list, b: list, factor: float) -> None:
    """Forgetting: an information matrix (upper triangle) and its right-hand side, scaled."""
    p = len(b)
    for i in range(p):
        row = a[i]
        for j in range(i, p):
            row[j] *= factor
        b[i] *= factor


def _accumulate(a: list, b: list, row: list, y: float, w: float) -> None:
    """One row of weight w into an information matrix (upper triangle) and its right-hand side."""
    p = len(b)
    for i in range(p):
        wi = w * row[i]
        ai = a[i]
        for j in range(i, p):
            ai[j] += wi * row[j]
        b[i] += wi * y


def _residual_sum(a: list, b: list, yy: float, theta, q: int) -> float:
    """sum (y - phi theta)^2 = yy - 2 theta.b + theta^T A theta over the first q columns, at least 0."""
    lin = quad = 0.0
    for i in range(q):
        lin += theta[i] * b[i]
        row = a[i]
        s = row[i] * theta[i]
        for j in range(i + 1, q):
            s += 2.0 * row[j] * theta[j]
        quad += theta[i] * s
    return max(0.0, yy - 2.0 * lin + quad)
