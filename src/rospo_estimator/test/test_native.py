"""The compiled core (mypyc) is the Python core: same outputs, bit for bit, on the paths live
runs take (lockstep, a restart, a death, late and lost messages, lost inputs); it is the one
that runs after scripts/setup; and an edited source is never shadowed by an old build."""
import dataclasses
import hashlib
import os
import shutil
import subprocess
import sys

import pytest

from rospo_estimator import core
from rospo_estimator.core import native


def fingerprint() -> str:
    """A digest of every estimate and message of a run through faults (repr of a float is exact)."""
    from rospo_estimator.core.graph import Graph
    from rospo_estimator.core.network import LiveNetwork, NetworkRunner
    from rospo_estimator.core.params import EstimatorParams
    from rospo_estimator.sim.generator import scenario
    from rospo_estimator.sim.inputs import agent_samples
    from rospo_estimator.sim.platform import PlatformSimulator

    digest = hashlib.sha256()
    sc = scenario(1003, noise="lab")
    samples = agent_samples(PlatformSimulator(sc).run())
    n = sc.num_turrets
    graph = Graph.build(range(1, n + 1), sc.edges)
    params = EstimatorParams(num_agents=n, sample_time=1 / sc.rate_hz)
    lockstep = NetworkRunner(graph, params)
    live = LiveNetwork(graph, params, seed=3, max_delay=5, loss=0.1, input_loss=0.1)
    tree = LiveNetwork(graph, params.replace(totals="tree"), seed=3, max_delay=5, loss=0.1, input_loss=0.1)
    end = int(0.6 * len(samples))
    for k, sample in enumerate(samples[:end]):
        if k == end // 3:
            lockstep.restart(2)
            live.restart(2)
            tree.restart(2)
        if k == 2 * end // 3:
            lockstep.kill(n)
        for estimates in (lockstep.step(sample), live.step(sample), tree.step(sample)):
            for a in sorted(estimates):
                e = estimates[a]
                digest.update(repr(None if e is None else dataclasses.astuple(e)).encode())
        for a, message in sorted(lockstep.messages.items()):
            digest.update(repr(dataclasses.astuple(message)).encode())
    return digest.hexdigest()


def test_the_compiled_core_is_the_one_that_runs():
    if os.environ.get("ROSPO_PURE_PYTHON", "") not in ("", "0"):
        pytest.skip("ROSPO_PURE_PYTHON is set")
    assert core.COMPILED, core.PYTHON_REASON
    from rospo_estimator.core import agent
    assert not agent.__file__.endswith(".py")


def test_compiled_and_python_cores_agree_bit_for_bit():
    if not core.COMPILED:
        pytest.skip(f"only the Python core is here: {core.PYTHON_REASON}")
    env = dict(os.environ, ROSPO_PURE_PYTHON="1")
    python = subprocess.run([sys.executable, __file__], env=env, capture_output=True, text=True, check=True)
    assert python.stdout.split()[0] == "python"
    assert python.stdout.split()[1] == fingerprint()


def test_an_edited_source_runs_as_python_and_says_so(tmp_path, monkeypatch, capsys):
    if not core.COMPILED:
        pytest.skip(f"only the Python core is here: {core.PYTHON_REASON}")
    for name in native.COMPILED_MODULES:
        shutil.copy(native._HERE / f"{name}.py", tmp_path / f"{name}.py")
    monkeypatch.setattr(native, "_HERE", tmp_path)
    assert native.why_python() is None
    with open(tmp_path / "edge.py", "a") as f:
        f.write("# an edit\n")
    assert native.why_python() == "core/edge.py differs from the source that was compiled"
    monkeypatch.setattr(sys, "meta_path", list(sys.meta_path))
    assert native.select() is not None
    assert "running the Python core" in capsys.readouterr().err
    spec = sys.meta_path[0].find_spec(f"{native.PACKAGE}.edge")
    assert spec.origin == str(tmp_path / "edge.py")
    assert sys.meta_path[0].find_spec(f"{native.PACKAGE}.network") is None   # never compiled


@pytest.mark.parametrize("totals", ["consensus", "tree"])
def test_the_core_holds_no_object_per_sample(totals):
    """Every object of the core's own types that a run holds at its middle, it holds at its end
    (one more per robot at most: a fit made late). mypyc once leaked a reference per row on
    `x, y = obj.prop if obj.fit is not None else (0.0, 0.0)`: every Fit stayed alive, 14 MB
    in a 4 minute bag, and the Python core, which agrees bit for bit, never showed it."""
    import collections
    import gc
    from rospo_estimator.core.graph import Graph
    from rospo_estimator.core.network import LiveNetwork
    from rospo_estimator.core.params import EstimatorParams
    from rospo_estimator.sim.generator import scenario
    from rospo_estimator.sim.inputs import agent_samples
    from rospo_estimator.sim.platform import PlatformSimulator

    def census():
        gc.collect()
        return collections.Counter(type(o).__qualname__ for o in gc.get_objects()
                                   if str(type(o).__dict__.get("__module__", "")).startswith(native.PACKAGE))

    sc = scenario(1003, noise="lab")
    samples = agent_samples(PlatformSimulator(sc).run())
    n = sc.num_turrets
    graph = Graph.build(range(1, n + 1), sc.edges)
    live = LiveNetwork(graph, EstimatorParams(num_agents=n, sample_time=1 / sc.rate_hz, totals=totals), seed=3,
                       max_delay=5, loss=0.1, input_loss=0.1)
    middle = None
    for k, sample in enumerate(samples):
        live.step(sample)
        if k == len(samples) // 2:
            middle = census()
    end = census()
    # Rows waiting for the tree's totals: as many as tree_max_lag holds, at most, per robot.
    bound = {"_FitRecord": n * live.params.samples(live.params.tree_max_lag)}
    grown = {name: end[name] - middle[name] for name in end
             if end[name] > middle[name] + n and end[name] > bound.get(name, 0)}
    assert middle["Fit"] > 0 and not grown, grown


if __name__ == "__main__":
    print("compiled" if core.COMPILED else "python", fingerprint())
