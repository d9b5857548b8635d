"""The simulator's truth as an evaluation reference."""
from rospo_estimator.evaluation import Reference
from rospo_estimator.sim.platform import Trajectory


def truth_reference(traj: Trajectory) -> Reference:
    sc = traj.scenario
    return Reference(t=traj.t, mass=sc.mass, inertia=sc.inertia, z_c=traj.z_c,
                     z_i={a: traj.z_i[:, a - 1] for a in range(1, sc.num_turrets + 1)},
                     omega=traj.omega, v_c=traj.v_c)
