"""Stage 9: J, z_C and rotational friction by least squares on the integrated rotational law.

About the CoM, J omega' = eta~ + z_C x f~ - b omega - tau_c s(omega). In a frame that turns with
the load z_C is a constant c, z_C = R c, and z_C x f~ = c . R^T (f~_y, -f~_x). Over a window:
    J (omega(t) - omega(t-W)) - c . int R^T (f~_y, -f~_x) + b int omega + tau_c int s(omega) = int eta~
is linear in theta = (J, c_x, c_y, b, tau_c). The body frame is the robot's own edge direction,
which stage 2 keeps body-fixed: unlike an integral of omega, it does not drift. Friction columns
enter only when the data call for them (`least_squares.py`). This replaces the thesis' adaptive
observer, whose constant gains made J wander with noise and diverge on loads it was not tuned for.

The rate is a regressor: its noise at a window's ends is white and biases J low, so the rate
and every integrand go through one moving average (`moving_average.py`), as in stage 11. What
is left of the error then is mostly the robots' thrust being off, each by its own factor,
which no residual shows (test_fits); the covariance counts it from a declared tolerance
(team_sums). Without that, the average's smaller residual made the std claim more than the
fit knew (lab z_C's median |error| / std 1.3, at worst 8.8).
"""
import math

from rospo_estimator.core.friction import RATE_EPS, slow_weight, smooth_sign
from rospo_estimator.core.least_squares import (Fit, NestedLeastSquares, flat_upper, outer_upper,
                                                 symmetric_from_flat, triangle_size)
from rospo_estimator.core.moving_average import MovingAverage
from rospo_estimator.core.windowed import WindowedIntegrals

# Column counts of the candidate models: J and c; then viscous; then Coulomb.
MODELS = {"none": (3,), "viscous": (4,), "viscous_coulomb": (5,), "auto": (3, 4, 5)}
_COLUMNS = 5


