"""Whether a value has stayed within a tolerance of one value for a hold time.

A fit's standard deviation comes from its residuals, and cannot see every bias: rows of
windowed integrals are correlated, a z_C error leaks into the mass rows, and the first solves
after a fit becomes excited are the least sure. A value that has not moved by more than a
tolerance for seconds is one the data have settled; one that still moves is not yet a claim.
"""
import math


class Steady:
    """Anchored at the first value of a run of candidates; re-anchored where the value leaves
    the tolerance around the anchor, or where the run is broken."""

    def __init__(self, hold_ns: int):
        self.hold_ns = hold_ns
        self._since = 0
        self._anchor: tuple[float, ...] = ()

    @property
    def active(self) -> bool:
        return len(self._anchor) > 0

    def reset(self) -> None:
        self._anchor = ()

    def update(self, stamp: int, value: tuple[float, ...], tolerance: float) -> bool:
        """Whether the value has been steady for the hold, at this stamp (ns)."""
        if not self._anchor or math.dist(self._anchor, value) > tolerance:
            self._anchor, self._since = value, stamp
        return stamp - self._since >= self.hold_ns
