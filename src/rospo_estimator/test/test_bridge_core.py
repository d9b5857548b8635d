"""The bridge's resampling: every agent's sample of a frame carries that frame's own velocity."""
import math

from rospo_estimator.io.bridge_core import BridgeCore, turret_force


def fed(lockstep):
    core = BridgeCore(1e-5, ["turret_1", "turret_2"], [0.0, 0.1], lockstep=lockstep)
    core.joint_state(0, ["turret_1_rotor", "turret_1_servo", "turret_2_rotor", "turret_2_servo", "wheel"],
                     [0.0, 0.5, 0.0, -0.5, 9.0], [300.0, 0.0, 310.0, 0.0, 9.0])
    core.platform_pose(0, 0.0, 0.0, math.sin(0.15), math.cos(0.15))
    return core


def test_live_waits_for_every_turret_of_the_frame():
    core = fed(lockstep=False)
    core.turret_twist(0, 0, 1.0, 0.0)
    core.turret_twist(1, 0, 2.0, 0.0)
    assert len(core.resolve()) == 1
    core.turret_twist(0, 10, 1.1, 0.0)            # turret_2's twist of frame 10 still in flight
    assert core.resolve() == []
    core.turret_twist(1, 10, 2.1, 0.0)
    (stamp, rows), = core.resolve()
    assert stamp == 10 and rows[1][0] == (2.1, 0.0)


def test_live_does_not_wait_past_the_next_frame():
    core = fed(lockstep=False)
    core.turret_twist(0, 0, 1.0, 0.0)
    core.turret_twist(0, 10, 1.1, 0.0)            # turret_2 lost frame 0
    (stamp, rows), = core.resolve()
    assert stamp == 0 and all(math.isnan(v) for v in rows[1][1])   # no velocity: the agent rejects it


def test_lockstep_waits_for_every_stream_and_computes_the_force():
    core = fed(lockstep=True)
    core.turret_twist(0, 10, 1.0, 0.0)
    core.turret_twist(1, 10, 2.0, 0.0)
    assert core.resolve() == []                   # joints and pose have not reached stamp 10
    core.joint_state(10, ["turret_2_rotor", "turret_2_servo", "turret_1_rotor", "turret_1_servo"],
                     [0.0, -0.5, 0.0, 0.5], [310.0, 0.0, 300.0, 0.0])
    core.platform_pose(10, 0.0, 0.0, math.sin(0.15), math.cos(0.15))
    (stamp, rows), = core.resolve()
    assert rows[0][1] == turret_force(1e-5, 300.0, 0.5, 0.0, 0.3)
    assert rows[1][1] == turret_force(1e-5, 310.0, -0.5, 0.1, 0.3)