class RotationFit:
    def __init__(self, sample_time: float, window_samples: int, stride: int, memory: float,
                 friction: str = "auto", solve_every: int = 5, f_critical: float = 10.0,
                 pooled: bool = False, slow_rate: float = 0.0, slow_share: float = math.inf,
                 smoothing: int = 1, thrust_tolerance: float = 0.0):
        """pooled: the rows are only added up, and solve_team() solves the team's mean of
        them (AgentEstimator, pool_rotation); else every batch of rows is solved alone.
        slow_rate, slow_share: a row is weighted by slow_weight() of the share of its window
        spent below slow_rate (rad/s). smoothing: samples of the moving average taken of the
        rate and of every integrand (as stage 11 does). thrust_tolerance: the relative standard
        deviation of each robot's thrust coefficient, which the covariance counts (pooled)."""
        self.ts = sample_time
        self.slow_rate = slow_rate
        self.slow_share = slow_share
        self._window_time = window_samples * sample_time
        self.pooled = pooled
        # All of the residual counts a window's rows times (no interleave): J's and z_C's
        # errors over the family are mostly the model's (friction, the consensus), not the
        # rate's noise at the windows' ends; telling the two apart as the mass fit does made
        # z_C's std too small (median |error| / std 0.76 -> 1.20, lab seeds 22000-22099).
        self.ls = NestedLeastSquares(_COLUMNS, MODELS[friction],
                                     memory_rows=memory / (sample_time * stride),
                                     rows_per_window=window_samples / stride, f_critical=f_critical,
                                     batch=solve_every)
        self.window = WindowedIntegrals(9, window_samples, stride)
        self.smoothing = MovingAverage(10, smoothing)    # of omega and the nine increments
        self.tolerance2 = thrust_tolerance * thrust_tolerance
        self._last: tuple[float, tuple[float, float], float, float] | None = None   # (omega, u, s(omega), slow) at the previous sample
        self._com_std = math.nan

    def gap(self) -> None:
        self.window.reset()
        self.ls.gap()
        self.smoothing.reset()
        self._last = None

    def step(self, omega: float, frame, force, torque: float, samples: int = 1,
             own_force=(0.0, 0.0), own_torque: float = 0.0) -> bool:
        """omega and the body frame (unit vector) at the end of an interval of `samples` sample
        times, over which the net force and the torque term eta~ were held, and this robot's
        own share of them (f_i and z_i x f_i + tau_i). True when a batch of rows was added
        (and, unless pooled, solved)."""
        s = smooth_sign(omega, RATE_EPS)
        slow = 1.0 if abs(omega) < self.slow_rate else 0.0
        last = self._last
        self._last = (omega, frame, s, slow)
        if last is None:
            return False
        h = self.ts * samples
        om0, (u0x, u0y), s0, slow0 = last
        ux, uy = 0.5 * (u0x + frame[0]), 0.5 * (u0y + frame[1])
        gx, gy = force[1], -force[0]
        ox, oy = own_force[1], -own_force[0]
        smooth = self.smoothing.push((omega, h * (ux * gx + uy * gy), h * (ux * gy - uy * gx),
                                      0.5 * h * (om0 + omega), 0.5 * h * (s0 + s), h * torque,
                                      0.5 * h * (slow0 + slow), h * own_torque,
                                      h * (ux * ox + uy * oy), h * (ux * oy - uy * ox)))
        if smooth is None:
            return False
        row = self.window.push((smooth[0],), smooth[1:])
        if row is None:
            return False
        (d_omega,), (g1, g2, w, sg, eta, slow_time, own_eta, own_g1, own_g2) = row
        weight = slow_weight(slow_time / self._window_time, self.slow_share)
        # The row's sensitivity to this robot's thrust being off by a factor (1 + mu): mu times
        # the robot's own torque about the CoM over the window, (z_i - z_C) x f_i, with the
        # z_C of the last solve (see team_sums). Not `cx, cy = self.body_com if ... else
        # (0.0, 0.0)`: compiled, that kept every Fit alive (test_native).
        fit = self.ls.fit
        cx = float(fit.theta[1]) if fit is not None else 0.0
        cy = float(fit.theta[2]) if fit is not None else 0.0
        sensitivity = own_eta + cx * own_g1 + cy * own_g2
        if not self.ls.queue(((d_omega, -g1, -g2, w, sg),), (eta,), not self.pooled, weight, (sensitivity,)):
            return False
        if not self.pooled:
            self._took(self.ls.fit)
        return True

    @staticmethod
    def team_sums_size(friction: str) -> int:
        """How many numbers team_sums() gives: the rows' sums, then the thrust block."""
        return NestedLeastSquares.sums_size(_COLUMNS, MODELS[friction]) + _BLOCK

    def _took(self, fit: Fit | None) -> None:
        self.ls.fit = fit
        self._com_std = math.nan if fit is None else math.sqrt(_largest_eigenvalue(fit.covariance, 1))

    def team_sums(self, turn) -> list[float]:
        """This robot's rows' sums (NestedLeastSquares.sums) in the team's frame: `turn`, the
        unit vector of the angle from the team frame to this robot's body frame, turns the two
        z_C columns. Every robot's rows describe the same load; their consensus errors, which
        sum to zero over the team, cancel to first order in the team's mean of the sums.

        Then the thrust block, tolerance^2 s s^T (upper triangle), s = A^T h the rows'
        weighted sums against this robot's sensitivities h (step). A robot whose thrust is off
        by mu moves every row's torque by mu h, and the fit by P s mu (P the inverse
        information): independent robots add P (sum_i tolerance^2 s_i s_i^T) P to the
        covariance. No residual shows it: with motion-capture noise alone (no thrust
        mismatch) J and z_C came out 0.005 % and 0.2 mm off, with a 0.5 % mismatch 0.02 % and
        0.9 mm (gen_31006 lab), and the centralized oracle is off alike."""
        out = _turned(self.ls.sums(), turn[0], turn[1])
        sens = list(self.ls.bh)
        c, s = turn
        sens[1], sens[2] = c * sens[1] - s * sens[2], s * sens[1] + c * sens[2]
        out.extend(outer_upper(sens, self.tolerance2))
        return out

    def solve_team(self, sums, turn, robots: float = 1.0) -> None:
        """Take the fit of the team's mean sums (in the team frame) as this robot's own;
        `robots`, how many the team counts (the thrust block is a sum over them, the rest a
        mean)."""
        k = len(sums) - _BLOCK
        block = _turned_block(sums[k:], turn[0], -turn[1])
        self._took(self.ls.solve(_turned(sums[:k], turn[0], -turn[1]), [robots * v for v in block]))

    # -- results ------------------------------------------------------------------------------
    @property
    def fit(self) -> Fit | None:
        """The latest solve (None before the data identify anything)."""
        return self.ls.fit

    @property
    def inertia(self) -> float:
        return float(self.fit.theta[0]) if self.fit is not None else math.nan

    @property
    def inertia_std(self) -> float:
        return self.fit.std(0) if self.fit is not None else math.nan

    def com_offset(self, frame) -> tuple[float, float]:
        """z_C = p_G - p_C in the world, for the body frame `frame` (unit vector)."""
        if self.fit is None:
            return (math.nan, math.nan)
        cx, cy = self.body_com
        return (frame[0] * cx - frame[1] * cy, frame[1] * cx + frame[0] * cy)

    @property
    def body_com(self) -> tuple[float, float]:
        """z_C in the robot's body frame: constant for a rigid load."""
        if self.fit is None:
            return (math.nan, math.nan)
        return (float(self.fit.theta[1]), float(self.fit.theta[2]))

    @property
    def com_std(self) -> float:
        """Radius of z_C's uncertainty: the larger principal standard deviation, m."""
        return self._com_std

    @property
    def friction(self) -> tuple[float, float]:
        """(viscous N m s, Coulomb N m), 0 where the data did not call for the term."""
        if self.fit is None:
            return (math.nan, math.nan)
        return (float(self.fit.theta[3]), float(self.fit.theta[4]))


