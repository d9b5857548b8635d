"""Stages 7-8: discrete dynamic average consensus (Zhu & Martinez 2010), cascaded, in running-sum form.

The textbook update x_i(k) = x_i(k-1) + sum_j W_ij (x_j(k-1) - x_i(k-1)) + r_i(k) - r_i(k-1)
tracks the network mean of r_i with an error of order (r_i(k) - r_i(k-1)) / (1 - lambda_2(W)).
On a rotating load that is several percent: each robot's force and torque term carries large
parts that turn with the body and cancel only in the sum. Cascading m such stages, stage s
averaging the output of stage s-1, keeps the sum exact at every stage and shrinks the error to
order of the m-th difference of r (Zhu & Martinez' higher-order estimator).

Each stage is written with running sums X_i(k) = sum_{l<=k} x_i(l):
    x_i(k) = r_i(k) + sum_j W_ij (X_j(m) - X_i(m)),
with m the newest sample both robots have a sum for (k-1 when nothing is late). It is the same
recursion when nothing is lost, but what robot j has sent is never lost: a missing or late
message only delays its share. Taking both sums at the same sample matters: mixing X_j(k) with
X_i(k-1) would be off by W_ij x_j, a third of the mean, at every step the timing stays skewed.
For the same reason a robot whose input samples were lost adds its output once for each sample
time it missed (held): its sums stay sums over sample times, comparable with its neighbours'.

The first `leading` channels can run more stages than the others, `leading_order` in all:
for references whose tracking error matters most (the net wrench the fits take), while the
others (the centroid, the counts) keep fewer, whose error is smaller than the noise more
stages would pass through.

`single` more channels, after the cascaded ones, have one stage only: for references that
change slowly (the fits' normal equations, which pool_rotation averages), where one stage
tracks well and more would only cost bytes.
"""


class AverageConsensus:
    def __init__(self, dimension: int, order: int = 1, single: int = 0, leading: int = 0, leading_order: int = 0):
        if order < 1:
            raise ValueError(f"consensus order must be at least 1, got {order}")
        if not 0 <= leading <= dimension:
            raise ValueError(f"leading channels must be within the {dimension} cascaded ones, got {leading}")
        extra = max(0, leading_order - order) if leading else 0
        self.dimension = dimension
        self.order = order
        self.single = single
        # The channels each stage runs over, in the order of their sums in the flow.
        self._spans = ([(0, dimension)] * order + [(0, leading)] * extra
                       + ([(dimension, dimension + single)] if single else []))
        self.value = [0.0] * (dimension + single)           # the estimated means: each channel's last stage's
        # running sums of every stage, sent to neighbours
        self.flow = [0.0] * (dimension * order + leading * extra + single)

    def step(self, reference: list[float], neighbor_flows, samples: int = 1) -> list[float]:
        """reference: r_i(k), the cascaded channels' then the single ones; neighbor_flows: per
        live neighbour (W_ij, X_j, X_i) with both sums of the same sample, or (W_ij, X_j) to
        pair X_j with this robot's latest sums; `samples` sample times since the last step
        (more where input samples were lost)."""
        own: list[float] = self.flow
        # Typed lists, each flow copied once: the compiled core then reads and adds unboxed
        # floats instead of going through the generic protocols (the same sums, in the same
        # order: bit for bit the values of before).
        pairs: list[tuple[float, list[float], list[float]]] = []
        for f in neighbor_flows:
            pairs.append((float(f[0]), list(f[1]), list(f[2]) if len(f) > 2 else own))
        value: list[float] = list(reference)
        flow: list[float] = []
        c = 0
        if len(pairs) == 2:
            # Degree 2 (rings, paths) written out: a third less time than the loop below in
            # this CPython, the same sums in the same order.
            w1, t1, m1 = pairs[0]
            w2, t2, m2 = pairs[1]
            for first, last in self._spans:
                for d in range(first, last):
                    x = value[d] + w1 * (t1[c] - m1[c]) + w2 * (t2[c] - m2[c])
                    value[d] = x
                    flow.append(own[c] + x)
                    c += 1
        else:
            for first, last in self._spans:
                c = _stage(value, pairs, own, flow, first, last, c)
        if samples != 1:
            stepped = flow
            flow = [o + samples * (f - o) for o, f in zip(own, stepped)]
        self.value = value
        self.flow = flow
        return value


def _stage(value: list[float], pairs: list[tuple[float, list[float], list[float]]], own: list[float],
           flow: list[float], first: int, last: int, c: int) -> int:
    """One stage over channels first..last-1, whose running sums start at flow index c: each
    value corrected by its neighbours' differences, its new sum appended to flow. Returns the
    next index."""
    for d in range(first, last):
        x = value[d]
        for weight, theirs, mine in pairs:
            x += weight * (theirs[c] - mine[c])
        value[d] = x
        flow.append(own[c] + x)
        c += 1
    return c
