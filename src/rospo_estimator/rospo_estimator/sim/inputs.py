"""Per-robot measurements of a simulated trajectory, as the bridge would hand them to the agents."""
from rospo_estimator.core.messages import Measurement
from rospo_estimator.sim.platform import Trajectory, measured_forces


def agent_samples(traj: Trajectory, agents=None) -> list[dict[int, Measurement]]:
    n = traj.scenario.num_turrets
    agents = list(agents or range(1, n + 1))
    forces = measured_forces(traj)
    velocities = traj.measured["v_i"]
    stamps = traj.stamps_ns
    out = []
    for k in range(len(stamps)):
        stamp = int(stamps[k])
        out.append({a: Measurement(stamp, (float(velocities[k, a - 1, 0]), float(velocities[k, a - 1, 1])),
                                   (float(forces[k, a - 1, 0]), float(forces[k, a - 1, 1])), 0.0)
                    for a in agents})
    return out
