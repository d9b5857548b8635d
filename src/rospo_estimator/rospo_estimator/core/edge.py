"""Stages 1-4 and 6 on one edge (i, j): relative velocity, direction, signed length, relative position, rate.

The thesis fits d_ij with y_ij = -sign(omega) z_ij/|z_ij|, whose sign flips with omega, and then
has to track that sign. Here the direction is unwrapped by continuity instead: e_ij is the
measured direction or its opposite, whichever is nearer the previous e_ij turned by omega*Ts.
e_ij is then body-fixed, z_ij = L e_ij with one constant signed length L, and
    e(t) - e(t - W) = (1/L) * integral of z_ij dot over [t - W, t]
holds exactly for any window W, through any sign change of omega. A least-squares fit of 1/L on
that relation replaces the thesis' one-step difference (noise / signal ~ 1/(omega Ts)) and its
sign tracker. The thesis' d_ij and y_ij are recovered as d = L s, y = s e with s = sign(e . y).

Everything here uses only the two robots' velocities, and every operation is odd in them:
robot j computes z_ji = -z_ij and omega_ji = omega_ij exactly, to the last bit.

After a gap the direction is carried over it by the rotation the robot knows from its other
edges, or, where nobody knows it, is known only up to sign: the measured direction is taken
and its sign is the one the windowed relation agrees with at the known length (`lost`).
"""
import math
from collections import deque

from rospo_estimator.core.planar import Vec, rotate

_NOISE_GAIN = 0.01     # per sample, of the running estimate of z_ij dot's noise


