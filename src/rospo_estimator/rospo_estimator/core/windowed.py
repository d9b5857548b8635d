"""Running integrals over a sliding window, turned into least-squares rows every few samples.

Stages 9 and 11 are fitted in integral form: over a window [t-W, t], x(t) - x(t-W) against the
integrals of the signals, so that no noisy derivative is ever taken. This keeps the running sums
and the window's two ends; the fits say what the rows are made of.
"""
from collections import deque


class WindowedIntegrals:
    def __init__(self, size: int, window_samples: int, stride: int):
        self.sums = [0.0] * size
        self.window = window_samples
        self.stride = max(1, stride)
        self._history: deque = deque(maxlen=window_samples + 1)
        self._since_row = 0

    def reset(self) -> None:
        """A gap in the data: windows must not span it."""
        self._history.clear()
        self._since_row = 0

    def push(self, point, increments) -> tuple | None:
        """Add one interval's integrals; `point` is the state at its end. Every `stride` samples,
        once a whole window is held, returns (point - point W ago, integrals over the window)."""
        sums = self.sums = [s + d for s, d in zip(self.sums, increments)]
        self._history.append((point, sums))
        if len(self._history) <= self.window:
            return None
        self._since_row += 1
        if self._since_row < self.stride:
            return None
        self._since_row = 0
        old_point, old_sums = self._history[0]
        return (tuple(a - b for a, b in zip(point, old_point)), [a - b for a, b in zip(sums, old_sums)])
