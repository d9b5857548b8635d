"""Percentiles of a long stream of latencies in fixed memory: counts in logarithmic bins.

An hour at 200 Hz with 6 robots is over four million latencies; 100 bins per decade from
1 µs to 1000 s give every percentile to within 2.3 % of its value, in a few kilobytes.
"""
import math

_LOW = 1e-6
_DECADES = 9
_PER_DECADE = 100


class LogHistogram:
    def __init__(self):
        self.counts = [0] * (_DECADES * _PER_DECADE + 2)     # below the range, the bins, above it
        self.total = 0

    def add(self, value: float) -> None:
        if not value > _LOW:          # NaN, negative (clocks), or tiny
            index = 0
        else:
            index = min(len(self.counts) - 1, 1 + int(math.log10(value / _LOW) * _PER_DECADE))
        self.counts[index] += 1
        self.total += 1

    def merge(self, other: "LogHistogram") -> None:
        self.counts = [a + b for a, b in zip(self.counts, other.counts)]
        self.total += other.total

    def percentile(self, q: float) -> float:
        """The q-th percentile (0-100), the middle of its bin; NaN when empty."""
        if not self.total:
            return math.nan
        rank = q / 100.0 * (self.total - 1)
        seen = 0
        for index, count in enumerate(self.counts):
            seen += count
            if seen > rank:
                if index == 0:
                    return _LOW
                return _LOW * 10 ** ((index - 0.5) / _PER_DECADE)
        return _LOW * 10 ** _DECADES
