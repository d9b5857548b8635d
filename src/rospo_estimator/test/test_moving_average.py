"""The moving average the fits take of their state and integrands (moving_average.py)."""
import math
import random

from rospo_estimator.core.moving_average import MovingAverage


def test_mean_of_the_last_samples_once_that_many_came_and_again_after_a_reset():
    rng = random.Random(3)
    avg = MovingAverage(2, 5)
    values = [(rng.uniform(-1, 1), 1e6 + rng.uniform(-1, 1)) for _ in range(400)]
    for k, v in enumerate(values):
        out = avg.push(v)
        if k < 4:
            assert out is None
            continue
        window = values[k - 4:k + 1]
        for i in (0, 1):
            # Running sums, summed anew every 5 samples: no rounding builds up on a large offset.
            assert math.isclose(out[i], math.fsum(w[i] for w in window) / 5, rel_tol=0, abs_tol=1e-9)
    avg.reset()
    assert [avg.push((1.0, 2.0)) for _ in range(4)] == [None] * 4
    assert avg.push((6.0, 2.0)) == (2.0, 2.0)


def test_one_sample_is_no_average():
    avg = MovingAverage(3, 1)
    assert avg.push((1.0, 2.0, 3.0)) == (1.0, 2.0, 3.0)
