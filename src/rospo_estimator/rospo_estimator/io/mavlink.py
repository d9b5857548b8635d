"""MAVLink 2 input of the bridge (ArduPilot dialect), interfaces.md section 4.

ESC_TELEMETRY_1_TO_4 / _5_TO_8 give rotor rpm, SERVO_OUTPUT_RAW the servo PWM (turned into an
angle by the platform file's per-turret linear calibration), ATTITUDE the yaw, which MAVLink
gives in NED and ROS wants in ENU (REP 103): yaw_enu = pi/2 - yaw_ned. Each value is stamped
with pymavlink's receive time, which for a .tlog is the time recorded in the log.
"""
import math
import os

os.environ.setdefault("MAVLINK20", "1")     # before pymavlink is imported

from pymavlink import mavutil  # noqa: E402

from rospo_estimator.io.files import ConfigError, MavlinkMap, Platform  # noqa: E402

RPM_TO_RAD_S = 2.0 * math.pi / 60.0


def ned_to_enu_yaw(yaw_ned: float) -> float:
    return math.atan2(math.cos(yaw_ned), math.sin(yaw_ned))    # pi/2 - yaw, wrapped to (-pi, pi]


def servo_angle(m: MavlinkMap, index: int, pwm: float) -> float:
    return (pwm - m.servo_pwm_zero[index]) * m.servo_rad_per_us[index]


class MavlinkSource:
    def __init__(self, url: str, platform: Platform):
        if platform.mavlink is None:
            raise ConfigError("the platform file has no 'mavlink' section mapping turrets to ESCs and servo channels")
        self.map = platform.mavlink
        self.url = url
        self.conn = mavutil.mavlink_connection(url, dialect="ardupilotmega", source_system=255)
        self.received = 0
        self.done = False

    def poll(self, core, limit: int = 200) -> bool:
        """Feed what has arrived (at most `limit` messages) into the bridge core; True if anything did."""
        fed = False
        for _ in range(limit):
            msg = self.conn.recv_match(type=["ESC_TELEMETRY_1_TO_4", "ESC_TELEMETRY_5_TO_8",
                                             "SERVO_OUTPUT_RAW", "ATTITUDE"], blocking=False)
            if msg is None:
                if self.url.endswith(".tlog") or self.url.endswith(".bin"):
                    self.done = True
                break
            self.feed(core, msg)
            fed = True
        return fed

    def feed(self, core, msg) -> None:
        # pymavlink's float seconds, back to the microseconds a .tlog records them in
        stamp = int(round(msg._timestamp * 1e6)) * 1000
        kind = msg.get_type()
        self.received += 1
        if kind == "ATTITUDE":
            core.platform_yaw(stamp, ned_to_enu_yaw(msg.yaw))
        elif kind == "SERVO_OUTPUT_RAW":
            for i, channel in enumerate(self.map.servo_channel):
                core.servo_angle(i, stamp, servo_angle(self.map, i, getattr(msg, f"servo{channel}_raw")))
        else:
            first = 1 if kind == "ESC_TELEMETRY_1_TO_4" else 5
            for i, esc in enumerate(self.map.esc):
                if first <= esc < first + 4:
                    core.rotor_speed(i, stamp, msg.rpm[esc - first] * RPM_TO_RAD_S)

    def close(self) -> None:
        self.conn.close()
