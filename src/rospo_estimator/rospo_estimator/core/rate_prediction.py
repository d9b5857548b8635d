"""The rate carried forward to the time the robot's state describes.

Each edge's rate describes the newest sample both of its ends have sent: one sample back in
lockstep, D back when the neighbour's messages come D late. Everything that turns with the
load is turned by the rate, so a rate D samples old turns it wrong by D Ts times the angular
acceleration, and robots whose edges are old by different amounts turn their states by
different angles (the network mean of the centroid states drifts). A straight line through
the last rates, over as many samples as it is carried forward (at least four), carries it:
longer lines average more noise but bend less with the load.
"""
from collections import deque

_MIN_POINTS = 4


class RatePrediction:
    def __init__(self, keep: int):
        self._points: deque[tuple[int, float]] = deque(maxlen=max(_MIN_POINTS, keep))

    def reset(self) -> None:
        self._points.clear()

    def add(self, stamp_ns: int, omega: float) -> None:
        """The rate of the data of this stamp (a stamp seen before replaces its rate)."""
        points = self._points
        if points and stamp_ns <= points[-1][0]:
            if stamp_ns < points[-1][0]:
                return
            points.pop()
        points.append((stamp_ns, omega))

    def at(self, stamp_ns: int, sample_ns: int) -> float:
        """The rate at stamp_ns: the newest one where that is not later, else the line's."""
        points = self._points
        newest_stamp, newest = points[-1]
        ahead = stamp_ns - newest_stamp
        if ahead <= 0 or ahead > len(points) * sample_ns:
            return newest       # not behind, or too far behind for a line to say
        use = min(len(points), max(_MIN_POINTS, round(ahead / sample_ns)))
        if use < _MIN_POINTS:
            return newest
        # Least squares line in time relative to the newest point (seconds, well scaled).
        st = stt = so = sto = 0.0
        for index in range(len(points) - use, len(points)):
            stamp, omega = points[index]
            t = (stamp - newest_stamp) * 1e-9
            st += t
            stt += t * t
            so += omega
            sto += t * omega
        det = use * stt - st * st
        if det <= 0.0:
            return newest
        slope = (use * sto - st * so) / det
        intercept = (so - slope * st) / use
        return intercept + slope * ahead * 1e-9
