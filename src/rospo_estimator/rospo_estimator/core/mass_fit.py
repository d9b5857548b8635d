"""Stage 11: the mass and translational friction by least squares on the integrated law of motion.

Over a window [t-W, t], per axis,
    m (v_C(t) - v_C(t-W)) + beta int v_C + F_c int s(v_C) = int f~
is linear in (m, beta, F_c), with s(v) = tanh(|v|/eps) v/|v|. The thesis fitted one-step
differences of v_C, which noise makes badly conditioned, and its mass never settled because of
wheel friction. Friction columns enter only when the data call for them (`least_squares.py`).

v_C is a regressor, and its noise at a window's two ends biases m low (errors in variables: m
times var(Delta v_C) / (var + the noise's)), by 0.1-0.3 % with a motion-capture lab's few mm/s
against the velocity changes of a few seconds. Both sides of the law are therefore taken
through one moving average of `smoothing` samples (`moving_average.py`): the ends' noise
shrinks by that many times, and nothing lags, since the force is averaged alike.

The net force is the robots' thrust summed, and each robot's thrust coefficient may be off by
its own factor: the data then fit another mass exactly, and no residual shows it. As in stage
9 (rotation_fit.py), each robot sums its rows against its own force, and the covariance counts
the team's sum of those from a declared tolerance (thrust_block, team_thrust).
"""
import math

from rospo_estimator.core.friction import SPEED_EPS, slow_weight, smooth_sign
from rospo_estimator.core.least_squares import Fit, NestedLeastSquares, outer_upper, triangle_size
from rospo_estimator.core.moving_average import MovingAverage
from rospo_estimator.core.windowed import WindowedIntegrals

# Column counts of the candidate models: m; then viscous; then Coulomb.
MODELS = {"none": (1,), "viscous": (2,), "viscous_coulomb": (3,), "auto": (1, 2, 3)}
_COLUMNS = 3
THRUST_BLOCK = triangle_size(_COLUMNS)     # how many numbers thrust_block() gives


class MassFit:
    def __init__(self, sample_time: float, window_samples: int, stride: int, memory: float,
                 friction: str = "auto", solve_every: int = 5, f_critical: float = 10.0,
                 com_std_floor: float = 0.006, smoothing: int = 1, slow_speed: float = 0.0,
                 slow_share: float = math.inf, thrust_tolerance: float = 0.0):
        """smoothing: samples of the moving average taken of v_C and of every integrand.
        slow_speed, slow_share: a row is weighted by slow_weight() of the share of its window
        spent below slow_speed (m/s). thrust_tolerance: the relative standard deviation of each
        robot's thrust coefficient, which the covariance counts once team_thrust() is given."""
        self.ts = sample_time
        self.slow_speed = slow_speed
        self.slow_share = slow_share
        self._window_time = window_samples * sample_time
        self.smoothing = MovingAverage(11, smoothing)     # of (vx, vy), the six increments, the slow time, own force
        self.com_std_floor = com_std_floor
        # Two rows (x and y) per window. The rows that share a window's data are those of one
        # axis: x's noise is not y's, so a window holds two independent equations.
        self.ls = NestedLeastSquares(_COLUMNS, MODELS[friction],
                                     memory_rows=2 * memory / (sample_time * stride),
                                     rows_per_window=window_samples / stride, f_critical=f_critical,
                                     batch=2 * solve_every, interleave=2,
                                     end_rows=max(1, smoothing) / max(1, stride))
        self.window = WindowedIntegrals(9, window_samples, stride)
        self.tolerance2 = thrust_tolerance * thrust_tolerance
        self._team_block: list[float] | None = None     # the team's thrust block (team_thrust)
        self._last: tuple[float, float, float, float, float] | None = None

    def gap(self) -> None:
        self.window.reset()
        self.ls.gap()
        self._last = None
        self.smoothing.reset()

    def step(self, velocity, force, samples: int = 1, com_std: float = 0.0, own_force=(0.0, 0.0)) -> None:
        """v_C at the end of an interval over which the net force was held, and this robot's
        own share of that force; com_std, the standard deviation of the z_C that v_C was
        computed with.

        A row is weighted by how well z_C was known at both ends of its window,
        min(1, (com_std_floor / std)^2) (EstimatorParams.mass_row_com_std):
        v_C = v_i - omega Q (z_i + z_C) carries z_C's error into every row, and rows from the
        first seconds, when z_C may still be centimetres off, would otherwise bias the mass for
        as long as the fit remembers them (a CoM 33 cm off, noise-free: 1.4 % off after 35 s of
        good rows; weighted: 0.3 %)."""
        vx, vy = velocity
        speed = math.hypot(vx, vy)
        k = smooth_sign(speed, SPEED_EPS) / speed if speed > 0.0 else 0.0
        now = (vx, vy, k * vx, k * vy, 1.0 if speed < self.slow_speed else 0.0)
        last = self._last
        self._last = now
        if last is None:
            return
        h = self.ts * samples
        half = 0.5 * h
        smooth = self.smoothing.push((vx, vy, h * force[0], h * force[1], half * (last[0] + vx),
                                      half * (last[1] + vy), half * (last[2] + now[2]), half * (last[3] + now[3]),
                                      half * (last[4] + now[4]), h * own_force[0], h * own_force[1]))
        if smooth is None:
            return
        row = self.window.push((smooth[0], smooth[1], com_std), smooth[2:])
        if row is None:
            return
        (dvx, dvy, d_std), (fx, fy, wx, wy, sx, sy, slow_time, ofx, ofy) = row
        std = max(com_std, com_std - d_std)
        floor = self.com_std_floor     # w, the square root of the weight; 0 for an unknown std
        w = 1.0 if std <= floor else (floor / std if std < math.inf else 0.0)
        # A robot whose thrust is off by (1 + mu) moves each row's force by mu times its own.
        if self.ls.queue(((w * dvx, w * wx, w * sx), (w * dvy, w * wy, w * sy)), (w * fx, w * fy), False,
                         slow_weight(slow_time / self._window_time, self.slow_share), (w * ofx, w * ofy)):
            self.ls.fit = self.ls.solve(None, self._team_block)

    def thrust_block(self) -> list[float]:
        """tolerance^2 s s^T (upper triangle by rows), s = A^T h: the rows' weighted sums
        against this robot's own force. Rows of either axis enter as dot products, so the block
        is the same in any world frame. The team's mean of it, times the robots counted, is
        what independent thrust errors add to A^T y's covariance."""
        return outer_upper(self.ls.bh, self.tolerance2)

    def team_thrust(self, mean_block, robots: float) -> None:
        """The team's mean thrust block (thrust_block of every robot) and how many robots
        the team counts: the next solves add P (robots * mean) P to the covariance."""
        self._team_block = [robots * v for v in mean_block]

    @property
    def fit(self) -> Fit | None:
        """The latest solve (None before the data identify anything)."""
        return self.ls.fit

    @property
    def mass(self) -> float:
        return float(self.fit.theta[0]) if self.fit is not None else math.nan

    @property
    def mass_std(self) -> float:
        return self.fit.std(0) if self.fit is not None else math.nan

    @property
    def friction(self) -> tuple[float, float]:
        """(viscous N s/m, Coulomb N), 0 where the data did not call for the term."""
        if self.fit is None:
            return (math.nan, math.nan)
        return (float(self.fit.theta[1]), float(self.fit.theta[2]))
