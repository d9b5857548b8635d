"""The hardware bridge, free of ROS: rotor speeds and servo angles to world forces, on a common grid.

|f| = k w^2 along the servo angle (plus offset) in the platform frame, turned by the yaw.
Every agent's sample must carry the same stamp, or neighbours could not pair their velocities,
so the bridge resamples all streams onto the stamps of one grid stream (the first turret's
twist), each taking its newest value at or before the grid stamp. In lockstep a grid stamp is
resolved only once every stream has reached it, which makes the result independent of the order
in which DDS delivers the topics. Live, it waits only for every turret's twist of that frame (a
velocity one frame old under a new stamp would corrupt every relative velocity), or for the next
frame to begin; forces take the newest rotor, servo and yaw values there are.
"""
import bisect
import math

NAN2 = (math.nan, math.nan)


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


class Stream:
    """Stamped values in stamp order, late arrivals put in place, repeats ignored."""

    def __init__(self):
        self.stamps: list[int] = []
        self.values: list = []

    def add(self, stamp: int, value) -> None:
        if not self.stamps or stamp > self.stamps[-1]:
            self.stamps.append(stamp)
            self.values.append(value)
            return
        i = bisect.bisect_left(self.stamps, stamp)
        if self.stamps[i] != stamp:
            self.stamps.insert(i, stamp)
            self.values.insert(i, value)

    def at(self, stamp: int):
        i = bisect.bisect_right(self.stamps, stamp) - 1
        return self.values[i] if i >= 0 else None

    def reached(self, stamp: int) -> bool:
        return bool(self.stamps) and self.stamps[-1] >= stamp

    def forget_before(self, stamp: int) -> None:
        """Drop what no stamp >= `stamp` can need (the newest value before it stays)."""
        i = bisect.bisect_right(self.stamps, stamp) - 1
        if i > 0:
            del self.stamps[:i]
            del self.values[:i]


class BridgeCore:
    def __init__(self, thrust_coefficient: float, turrets, servo_offsets, lockstep: bool):
        self.k = thrust_coefficient
        self.turrets = tuple(turrets)
        self.offsets = tuple(servo_offsets)
        self.lockstep = lockstep
        self.rotor = [Stream() for _ in self.turrets]
        self.servo = [Stream() for _ in self.turrets]
        self.yaw = Stream()
        self.twist = [Stream() for _ in self.turrets]
        self._joint_index = {}
        for i, t in enumerate(self.turrets):
            self._joint_index[rotor_joint(t)] = (self.rotor, i, True)
            self._joint_index[servo_joint(t)] = (self.servo, i, False)
        self._grid: list[int] = []        # grid stamps waiting to be resolved
        self.forces_computed = 0

    def joint_state(self, stamp: int, names, positions, velocities) -> None:
        for n, name in enumerate(names):
            entry = self._joint_index.get(name)
            if entry is None:
                continue                  # other joints are ignored (interfaces.md section 1)
            streams, i, is_rotor = entry
            source = velocities if is_rotor else positions
            if n < len(source):
                streams[i].add(stamp, float(source[n]))

    def platform_pose(self, stamp: int, qx: float, qy: float, qz: float, qw: float) -> None:
        self.yaw.add(stamp, yaw_from_quaternion(qx, qy, qz, qw))

    def platform_yaw(self, stamp: int, yaw: float) -> None:
        self.yaw.add(stamp, yaw)

    def rotor_speed(self, index: int, stamp: int, rad_s: float) -> None:
        self.rotor[index].add(stamp, rad_s)

    def servo_angle(self, index: int, stamp: int, rad: float) -> None:
        self.servo[index].add(stamp, rad)

    def turret_twist(self, index: int, stamp: int, vx: float, vy: float) -> None:
        self.twist[index].add(stamp, (vx, vy))
        if index == 0 and (not self._grid or stamp > self._grid[-1]):
            self._grid.append(stamp)

    def _streams(self):
        return [*self.rotor, *self.servo, self.yaw, *self.twist]

    def resolve(self, flush: bool = False) -> list[tuple[int, list[tuple[tuple[float, float], tuple[float, float]]]]]:
        """Grid stamps now resolvable: (stamp, [(velocity, force) per turret])."""
        out = []
        streams = self._streams()
        while self._grid:
            stamp = self._grid[0]
            if not flush:
                if self.lockstep and not all(s.reached(stamp) for s in streams):
                    break
                if (not self.lockstep and len(self._grid) == 1
                        and not all(s.reached(stamp) for s in self.twist)):
                    break
            self._grid.pop(0)
            out.append((stamp, self.sample(stamp)))
        if out:
            for s in streams:
                s.forget_before(out[-1][0])
        return out

    def sample(self, stamp: int):
        yaw = self.yaw.at(stamp)
        rows = []
        for i in range(len(self.turrets)):
            twist = self.twist[i].at(stamp)
            rotor = self.rotor[i].at(stamp)
            servo = self.servo[i].at(stamp)
            if twist is None or rotor is None or servo is None or yaw is None:
                rows.append((twist or NAN2, NAN2))   # the agent rejects and counts it
                continue
            rows.append((twist, turret_force(self.k, rotor, servo, self.offsets[i], yaw)))
            self.forces_computed += 1
        return rows


