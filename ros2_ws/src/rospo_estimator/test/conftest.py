import functools
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))


@functools.lru_cache(maxsize=None)
def simulated(name: str):
    """One simulated run per scenario per session (a 90 s run takes a few seconds)."""
    from rospo_estimator.sim.platform import PlatformSimulator
    from rospo_estimator.sim.scenario import SCENARIOS
    return PlatformSimulator(SCENARIOS[name]).run()
