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
"""
import math
from collections import deque

from rospo_estimator.core.planar import Vec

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

    @property
    def position(self) -> Vec | None:
        """z_ij = p_i - p_j once the length has settled, else None."""
        direction = self.direction
        if not self.settled or direction is None:
            return None
        return (self.length * direction[0], self.length * direction[1])

    @property
    def signed_length(self) -> float:
        """The thesis' d_ij = -sign(omega) |z_ij|."""
        if math.isnan(self.length) or self.omega == 0.0:
            return math.nan
        return -math.copysign(abs(self.length), self.omega)

    def gap(self) -> None:
        """Too many samples were lost to bridge: the window starts again."""
        self._history.clear()
        self._last_rate = None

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
        if self.direction is not None:
            angle = self.omega * self.ts * samples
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
                # Weighted by the sample's signal to noise: near the floor a direction is worth little.
                gain = self.gain * (1.0 - (floor / speed) ** 2)
                gx = predicted[0] + gain * (mx - predicted[0])
                gy = predicted[1] + gain * (my - predicted[1])
                norm = math.hypot(gx, gy)
                self.direction = (gx / norm, gy / norm)
            measured = (mx, my)
            self.excited = True
        else:
            if predicted is not None:
                self.direction = predicted
            self.excited = False
            self._history.clear()

        if last is not None:
            half = 0.5 * self.ts * samples
            self._integral = (self._integral[0] + half * (rx + last[0]),
                              self._integral[1] + half * (ry + last[1]))
        self._last_rate = rate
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
