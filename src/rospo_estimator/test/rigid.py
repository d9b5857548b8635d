"""Analytic rigid-body motion for the stage tests: known z_ij, omega, contact velocities."""
import math


def contact_velocity(body_point, yaw, omega, v_c=(0.0, 0.0)):
    c, s = math.cos(yaw), math.sin(yaw)
    rx, ry = c * body_point[0] - s * body_point[1], s * body_point[0] + c * body_point[1]
    return (v_c[0] - omega * ry, v_c[1] + omega * rx), (rx, ry)


def spin(points, rate, ts, steps, yaw0=0.0):
    """Yield (k, yaw, omega, velocities, world offsets) for a load spinning at rate(t)."""
    yaw = yaw0
    for k in range(steps):
        omega = rate(k * ts)
        out = [contact_velocity(p, yaw, omega) for p in points]
        yield k, yaw, omega, [o[0] for o in out], [o[1] for o in out]
        # exact integration of yaw over the sample for a rate constant over it
        yaw += omega * ts
