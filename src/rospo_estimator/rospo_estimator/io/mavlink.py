"""MAVLink 2 input of the bridge (ArduPilot dialect), interfaces.md section 4, and its way back.

ESC_TELEMETRY_1_TO_4 / _5_TO_8 give rotor rpm, SERVO_OUTPUT_RAW the servo PWM (turned into an
angle by the platform file's per-turret linear calibration), ATTITUDE the yaw, which MAVLink
gives in NED and ROS wants in ENU (REP 103): yaw_enu = pi/2 - yaw_ned. Each value is stamped
with pymavlink's receive time, which for a .tlog is the time recorded in the log.

The way back (section 6): joint commands go to the vehicle as RC_CHANNELS_OVERRIDE, the one
message ArduPilot obeys for both motors and servos from a companion computer: each servo's PWM
by the inverse of its calibration, each rotor's linear in its speed between the platform
file's motor_pwm_min and motor_pwm_max (= rotor_speed_max). Channels rospo does not drive carry
UINT16_MAX ("ignore this field"). PWM is whole microseconds: that is the quantization.
"""
import math
import os

os.environ.setdefault("MAVLINK20", "1")     # before pymavlink is imported

from pymavlink import mavutil  # noqa: E402

from rospo_estimator.io.files import ConfigError, MavlinkMap, Platform  # noqa: E402

RPM_TO_RAD_S = 2.0 * math.pi / 60.0


def ned_to_enu_yaw(yaw_ned: float) -> float:
    return math.atan2(math.cos(yaw_ned), math.sin(yaw_ned))    # pi/2 - yaw, wrapped to (-pi, pi]


IGNORE = 65535
RC_CHANNELS = 18


def servo_angle(m: MavlinkMap, index: int, pwm: float) -> float:
    return (pwm - m.servo_pwm_zero[index]) * m.servo_rad_per_us[index]


def servo_pwm(m: MavlinkMap, index: int, angle: float) -> int:
    angle = math.atan2(math.sin(angle), math.cos(angle))
    return int(round(m.servo_pwm_zero[index] + angle / m.servo_rad_per_us[index]))


def motor_pwm(m: MavlinkMap, rotor_speed_max: float, speed: float) -> int:
    share = min(1.0, max(0.0, speed / rotor_speed_max))
    return int(round(m.motor_pwm_min + share * (m.motor_pwm_max - m.motor_pwm_min)))


def motor_speed(m: MavlinkMap, rotor_speed_max: float, pwm: float) -> float:
    return (pwm - m.motor_pwm_min) / (m.motor_pwm_max - m.motor_pwm_min) * rotor_speed_max


def override_channels(m: MavlinkMap, rotor_speed_max: float, joints) -> list[int]:
    """The 18 channel values of RC_CHANNELS_OVERRIDE for [(rotor rad/s, servo rad)] per turret."""
    if not m.motor_channel:
        raise ConfigError("the platform file's mavlink section has no motor_channel: commands cannot be sent")
    pwm = [IGNORE] * RC_CHANNELS
    for i, (rotor, servo) in enumerate(joints):
        pwm[m.motor_channel[i] - 1] = motor_pwm(m, rotor_speed_max, rotor)
        pwm[m.servo_channel[i] - 1] = servo_pwm(m, i, servo)
    return pwm


class MavlinkSource:
    def __init__(self, url: str, platform: Platform):
        if platform.mavlink is None:
            raise ConfigError("the platform file has no 'mavlink' section mapping turrets to ESCs and servo channels")
        self.map = platform.mavlink
        self.url = url
        self.conn = mavutil.mavlink_connection(url, dialect="ardupilotmega", source_system=255)
        self.rotor_speed_max = platform.rotor_speed_max
        self.received = 0
        self.commands_sent = 0
        self.vehicle: tuple[int, int] | None = None     # (system, component) heard from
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
        self.vehicle = (msg.get_srcSystem(), msg.get_srcComponent())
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

    def send_commands(self, joints) -> bool:
        """Joint commands to the vehicle we hear from; False while we have heard nobody (udpin
        learns the vehicle's address from its first datagram)."""
        if self.vehicle is None:
            return False
        pwm = override_channels(self.map, self.rotor_speed_max, joints)
        self.conn.mav.rc_channels_override_send(self.vehicle[0], self.vehicle[1], *pwm)
        self.commands_sent += 1
        return True

    def close(self) -> None:
        self.conn.close()
