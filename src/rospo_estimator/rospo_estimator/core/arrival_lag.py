"""How late a neighbour's messages lately arrive, in samples: the delay the consensus must be stable for.

A delayed consensus step needs a smaller gain the longer the delay lasts, but only a delay
that lasts: one stall (a process off the CPU for 50 samples) cannot make it oscillate. Taking
the largest lag seen, and letting it come down slowly, held the gain at 2-40 % of its value for
a whole live run after a few stalls; the running sums then tracked the rotating force and
torque so slowly that every robot fitted a z_C 2-4 std off (6 robots at 200 Hz, 3 runs of
11). So the lag is a high quantile of the recent arrivals: a few late ones do not count, a
delay that holds for a few per cent of the window does.
"""
from collections import deque

MAX_LAG = 64          # lags are counted up to this many samples (larger ones count as it)


class ArrivalLag:
    def __init__(self, window: int, quantile: float = 0.95, every: int = 8):
        self._window: deque[int] = deque()
        self._size = max(1, window)
        self._counts = [0] * (MAX_LAG + 1)
        # Arrivals that may be later than the lag: of a whole window from the start, since the
        # first arrivals after start-up are often late.
        self._allowed_later = int((1.0 - quantile) * self._size)
        self._every = max(1, every)
        self._since = 0
        self.value = 1            # as in lockstep: the last sample's message

    def add(self, lag: int) -> None:
        """One step's oldest new message was `lag` samples old (1: the last sample's)."""
        lag = min(MAX_LAG, max(1, lag))
        window, counts = self._window, self._counts
        window.append(lag)
        counts[lag] += 1
        if len(window) > self._size:
            counts[window.popleft()] -= 1
        self._since += 1
        # Up at once when it must (this lag is already held by more than the quantile allows
        # above the current value); otherwise worked out again every few arrivals.
        if self._since >= self._every or lag > self.value:
            self._since = 0
            self.value = self._quantile()

    def _quantile(self) -> int:
        """The smallest lag L with at most (1 - quantile) of a window later than L."""
        allowed = self._allowed_later
        later = 0
        counts = self._counts
        for lag in range(MAX_LAG, 1, -1):
            later += counts[lag]
            if later > allowed:
                return lag
        return 1
