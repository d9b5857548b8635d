"""The operator's twist reference, in three styles; all keep omega of one sign at first.

`reference(t)` returns (v_d, dv_d, omega_d, domega_d) as plain floats: v_d and dv_d are (x, y).
"""
import math
import random

from rospo_estimator.sim.scenario import Operator


def smoothstep(s: float) -> tuple[float, float]:
    """Value and derivative of 3s^2 - 2s^3 on [0, 1]."""
    s = min(1.0, max(0.0, s))
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


class Reference:
    def __init__(self, op: Operator, duration: float):
        self.op = op
        self.duration = duration
        rng = random.Random(op.seed)
        self._phase = [rng.uniform(0, 2 * math.pi) for _ in range(4)]
        self._segments = []           # piecewise: (start, v_x, v_y, omega)
        if op.style == "piecewise":
            t = 0.0
            while t < duration + 10.0:
                spin = t < op.spin_until
                om = op.rate * (rng.uniform(0.5, 1.0) if spin else rng.uniform(-1.0, 1.0))
                self._segments.append((t, op.speed * rng.uniform(-1, 1), op.speed * rng.uniform(-1, 1), om))
                t += rng.uniform(2.0, 5.0)

    def __call__(self, t: float):
        style = self.op.style
        if style == "spin_wobble":
            return self._spin_wobble(t)
        if style == "piecewise":
            return self._piecewise(t)
        return self._chirp(t)

    def _spin_wobble(self, t: float):
        op, ph = self.op, self._phase
        a, w1, w2 = op.speed, 2 * math.pi / 9.0, 2 * math.pi / 13.0
        v = (a * math.sin(w1 * t + ph[0]), a * math.sin(w2 * t + ph[1]))
        dv = (a * w1 * math.cos(w1 * t + ph[0]), a * w2 * math.cos(w2 * t + ph[1]))
        r, w3 = op.rate, 2 * math.pi / 7.0
        if t < op.spin_until:
            return v, dv, r * (1.0 + 0.375 * math.sin(w3 * t)), r * 0.375 * w3 * math.cos(w3 * t)
        s = t - op.spin_until
        w4, w5 = 2 * math.pi / 11.0, 2 * math.pi / 3.7
        ramp, dramp = (s / 2.0, 0.5) if s < 2.0 else (1.0, 0.0)
        # Starts where the spin phase ends (continuous), then swings through zero.
        r0 = r * (1.0 + 0.375 * math.sin(w3 * op.spin_until))
        om = r0 * math.cos(w4 * s) + 0.44 * r * math.sin(w5 * s) * ramp
        dom = -r0 * w4 * math.sin(w4 * s) + 0.44 * r * (w5 * math.cos(w5 * s) * ramp + math.sin(w5 * s) * dramp)
        return v, dv, om, dom

    def _piecewise(self, t: float):
        """Held values, with a 1 s smooth transition at the start of each segment."""
        segs = self._segments
        i = max(0, min(len(segs) - 1, next((k for k, s in enumerate(segs) if s[0] > t), len(segs)) - 1))
        start, *now = segs[i]
        before = segs[i - 1][1:] if i > 0 else now
        blend, dblend = smoothstep((t - start) / 1.0)
        val = [b + blend * (n - b) for b, n in zip(before, now)]
        der = [dblend * (n - b) for b, n in zip(before, now)]
        return (val[0], val[1]), (der[0], der[1]), val[2], der[2]

    def _chirp(self, t: float):
        """Frequencies sweeping up linearly over the run: slow at first, faster later."""
        op, ph, T = self.op, self._phase, self.duration
        def sweep(f0, f1, phase):
            k = (f1 - f0) / T
            arg = 2 * math.pi * (f0 * t + 0.5 * k * t * t) + phase
            return math.sin(arg), math.cos(arg) * 2 * math.pi * (f0 + k * t)
        sx, dsx = sweep(0.03, 0.25, ph[0])
        sy, dsy = sweep(0.05, 0.2, ph[1])
        v, dv = (op.speed * sx, op.speed * sy), (op.speed * dsx, op.speed * dsy)
        sw, dsw = sweep(0.05, 0.4, ph[2])
        if t < op.spin_until:
            return v, dv, op.rate * (1.0 + 0.4 * sw), op.rate * 0.4 * dsw
        # Blend from the spinning reference to a zero-mean chirp over 3 s.
        blend, dblend = smoothstep((t - op.spin_until) / 3.0)
        om = op.rate * ((1.0 - blend) * (1.0 + 0.4 * sw) + blend * 1.2 * sw)
        dom = op.rate * (-dblend / 3.0 * (1.0 + 0.4 * sw) + (1.0 - blend) * 0.4 * dsw
                         + 1.2 * (dblend / 3.0 * sw + blend * dsw))
        return v, dv, om, dom
