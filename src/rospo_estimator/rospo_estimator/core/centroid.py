"""Stage 5: distributed centroid estimate z_i = p_i - p_G (Aragues et al. 2012).

    z_i(t+1) = z_i(t) + sum_j W_ij (z_j(t) + z_ij(t) - z_i(t))

keeps sum_i z_i = 0 as long as the two ends of an edge use opposite edge vectors, so each end
uses the same agreed value (z_ij - z_ji)/2 from the pair it and its neighbour sent. Because z_i
turns with the load, the state is turned by omega*Ts every sample; without that, one consensus
step per sample lags the rotation by about omega Ts / (1 - lambda_2(W)) radians.
"""
from rospo_estimator.core.planar import Vec, rotate


def agreed_edge(own: Vec, theirs: Vec, omega: float, lag: float) -> Vec:
    """Both ends' estimates of z_ij combined, turned forward by the time they are old."""
    mid = (0.5 * (own[0] - theirs[0]), 0.5 * (own[1] - theirs[1]))
    return rotate(mid, omega * lag) if lag else mid


class CentroidConsensus:
    def __init__(self, sample_time: float, rotate_with_rate: bool):
        self.ts = sample_time
        self.rotate_with_rate = rotate_with_rate
        self.value: Vec = (0.0, 0.0)

    def step(self, terms: list[tuple[float, Vec, Vec]], omega: float, samples: int = 1) -> Vec:
        """terms: (W_ij, z_j - z_i, agreed z_ij) for each neighbour heard, the difference from
        a pair of messages of the same sample, turned to the time this state describes;
        `samples` sample times since the last step (more where input samples were lost).

        Both ends take z_j - z_i from the same pair, so their corrections cancel in the sum
        even when the pair is old: with the current z_i and a z_j D samples old instead, the
        sum drifts (by 2 cm within seconds at D = 10), and every robot's z_i with it."""
        ax, ay = self.value
        for weight, (dx, dy), (ex, ey) in terms:
            ax += weight * (dx + ex)
            ay += weight * (dy + ey)
        if self.rotate_with_rate:
            ax, ay = rotate((ax, ay), omega * self.ts * samples)
        self.value = (ax, ay)
        return self.value
