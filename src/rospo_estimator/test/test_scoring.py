"""Scores summed up sample by sample equal the ones computed on whole arrays; truth read in rows
equals the truth file."""
import math

import numpy as np
import pytest

from scenarios import simulated
from rospo_estimator.core.graph import Graph
from rospo_estimator.core.network import NetworkRunner
from rospo_estimator.core.params import EstimatorParams
from rospo_estimator.evaluation import agent_metrics, estimate_arrays, spread
from rospo_estimator.scoring import ReferenceRow, RunScorer
from rospo_estimator.sim.inputs import agent_samples
from rospo_estimator.sim.reference import truth_reference


def _same(a, b, path=""):
    if isinstance(a, dict):
        assert sorted(a) == sorted(b), path
        for k in a:
            _same(a[k], b[k], f"{path}/{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert (a is None and b is None) or (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-9), \
            (path, a, b)
    else:
        assert a == b, (path, a, b)


@pytest.mark.parametrize("restart_at", [None, 2000])
def test_streamed_scores_equal_the_whole_run_scores(restart_at):
    """rospo_payload, first 40 s; with a robot restarted, so that NaN, re-convergence and the
    last-value rules are exercised too."""
    traj = simulated("rospo_payload")
    graph = Graph.build(range(1, 5), traj.scenario.edges)
    net = NetworkRunner(graph, EstimatorParams(num_agents=4, sample_time=1 / traj.scenario.rate_hz))
    samples = agent_samples(traj)[:4000]
    rows = []
    for k, sample in enumerate(samples):
        if k == restart_at:
            net.restart(2)
        rows.append(net.step(sample))
    ref = truth_reference(traj)
    n = len(rows)
    ref = type(ref)(t=ref.t[:n], mass=ref.mass, inertia=ref.inertia, z_c=ref.z_c[:n],
                    z_i={a: z[:n] for a, z in ref.z_i.items()}, omega=ref.omega[:n], v_c=ref.v_c[:n])
    columns = {a: estimate_arrays([r[a] for r in rows]) for a in graph.agents}
    whole = {str(a): agent_metrics(columns[a], ref, a) for a in graph.agents}

    scorer = RunScorer(graph.agents, n, ref.mass, ref.inertia, plot_points=500)
    for k, row in enumerate(rows):
        scorer.add(float(ref.t[k]), row, ReferenceRow(z_c=tuple(ref.z_c[k]), z_i={a: tuple(z[k]) for a, z in ref.z_i.items()},
                                                      omega=float(ref.omega[k]), v_c=tuple(ref.v_c[k])))
    streamed = scorer.metrics()
    _same(streamed["agents"], whole)
    for q in ("mass", "inertia", "z_c"):
        assert streamed["spread"][q] == pytest.approx(spread(columns, q), nan_ok=True)
    assert streamed["samples"] == n
    for a in graph.agents:                 # every value published counts, not only the last third
        err = np.abs(columns[a]["mass"] / ref.mass - 1.0)
        got = streamed["published"][str(a)]["mass"]
        assert got["fraction"] == pytest.approx(np.mean(np.isfinite(err)))
        shown = err[np.isfinite(err)]
        assert got["worst_error"] == pytest.approx(shown.max() if shown.size else np.nan, nan_ok=True)
        assert got["beyond_lab_target"] == int(np.sum(err > 0.05))
    kept, kept_ref = scorer.plot_data()
    assert len(kept_ref.t) <= 501 and kept_ref.t[-1] == ref.t[-1]      # every k-th sample and the last
    assert np.array_equal(kept[1]["mass"][-1:], columns[1]["mass"][-1:], equal_nan=True)


def test_truth_read_in_rows_equals_the_file(tmp_path):
    from rospo_estimator.io import truth as truth_io
    rng = np.random.default_rng(1)
    n = 10_001                                     # not a multiple of the chunk
    arrays = {"stamps_ns": np.arange(n, dtype=np.int64) * 10_000_000, "v_c": rng.normal(size=(n, 2)),
              "omega": rng.normal(size=n), "z_i": rng.normal(size=(n, 3, 2)), "z_c": rng.normal(size=(n, 2)),
              "mass": 3.5, "inertia": 0.25}
    path = tmp_path / "truth.npz"
    np.savez_compressed(path, **arrays)
    rows = list(truth_io.rows(path, chunk=1000))
    assert len(rows) == n
    for k in (0, 999, 1000, n - 1):
        stamp, v_c, omega, z_i, z_c = rows[k]
        assert stamp == arrays["stamps_ns"][k] and omega == arrays["omega"][k]
        assert np.array_equal(v_c, arrays["v_c"][k]) and np.array_equal(z_i, arrays["z_i"][k])
        assert np.array_equal(z_c, arrays["z_c"][k])
    assert truth_io.shapes(path)["z_i"] == (n, 3, 2)
    assert truth_io.scalars(path) == {"mass": 3.5, "inertia": 0.25}


def test_latency_percentiles_in_fixed_memory_are_within_their_bin():
    from rospo_estimator.histogram import LogHistogram
    rng = np.random.default_rng(2)
    values = rng.lognormal(mean=-4.0, sigma=1.0, size=50_000)      # around 18 ms
    hist = LogHistogram()
    for v in values:
        hist.add(float(v))
    for q in (50, 90, 99):
        assert hist.percentile(q) == pytest.approx(np.percentile(values, q), rel=0.025)
    assert math.isnan(LogHistogram().percentile(50))
