"""A fake ArduPilot vehicle for tests and demos: real MAVLink 2 datagrams from an experiment's motion.

For every sample it sends ESC_TELEMETRY_1_TO_4 (rpm), SERVO_OUTPUT_RAW (PWM by the platform's
calibration) and ATTITUDE (NED yaw), over UDP and/or into a .tlog stamped with the sample times.
"""
import math
import os
import struct
import time

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

from rospo_estimator.io.files import MavlinkMap  # noqa: E402

DEFAULT_MAP = MavlinkMap(esc=(1, 2, 3, 4), servo_channel=(1, 2, 3, 4), servo_pwm_zero=(1500.0,) * 4,
                         servo_rad_per_us=(math.pi / 500.0,) * 4)


class _Sink:
    def __init__(self):
        self.chunks = []

    def write(self, data):
        self.chunks.append(bytes(data))


def encode_sample(mav, m: MavlinkMap, rotor_rad_s, servo_rad, yaw_enu: float, boot_ms: int) -> list:
    rpm = [0, 0, 0, 0]
    for i, esc in enumerate(m.esc):
        if esc <= 4:
            rpm[esc - 1] = max(0, min(65535, int(round(rotor_rad_s[i] * 60.0 / (2.0 * math.pi)))))
    pwm = [0] * 16
    for i, channel in enumerate(m.servo_channel):
        angle = math.atan2(math.sin(servo_rad[i]), math.cos(servo_rad[i]))
        pwm[channel - 1] = int(round(m.servo_pwm_zero[i] + angle / m.servo_rad_per_us[i]))
    yaw_ned = math.atan2(math.cos(yaw_enu), math.sin(yaw_enu))
    return [mav.esc_telemetry_1_to_4_encode([40] * 4, [1600] * 4, [100] * 4, [10] * 4, rpm, [1] * 4),
            mav.servo_output_raw_encode(boot_ms * 1000, 0, *pwm),
            mav.attitude_encode(boot_ms, 0.0, 0.0, yaw_ned, 0.0, 0.0, 0.0)]


def stream(stamps_ns, rotor, servo, yaw, m: MavlinkMap = DEFAULT_MAP, udp=None, tlog=None, rate: float = 0.0):
    """Send every sample; rate > 0 paces it at rate x real time, 0 sends as fast as possible."""
    import socket
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM) if udp else None
    mav = mavlink2.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    log = open(tlog, "wb") if tlog else None
    start = time.monotonic()
    try:
        for k, stamp in enumerate(stamps_ns):
            if rate > 0:
                due = start + (stamp - stamps_ns[0]) * 1e-9 / rate
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            boot_ms = int((stamp - stamps_ns[0]) // 1_000_000)
            for msg in encode_sample(mav, m, rotor[k], servo[k], yaw[k], boot_ms):
                buf = msg.pack(mav)
                mav.seq = (mav.seq + 1) % 256
                if sock:
                    sock.sendto(buf, udp)
                if log:
                    log.write(struct.pack(">Q", int(stamp // 1000)) + buf)
    finally:
        if log:
            log.close()
        if sock:
            sock.close()


def motion_from_bag(bag, platform):
    """Grid stamps and the rotor speeds, servo angles and yaw the bag's JointState path sees."""
    from rospo_estimator.io import bags
    from rospo_estimator.io.bridge_core import rotor_joint, servo_joint, yaw_from_quaternion
    joints, yaws, grid = {}, {}, []
    first = bags.turret_twist(platform.turrets[0])
    for topic, _, msg in bags.read_messages(bag, {bags.JOINT_STATES, bags.PLATFORM_POSE, first}):
        stamp = bags.stamp_ns(msg.header)
        if topic == bags.JOINT_STATES:
            joints[stamp] = dict(zip(msg.name, zip(msg.position, msg.velocity)))
        elif topic == bags.PLATFORM_POSE:
            q = msg.pose.orientation
            yaws[stamp] = yaw_from_quaternion(q.x, q.y, q.z, q.w)
        else:
            grid.append(stamp)
    grid = [s for s in grid if s in joints and s in yaws]
    rotor = [[joints[s][rotor_joint(t)][1] for t in platform.turrets] for s in grid]
    servo = [[joints[s][servo_joint(t)][0] for t in platform.turrets] for s in grid]
    return grid, rotor, servo, [yaws[s] for s in grid]


def main(argv=None) -> None:
    import argparse
    from rospo_estimator.io.files import load_platform
    parser = argparse.ArgumentParser(description="Fake ArduPilot vehicle replaying an experiment's actuators")
    parser.add_argument("bag")
    parser.add_argument("--platform", required=True)
    parser.add_argument("--udp", help="HOST:PORT to send datagrams to (127.0.0.1 only in tests)")
    parser.add_argument("--tlog", help="also write a .tlog stamped with the sample times")
    parser.add_argument("--rate", type=float, default=1.0, help="times real time; 0 = as fast as possible")
    args = parser.parse_args(argv)
    platform = load_platform(args.platform)
    grid, rotor, servo, yaw = motion_from_bag(args.bag, platform)
    udp = None
    if args.udp:
        host, port = args.udp.rsplit(":", 1)
        udp = (host, int(port))
    stream(grid, rotor, servo, yaw, platform.mavlink or DEFAULT_MAP, udp=udp, tlog=args.tlog, rate=args.rate)
    print(f"fake_vehicle: sent {len(grid)} samples", flush=True)


if __name__ == "__main__":
    main()


class ResponsiveVehicle:
    """A fake vehicle that obeys: it reports its rotors, servos and yaw over UDP every `period`
    s, and takes RC_CHANNELS_OVERRIDE (the bridge's way back) as its new rotor speeds and servo
    angles, by the platform file's calibration. `told` keeps every command it decoded."""

    def __init__(self, bridge_addr, m: MavlinkMap, rotor_speed_max: float, yaw: float = 0.4, period: float = 0.02):
        import socket
        import threading
        from rospo_estimator.io.mavlink import motor_speed, servo_angle
        self._motor_speed, self._servo_angle = motor_speed, servo_angle
        self.addr, self.map, self.rotor_speed_max, self.yaw, self.period = bridge_addr, m, rotor_speed_max, yaw, period
        n = len(m.esc)
        self.rotor, self.servo = [0.0] * n, [0.0] * n
        self.told: list[tuple[list[float], list[float], list[int]]] = []
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.005)
        self.mav = mavlink2.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        start = time.monotonic()
        last = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now - last >= self.period:
                last = now
                for msg in encode_sample(self.mav, self.map, self.rotor, self.servo, self.yaw,
                                         int(1000 * (now - start))):
                    self.sock.sendto(msg.pack(self.mav), self.addr)
                    self.mav.seq = (self.mav.seq + 1) % 256
            try:
                data = self.sock.recv(4096)
            except OSError:
                continue
            for msg in self.mav.parse_buffer(data) or []:
                if msg.get_type() != "RC_CHANNELS_OVERRIDE":
                    continue
                pwm = [getattr(msg, f"chan{c}_raw") for c in range(1, 19)]
                rotor = [self._motor_speed(self.map, self.rotor_speed_max, pwm[ch - 1]) for ch in self.map.motor_channel]
                servo = [self._servo_angle(self.map, i, pwm[ch - 1]) for i, ch in enumerate(self.map.servo_channel)]
                self.rotor, self.servo = rotor, servo
                self.told.append((rotor, servo, pwm))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.sock.close()
