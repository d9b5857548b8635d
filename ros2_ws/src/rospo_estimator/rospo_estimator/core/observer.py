"""Stage 9: nonlinear observer of z_C and J (Franchi, Petitti, Rizzo 2014), with optional friction.

Plant, with x = (x1, x2) = z_C, x3 = omega, x4 = 1/J, inputs (u1, u2) = f~, u3 = eta~:
    x1' = -x2 x3,  x2' = x1 x3,  x3' = x4 (x1 u2 - x2 u1 + u3 - b x3 - c sgn x3),  x4' = 0
The observer runs in chi = (x1 x4, x2 x4, x3, x4/k, b x4, c x4); b and c are the rotational
viscous and Coulomb friction, estimated only when asked (the thesis model has neither, which is
why its J came out near 1.36 instead of 0.6156 on a platform with strong wheel friction).
With e = chi - chi_hat and V = (e1^2 + e2^2 + e3^2 + e4^2 + e5^2/g5 + e6^2/g6) / 2,
V' = -k_e e3^2. Each step is the implicit midpoint rule over one sample: the forces are held
over the sample (zero-order hold, as the actuators are), the output is taken at the midpoint.
It is second order (the thesis' backward Euler is first order and lags the rotation of z_C by
half a sample), and, the system being affine in chi_hat with a skew part, the step is a Cayley
map: the difference of any two observers never grows in V's norm. The linear solve is done in
closed form.
"""
import math

from .friction import RATE_EPS, smooth_sign

SCHEMES = ("midpoint", "backward_euler")   # backward_euler: the thesis' Simulink solver


class LoadObserver:
    def __init__(self, sample_time: float, ke: float, k: float, friction: str,
                 friction_gain: float, initial_inertia: float, initial_rate: float = 0.0,
                 scheme: str = "midpoint"):
        if scheme not in SCHEMES:
            raise ValueError(f"observer scheme must be one of {SCHEMES}, got {scheme!r}")
        self.scheme = scheme
        self.h = sample_time
        self.ke = ke
        self.k = k
        self.g5 = friction_gain if friction in ("viscous", "viscous_coulomb") else 0.0
        self.g6 = friction_gain if friction == "viscous_coulomb" else 0.0
        self.state = [0.0, 0.0, initial_rate, 1.0 / (k * initial_inertia), 0.0, 0.0]
        self._last_rate: float | None = None

    def step(self, rate: float, force: tuple[float, float], torque: float) -> None:
        """Advance one sample: rate is omega at its end, force and torque held over it."""
        if self._last_rate is None:
            self._last_rate = rate
            return
        midpoint = self.scheme == "midpoint"
        y = 0.5 * (self._last_rate + rate) if midpoint else rate
        self._last_rate = rate
        ke, k, g5, g6 = self.ke, self.k, self.g5, self.g6
        c1, c2, c3, c4, c5, c6 = self.state
        u1, u2 = force
        u3 = torque
        s = smooth_sign(y, RATE_EPS)
        h = self.h
        e3 = y - c3
        # rhs = chi + (h/2) M chi + h c  ==  chi + h f(chi) - (h/2) M chi
        f1 = -c2 * y + u2 * e3
        f2 = c1 * y - u1 * e3
        f3 = c1 * u2 - c2 * u1 + k * c4 * u3 - c5 * y - c6 * s + ke * e3
        f4 = k * u3 * e3
        f5 = -g5 * y * e3
        f6 = -g6 * s * e3
        m1 = -y * c2 - u2 * c3
        m2 = y * c1 + u1 * c3
        m3 = u2 * c1 - u1 * c2 - ke * c3 + k * u3 * c4 - y * c5 - s * c6
        m4 = -k * u3 * c3
        m5 = g5 * y * c3
        m6 = g6 * s * c3
        # midpoint: (I - h/2 M) n = chi + h f - h/2 M chi; backward Euler: (I - h M) n = chi + h f - h M chi
        hh = 0.5 * h if midpoint else h
        b1 = c1 + h * f1 - hh * m1
        b2 = c2 + h * f2 - hh * m2
        b3 = c3 + h * f3 - hh * m3
        b4 = c4 + h * f4 - hh * m4
        b5 = c5 + h * f5 - hh * m5
        b6 = c6 + h * f6 - hh * m6
        # Solve (I - hh M) n = b: rows 1-2 and 4-6 give n in terms of n3, row 3 gives n3.
        hk3 = hh * k * u3
        a = hh * y
        d = 1.0 + a * a
        pp1 = (b1 - a * b2) / d
        qq1 = (-hh * u2 - a * hh * u1) / d
        pp2 = (a * b1 + b2) / d
        qq2 = (-a * hh * u2 + hh * u1) / d
        coef = (1.0 + hh * ke - hh * u2 * qq1 + hh * u1 * qq2 + hk3 * hk3
                + hh * hh * g5 * y * y + hh * hh * g6 * s * s)
        rhs = b3 + hh * u2 * pp1 - hh * u1 * pp2 + hk3 * b4 - hh * y * b5 - hh * s * b6
        n3 = rhs / coef
        self.state = [pp1 + qq1 * n3, pp2 + qq2 * n3, n3, b4 - hk3 * n3,
                      b5 + hh * g5 * y * n3, b6 + hh * g6 * s * n3]

    def lyapunov(self, other: "LoadObserver") -> float:
        """V of the difference between two observers (the error to the truth when other is exact)."""
        e = [a - b for a, b in zip(self.state, other.state)]
        v = e[0] ** 2 + e[1] ** 2 + e[2] ** 2 + e[3] ** 2
        if self.g5:
            v += e[4] ** 2 / self.g5
        if self.g6:
            v += e[5] ** 2 / self.g6
        return 0.5 * v

    @property
    def inertia(self) -> float:
        c4 = self.state[3]
        return 1.0 / (self.k * c4) if c4 > 0.0 else math.nan

    @property
    def com_offset(self) -> tuple[float, float]:
        """z_C = p_G - p_C."""
        j = self.inertia
        return (self.state[0] * j, self.state[1] * j)

    @property
    def rotational_friction(self) -> tuple[float, float]:
        """(viscous N m s, Coulomb N m)."""
        j = self.inertia
        return (self.state[4] * j, self.state[5] * j)
