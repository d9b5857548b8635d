"""A moving average of several signals at once, against errors in variables in stages 9 and 11.

Stage 11 regresses v_C's change over a window on integrals of the net force, stage 9 the
rate's. Noise at the window's two ends biases the fitted mass (or J) towards zero, and more
data do not take it away. A moving average taken alike of v_C (the rate) and of every
integrand commutes with the linear law (m d/dt mean(v_C) = mean(f) - ...), so the fit stays
exact on exact data while the ends' noise shrinks by the average's length.
"""
import math
from collections import deque


class MovingAverage:
    def __init__(self, size: int, samples: int):
        self.size = size
        self.samples = max(1, int(samples))
        self._recent: deque = deque()
        self._sums = [0.0] * size
        self._since_exact = 0

    def reset(self) -> None:
        """A gap: the average starts again."""
        self._recent.clear()
        self._since_exact = 0

    def push(self, values: tuple[float, ...]) -> tuple[float, ...] | None:
        """The mean of the last `samples` values; None until that many came since the last
        reset (a shorter average would not be one filter throughout a fit's window). Running
        sums, summed anew once every `samples` pushes so that rounding does not build up.
        Index loops over typed lists, not zip: the compiled core then adds unboxed floats."""
        b = self.samples
        if b == 1:
            return tuple(values)
        recent = self._recent
        recent.append(values)
        prev: list[float] = self._sums
        sums: list[float]
        if len(recent) > b:
            old: tuple[float, ...] = recent.popleft()
            self._since_exact += 1
            if self._since_exact >= b:
                self._since_exact = 0
                sums = [math.fsum(v[i] for v in recent) for i in range(self.size)]
            else:
                sums = [prev[i] + values[i] - old[i] for i in range(min(len(prev), len(values), len(old)))]
        elif len(recent) == 1:
            sums = list(values)
        else:
            sums = [prev[i] + values[i] for i in range(min(len(prev), len(values)))]
        self._sums = sums
        if len(recent) < b:
            return None
        scale = 1.0 / b
        return tuple([scale * x for x in sums])
