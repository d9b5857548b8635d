"""Simulated runs shared by the tests: one per scenario per session."""
import functools


@functools.lru_cache(maxsize=None)
def simulated(name: str):
    from rospo_estimator.sim.platform import PlatformSimulator
    from rospo_estimator.sim.scenario import SCENARIOS
    return PlatformSimulator(SCENARIOS[name]).run()
