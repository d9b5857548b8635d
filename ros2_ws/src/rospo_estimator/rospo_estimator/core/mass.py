"""Stage 11: the mass from m v_C' = f~ - beta v_C - F_c v_C/|v_C|, in integral form.

The thesis fitted one-step differences of v_C, which a noisy v_C makes badly conditioned, and
its mass never settled because of wheel friction. Over a window W the relation
    integral f~ dt = m (v_C(t) - v_C(t-W)) + beta integral v_C dt + F_c integral sgn(v_C) dt
is linear in (m, beta, F_c) and differentiates nothing. Both axes are stacked as two equations;
the normal equations are kept with exponential forgetting and solved by Cramer's rule.
"""
import math
from collections import deque

from .friction import SPEED_EPS, smooth_sign


def _solve(a: list[list[float]], b: list[float]) -> list[float] | None:
    n = len(b)
    if n == 1:
        return [b[0] / a[0][0]] if a[0][0] > 0.0 else None
    if n == 2:
        det = a[0][0] * a[1][1] - a[0][1] * a[1][0]
        if det <= 0.0:
            return None
        return [(b[0] * a[1][1] - a[0][1] * b[1]) / det, (a[0][0] * b[1] - a[1][0] * b[0]) / det]
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    det = a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20) + a02 * (a10 * a21 - a11 * a20)
    if det <= 0.0:
        return None
    x0 = (b[0] * (a11 * a22 - a12 * a21) - a01 * (b[1] * a22 - a12 * b[2]) + a02 * (b[1] * a21 - a11 * b[2])) / det
    x1 = (a00 * (b[1] * a22 - a12 * b[2]) - b[0] * (a10 * a22 - a12 * a20) + a02 * (a10 * b[2] - b[1] * a20)) / det
    x2 = (a00 * (a11 * b[2] - b[1] * a21) - a01 * (a10 * b[2] - b[1] * a20) + b[0] * (a10 * a21 - a11 * a20)) / det
    return [x0, x1, x2]


class MassEstimator:
    def __init__(self, sample_time: float, window_samples: int, friction: str, memory: float,
                 min_excitation: float = 0.05):
        self.ts = sample_time
        self.window = window_samples
        self.terms = {"none": 1, "viscous": 2, "viscous_coulomb": 3}[friction]
        self.forget = math.exp(-sample_time / memory) if math.isfinite(memory) else 1.0
        self.min_excitation = min_excitation     # (m/s)^2 of summed velocity change, before a mass is given
        n = self.terms
        self._a = [[0.0] * n for _ in range(n)]
        self._b = [0.0] * n
        self._excitation = 0.0
        self._sums = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)      # integrals of f~, v_C, sgn v_C (x, y each)
        self._last = None
        self._history = deque(maxlen=window_samples + 1)
        self.mass = math.nan
        self.friction = (math.nan, math.nan)             # (beta N s/m, F_c N)

    def step(self, velocity: tuple[float, float], force: tuple[float, float]) -> None:
        vx, vy = velocity
        speed = math.hypot(vx, vy)
        sg = smooth_sign(speed, SPEED_EPS) / speed if speed > 0.0 else 0.0
        sample = (force[0], force[1], vx, vy, sg * vx, sg * vy)
        if self._last is not None:
            half = 0.5 * self.ts
            self._sums = tuple(s + half * (a + b) for s, a, b in zip(self._sums, sample, self._last))
        self._last = sample
        self._history.append(((vx, vy), self._sums))
        if len(self._history) <= self.window:
            return
        (v0x, v0y), s0 = self._history[0]
        d = [s - t for s, t in zip(self._sums, s0)]
        rows = ((d[0], [vx - v0x, d[2], d[4]]), (d[1], [vy - v0y, d[3], d[5]]))
        n, lam = self.terms, self.forget
        a, b = self._a, self._b
        for i in range(n):
            b[i] *= lam
            for j in range(n):
                a[i][j] *= lam
        for obs, phi in rows:
            for i in range(n):
                b[i] += phi[i] * obs
                for j in range(n):
                    a[i][j] += phi[i] * phi[j]
        self._excitation = lam * self._excitation + rows[0][1][0] ** 2 + rows[1][1][0] ** 2
        if self._excitation < self.min_excitation:
            return
        theta = _solve(a, b)
        if theta is None or not theta[0] > 0.0:
            return
        self.mass = theta[0]
        self.friction = (theta[1] if n > 1 else 0.0, theta[2] if n > 2 else 0.0)