# -- the way back: world forces to rotor speeds and servo angles (interfaces.md section 6) --------
def wrap_angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def turret_command(thrust_coefficient: float, force: tuple[float, float], yaw: float, offset: float,
                   rotor_speed_max: float = math.inf, servo_range: tuple[float, float] | None = None):
    """(rotor speed rad/s, servo angle rad, the world force they give): the inverse of
    turret_force, within the limits. Outside the servo's range the turret points at the nearer
    end and pushes the component of the force along it (nothing where that is negative); the
    thrust is capped at k * rotor_speed_max^2."""
    fx, fy = force
    c, s = math.cos(yaw), math.sin(yaw)
    bx, by = c * fx + s * fy, -s * fx + c * fy                  # R(yaw)^T f, platform frame
    magnitude = math.hypot(bx, by)
    angle = wrap_angle(math.atan2(by, bx) - offset) if magnitude > 0.0 else 0.0
    if servo_range is not None:
        lo, hi = servo_range
        if not lo <= angle <= hi:
            nearer = lo if abs(wrap_angle(angle - lo)) < abs(wrap_angle(angle - hi)) else hi
            magnitude = max(0.0, magnitude * math.cos(angle - nearer))
            angle = nearer
    rotor = min(math.sqrt(magnitude / thrust_coefficient), rotor_speed_max)
    return rotor, angle, turret_force(thrust_coefficient, rotor, angle, offset, yaw)


class Actuators:
    """A platform's turrets on the way back, with their limits."""

    def __init__(self, thrust_coefficient: float, servo_offsets, rotor_speed_max: float = math.inf,
                 servo_range: tuple[float, float] | None = None):
        self.k = thrust_coefficient
        self.offsets = tuple(servo_offsets)
        self.rotor_speed_max = rotor_speed_max
        self.servo_range = servo_range
        self.commands = 0
        self.saturated = 0              # commands the limits changed by more than 1 %

    def command(self, forces, yaw: float):
        """([(rotor, servo) per turret], net force error (x, y) = applied - asked)."""
        out, ex, ey = [], 0.0, 0.0
        for (fx, fy), offset in zip(forces, self.offsets):
            rotor, servo, (ax, ay) = turret_command(self.k, (fx, fy), yaw, offset, self.rotor_speed_max,
                                                    self.servo_range)
            out.append((rotor, servo))
            ex, ey = ex + ax - fx, ey + ay - fy
            self.commands += 1
            if math.hypot(ax - fx, ay - fy) > 0.01 * math.hypot(fx, fy) + 1e-9:
                self.saturated += 1
        return out, (ex, ey)


class CommandCore:
    """Every robot's force command for a stamp, to joint commands through the platform's yaw at
    that stamp. In lockstep a stamp goes out once every robot's command for it is in; live,
    once they all are or a newer stamp begins, each turret taking its newest command (zero
    once that is older than `timeout_ns`: a robot that died stops pushing)."""

    def __init__(self, actuators: Actuators, num_turrets: int, lockstep: bool, timeout_ns: int = 500_000_000):
        self.actuators = actuators
        self.n = num_turrets
        self.lockstep = lockstep
        self.timeout_ns = timeout_ns
        self.yaw = Stream()
        self.yaw_kept_ns = 2_000_000_000
        self._pending: dict[int, dict[int, tuple[float, float]]] = {}
        self._newest: list[tuple[int, tuple[float, float]] | None] = [None] * num_turrets
        self.sent = 0
        self.rejected = 0

    def platform_yaw(self, stamp: int, yaw: float) -> None:
        """The yaw at a sample, kept for yaw_kept_ns: a command comes a few samples after its
        sample, and without commands (no control) the yaw must not pile up for the whole run."""
        self.yaw.add(stamp, yaw)
        self.yaw.forget_before(stamp - self.yaw_kept_ns)

    def force_command(self, index: int, stamp: int, fx: float, fy: float) -> None:
        if not (math.isfinite(fx) and math.isfinite(fy)):
            self.rejected += 1
            return
        self._pending.setdefault(stamp, {})[index] = (fx, fy)
        newest = self._newest[index]
        if newest is None or stamp >= newest[0]:
            self._newest[index] = (stamp, (fx, fy))

    def resolve(self) -> list[tuple[int, list[tuple[float, float]], tuple[float, float]]]:
        """(stamp, [(rotor rad/s, servo rad) per turret], net force error) ready to go out."""
        out = []
        for stamp in sorted(self._pending):
            got = self._pending[stamp]
            complete = len(got) == self.n
            newer = any(s > stamp for s in self._pending)
            if not complete and (self.lockstep or not newer):
                continue
            yaw = self.yaw.at(stamp)
            if yaw is None:
                if self.lockstep and not self.yaw.reached(stamp):
                    continue
                del self._pending[stamp]
                continue
            forces = []
            for i in range(self.n):
                if i in got:
                    forces.append(got[i])
                elif self._newest[i] is not None and stamp - self._newest[i][0] <= self.timeout_ns:
                    forces.append(self._newest[i][1])
                else:
                    forces.append((0.0, 0.0))
            joints, error = self.actuators.command(forces, yaw)
            out.append((stamp, joints, error))
            del self._pending[stamp]
            if not self.lockstep:         # older incomplete stamps are superseded
                for old in [s for s in self._pending if s < stamp]:
                    del self._pending[old]
            self.sent += 1
        if out:
            self.yaw.forget_before(out[-1][0])
        return out
