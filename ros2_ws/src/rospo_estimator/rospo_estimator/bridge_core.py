"""The hardware bridge's arithmetic, free of ROS: rotor speed and servo angle to a world force.

|f| = k w^2 along the servo angle (plus offset) in the platform frame, turned by the yaw.
"""
import math


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def turret_force(thrust_coefficient: float, rotor_speed: float, servo: float, offset: float,
                 yaw: float) -> tuple[float, float]:
    magnitude = thrust_coefficient * rotor_speed * rotor_speed
    angle = servo + offset + yaw
    return (magnitude * math.cos(angle), magnitude * math.sin(angle))


def rotor_joint(turret: str) -> str:
    return f"{turret}_rotor"


def servo_joint(turret: str) -> str:
    return f"{turret}_servo"