_BLOCK = triangle_size(_COLUMNS)     # how many numbers the thrust block holds


def _turned_block(flat, c: float, s: float) -> list[float]:
    """A symmetric 5 x 5 matrix (upper triangle by rows) turned as _turned turns A."""
    return _turned(list(flat) + [0.0] * _COLUMNS, c, s)[:_BLOCK]


def _turned(sums, c: float, s: float) -> list[float]:
    """The sums of rows whose z_C columns (1 and 2) are turned by the angle (c, s): A' = M A M^T,
    b' = M b, M the identity with [[c, -s], [s, c]] in that block. The upper triangle of five
    columns is flat by rows (NestedLeastSquares.sums)."""
    p = _COLUMNS
    a, k = symmetric_from_flat(sums, p)
    for row in a:                       # A M^T: columns 1, 2
        x, y = row[1], row[2]
        row[1], row[2] = c * x - s * y, s * x + c * y
    r1, r2 = a[1], a[2]                 # M (A M^T): rows 1, 2
    a[1] = [c * u - s * v for u, v in zip(r1, r2)]
    a[2] = [s * u + c * v for u, v in zip(r1, r2)]
    out = flat_upper(a)
    b = list(sums[k:k + p])
    b[1], b[2] = c * b[1] - s * b[2], s * b[1] + c * b[2]
    out.extend(b)
    out.extend(sums[k + p:])
    return out


def _largest_eigenvalue(matrix, i: int) -> float:
    """Of the symmetric 2 x 2 block at (i, i), in closed form; at least 0."""
    a, b, c = matrix[i][i], matrix[i][i + 1], matrix[i + 1][i + 1]
    mid = 0.5 * (a + c)
    return max(0.0, mid + math.hypot(0.5 * (a - c), b))
