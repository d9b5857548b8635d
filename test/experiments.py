"""Small simulated experiments written to disk for the system tests."""
import functools
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@functools.lru_cache(maxsize=None)
def experiment(scenario: str, duration: float) -> Path:
    from rospo_estimator.io.experiment import write_experiment
    from rospo_estimator.sim.platform import PlatformSimulator
    from rospo_estimator.sim.scenario import SCENARIOS, ring_scenario
    out = Path(tempfile.mkdtemp(prefix=f"rospo-{scenario}-"))
    if scenario.startswith("ring_"):       # ring_<n>: n turrets around the ROSPO load, over a ring
        chosen = ring_scenario(int(scenario[5:]), duration=duration)
    else:
        chosen = SCENARIOS[scenario].with_(duration=duration)
    write_experiment(PlatformSimulator(chosen).run(), out)
    return out


def rospo(*args, timeout=600) -> subprocess.CompletedProcess:
    """scripts/rospo in this environment (already set up by the test command)."""
    return subprocess.run([sys.executable, "-m", "rospo_estimator.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)