class EdgeEstimator:
    def __init__(self, sample_time: float, direction_threshold: float, direction_gain: float,
                 window_samples: int, length_limit: float, settle_tol: float, settle_samples: int):
        self.ts = sample_time
        self.threshold = direction_threshold
        self.gain = direction_gain
        self.window = window_samples
        self.limit = length_limit
        self.settle_tol = settle_tol
        self.settle_samples = settle_samples
        self.direction: Vec | None = None      # e_ij, unit, body-fixed
        self.excited = False                   # |z_ij dot| above threshold at the last sample
        self.speed = 0.0                       # |z_ij dot| at the last sample, m/s
        self._noise2 = 0.0                     # variance of z_ij dot's noise per axis, (m/s)^2
        self._innovation2 = 0.0                # mean square of measured - predicted direction, rad^2
        self.omega = 0.0                       # omega from this edge, rad/s
        self.length = math.nan                 # signed length L, m
        self.settled = False
        self._integral = (0.0, 0.0)            # running integral of z_ij dot (trapezoid)
        self._last_rate: Vec | None = None
        # (e, integral) of consecutive excited samples
        self._history: deque[tuple[Vec, Vec]] = deque(maxlen=window_samples + 1)
        self._suu = 0.0                        # least squares sums for theta = 1/L
        self._sue = 0.0
        self._settle_ref = math.nan
        self._fits = 0
        self._settle_count = 0
        self.signed = True                     # False: the direction's sign is lost (see lost)
        self._sign_sum = 0.0                   # sum over windows of (e1 - e0).u sign(L) ...
        self._sign_var = 0.0                   # ... and its noise variance
        self._pre_turned = False               # the direction was turned over the last gap

    @property
    def ready(self) -> bool:
        """The edge has a length and a signed direction: its rate and position mean something."""
        return self.signed and not math.isnan(self.length)

    @property
    def measured(self) -> bool:
        """The length has settled and the direction has its sign: stage 5 may take the edge."""
        return self.settled and self.signed

    @property
    def direction_noise(self) -> float:
        """The standard deviation of one sample's measured direction about the one predicted
        by the rate, rad (inf before any): its noise, without the motion that z_ij dot's own
        sample-to-sample changes hold (at 100 Hz without noise, most of them)."""
        return math.sqrt(self._innovation2) if self._innovation2 > 0.0 else math.inf

    @property
    def position(self) -> Vec | None:
        """z_ij = p_i - p_j once the length has settled, else None."""
        direction = self.direction
        if not self.settled or direction is None or not self.signed:
            return None
        return (self.length * direction[0], self.length * direction[1])

    @property
    def signed_length(self) -> float:
        """The thesis' d_ij = -sign(omega) |z_ij|."""
        if math.isnan(self.length) or self.omega == 0.0:
            return math.nan
        return -math.copysign(abs(self.length), self.omega)

    def gap(self, turn: float) -> None:
        """Too many samples were lost to bridge: the window starts again, and the direction is
        turned by `turn`, the load's rotation (rad) over the gap, known from elsewhere."""
        self._history.clear()
        self._last_rate = None
        if self.direction is not None:
            self.direction = rotate(self.direction, turn)
            self._pre_turned = True

    def lost(self) -> None:
        """A gap over which nobody knows how far the load turned. Turning the direction by this
        edge's last rate over it left it up to 180 degrees off (a neighbour back after 5 s: the
        rate 0.3 rad/s RMS off for the rest of the run), so its sign is found again from the
        measurements: until then the edge has no rate and no position (`ready`). The length is
        body-fixed and is kept; without one yet, the edge starts again."""
        self._history.clear()
        self._last_rate = None
        if math.isnan(self.length):
            self.direction = None
            self._suu = self._sue = 0.0
            self._fits = 0
            return
        self.signed = False
        self._sign_sum = self._sign_var = 0.0

    def step(self, rate: Vec, samples: int = 1) -> None:
        """Consume z_ij dot = v_i - v_j of one sample (stage 1 is the caller's subtraction),
        `samples` sample times after the previous one: a few lost samples are bridged, since
        the windowed relation holds over any span and the integral steps over the gap."""
        rx, ry = rate
        speed = self.speed = math.hypot(rx, ry)
        last = self._last_rate
        if last is not None and samples == 1:
            # The noise of z_ij dot, from its sample-to-sample changes (the motion changes it
            # by |z_ij dot| omega Ts only): directions are believed above three of it.
            dx, dy = rx - last[0], ry - last[1]
            self._noise2 += _NOISE_GAIN * (0.5 * (dx * dx + dy * dy) - self._noise2)
        floor = max(self.threshold, 3.0 * math.sqrt(self._noise2))
        predicted: Vec | None = None
        measured: Vec | None = None            # set exactly when the edge is excited
        if not self.signed:
            self._step_unsigned(rate, speed, floor, samples)
            return
        if self.direction is not None:
            angle = 0.0 if self._pre_turned else self.omega * self.ts * samples
            self._pre_turned = False
            c, sn = math.cos(angle), math.sin(angle)
            ex, ey = self.direction
            predicted = (c * ex - sn * ey, sn * ex + c * ey)    # planar.rotate, inlined: every sample
        if speed > floor:
            # Stage 2: the measured direction Q zdot/|zdot|, up to sign.
            mx, my = -ry / speed, rx / speed
            if predicted is None:
                self.direction = (mx, my)
            else:
                if mx * predicted[0] + my * predicted[1] < 0.0:
                    mx, my = -mx, -my
                ix, iy = mx - predicted[0], my - predicted[1]         # the innovation
                if samples == 1:
                    self._innovation2 += _NOISE_GAIN * (ix * ix + iy * iy - self._innovation2)
                # Weighted by the sample's signal to noise: near the floor a direction is worth little.
                gain = self.gain * (1.0 - (floor / speed) ** 2)
                gx = predicted[0] + gain * ix
                gy = predicted[1] + gain * iy
                norm = math.hypot(gx, gy)
                self.direction = (gx / norm, gy / norm)
            measured = (mx, my)
            self.excited = True
        else:
            if predicted is not None:
                self.direction = predicted
            self.excited = False
            self._history.clear()

        self._integrate(rate, samples)
        if measured is not None:
            # The length fits the measured direction (turned to agree with the filtered one),
            # not the filtered one: the low-pass shrinks e(t) - e(t-W) when omega varies, by
            # 0.3-0.6 % at 50 Hz, and the windowed least squares averages the noise anyway.
            self._history.append((measured, self._integral))
            if len(self._history) > self.window:
                self._fit_length()

        # Stage 6 on this edge: omega_ij = -(z_ij . Q zdot) / |z_ij|^2 = -(e . Q zdot) / L.
        if not math.isnan(self.length) and self.direction is not None:
            ex, ey = self.direction
            self.omega = -(ex * -ry + ey * rx) / self.length

    def _step_unsigned(self, rate: Vec, speed: float, floor: float, samples: int) -> None:
        """A sample while the direction's sign is lost: the measured direction, its sign kept
        continuous from sample to sample, and a sign test on each full window. Over a window,
        e1 - e0 = u / L with u the integral of z_ij dot, so (e1 - e0).u sign(L) is |u|^2 / |L|
        with the right sign and minus that with the wrong one; the windows' sum decides once it
        stands four of its noise deviations clear of zero (at once without noise)."""
        rx, ry = rate
        self._pre_turned = False
        self._integrate(rate, samples)
        if speed <= floor:
            self.excited = False
            self._history.clear()
            return
        self.excited = True
        mx, my = -ry / speed, rx / speed
        if self._history:
            px, py = self._history[-1][0]
            if mx * px + my * py < 0.0:
                mx, my = -mx, -my
        self.direction = (mx, my)
        self._history.append(((mx, my), self._integral))
        if len(self._history) <= self.window:
            return
        (e0x, e0y), (i0x, i0y) = self._history[0]
        i1x, i1y = self._integral
        ux, uy = i1x - i0x, i1y - i0y
        uu = ux * ux + uy * uy
        agreement = (mx - e0x) * ux + (my - e0y) * uy
        self._sign_sum += agreement if self.length > 0.0 else -agreement
        # Each end's direction has a noise of about sigma / speed per axis, sigma^2 = _noise2.
        self._sign_var += 2.0 * self._noise2 / (speed * speed) * uu
        total = self._sign_sum
        if total == 0.0 or total * total <= 16.0 * self._sign_var:
            return
        self.signed = True
        if total < 0.0:
            self.direction = (-mx, -my)
            self._history = deque((((-ex, -ey), i) for (ex, ey), i in self._history), maxlen=self.window + 1)
        ex, ey = self.direction
        self.omega = -(ex * -ry + ey * rx) / self.length

    def _integrate(self, rate: Vec, samples: int) -> None:
        """The running integral of z_ij dot, by the trapezoid rule over `samples` sample times."""
        last = self._last_rate
        if last is not None:
            half = 0.5 * self.ts * samples
            self._integral = (self._integral[0] + half * (rate[0] + last[0]),
                              self._integral[1] + half * (rate[1] + last[1]))
        self._last_rate = rate

    def _fit_length(self) -> None:
        (e0x, e0y), (i0x, i0y) = self._history[0]
        (e1x, e1y), (i1x, i1y) = self._history[-1]
        ux, uy = i1x - i0x, i1y - i0y
        dx, dy = e1x - e0x, e1y - e0y
        self._fits += 1
        if self._fits == 2 * self.window:
            # The direction's low-pass had no rate to turn its prediction by until a first
            # length was known, and lagged the edge: the windows of that time are dropped.
            self._suu = self._sue = 0.0
        self._suu += ux * ux + uy * uy
        self._sue += ux * dx + uy * dy
        if self._sue == 0.0:
            return
        length = self._suu / self._sue
        self.length = max(-self.limit, min(self.limit, length))
        self._track_settling()

    def _track_settling(self) -> None:
        if self.settled:
            return
        if abs(self.length - self._settle_ref) <= self.settle_tol:
            self._settle_count += 1
            if self._settle_count >= self.settle_samples:
                self.settled = True
        else:
            self._settle_ref = self.length
            self._settle_count = 0
