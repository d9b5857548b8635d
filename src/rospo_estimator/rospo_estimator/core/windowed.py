"""Running integrals over a sliding window, turned into least-squares rows every few samples.

Stages 9 and 11 are fitted in integral form: over a window [t-W, t], x(t) - x(t-W) against the
integrals of the signals, so that no noisy derivative is ever taken. This keeps the running sums
and, of the window's far ends, only the samples a row will start from: one in `stride` (a robot's
state stays in the cache; a 16-robot ring in one process was a fifth slower per step than a
4-robot one). The fits say what the rows are made of.
"""
from collections import deque


class WindowedIntegrals:
    def __init__(self, size: int, window_samples: int, stride: int):
        self.sums = [0.0] * size
        self.window = window_samples
        self.stride = max(1, stride)
        self._history: deque = deque()     # (sample index, point, sums) where a row will start
        self._index = 0                    # samples pushed since the last reset
        self._since_row = 0

    def reset(self) -> None:
        """A gap in the data: windows must not span it."""
        self._history.clear()
        self._index = 0
        self._since_row = 0

    def push(self, point: tuple[float, ...], increments: tuple[float, ...]) -> tuple | None:
        """Add one interval's integrals; `point` is the state at its end. Every `stride` samples,
        once a whole window is held, returns (point - point W ago, integrals over the window).
        Rows end at samples W + stride - 1 + j stride after a reset, so they start at
        stride - 1 + j stride: only those samples are kept."""
        prev: list[float] = self.sums
        sums = self.sums = [prev[i] + increments[i] for i in range(min(len(prev), len(increments)))]
        index = self._index
        self._index = index + 1
        stride = self.stride
        if index % stride == stride - 1:
            self._history.append((point, sums))
        if index < self.window:
            return None
        self._since_row += 1
        if self._since_row < stride:
            return None
        self._since_row = 0
        old_point: tuple[float, ...]
        old_sums: list[float]
        old_point, old_sums = self._history.popleft()      # sample index - W
        return (tuple([point[i] - old_point[i] for i in range(min(len(point), len(old_point)))]),
                [sums[i] - old_sums[i] for i in range(min(len(sums), len(old_sums)))])
