"""What flows in and out of one robot's estimator. The ROS messages carry exactly these fields.

Stamps are integer nanoseconds, as in builtin_interfaces/Time, so that a value survives a trip
through DDS or a bag bit for bit.
"""
import math
from dataclasses import dataclass

from rospo_estimator.core.spanning_tree import ENTRY

NAN = math.nan


@dataclass(frozen=True)
class Measurement:
    """Robot i's own sample: contact-point velocity, applied force and torque, world frame."""
    stamp_ns: int
    velocity: tuple[float, float]
    force: tuple[float, float]
    torque: float = 0.0

    def problem(self) -> str | None:
        (vx, vy), (fx, fy) = self.velocity, self.force
        # A finite sum has finite terms (NaN and inf survive it); only then look at each.
        if not math.isfinite(vx + vy + fx + fy + self.torque) and not all(
                math.isfinite(v) for v in (vx, vy, fx, fy, self.torque)):
            return "non-finite value"
        return None


@dataclass(slots=True)
class ExchangeMessage:
    """What robot i sends its neighbours after handling input sample number `sample`.

    stamp_ns is the stamp of the data inside: after a rejected input the robot repeats its last
    data under the new sample number, so that lockstep neighbours are never left waiting.
    Never changed once sent (in process, one object reaches every neighbour); not frozen only
    because a frozen dataclass of 19 fields costs 2.6 µs more to build, at every sample.
    """
    agent_id: int
    sample: int
    stamp_ns: int
    degree: int
    velocity: tuple[float, float]
    centroid: tuple[float, float]
    omega: float
    edge_ids: tuple[int, ...]
    edge_z: tuple[float, ...]          # x, y per edge, NaN until known
    flow: tuple[float, ...]            # running sums of the cascaded force and torque consensus
    # Samples for which every robot's z_i has been settled, as far as this robot knows: the
    # minimum over the team of each robot's settled age less its distance (min-flooding).
    team_age: int = 0
    # Likewise, samples for which every robot's m, J and z_C have been converged (min-flooded):
    # the closed loop switches from exciting to the control law on it, all robots together.
    converged_age: int = 0
    # Robots found gone (silent beyond neighbor_timeout to a neighbour), flooded: their ids and
    # their z (world frame, at this message's stamp), x then y. The estimate is unchanged by
    # it; the control law leaves them out of the team (control.py).
    departed_ids: tuple[int, ...] = ()
    departed_z: tuple[float, ...] = ()
    # The most certain z_C this robot knows (its own, or one relayed from a neighbour): world
    # frame at this message's stamp, its standard deviation (NaN: none), and how many samples
    # ago the robot that fitted it did so. On slow graphs the robots far from the middle see
    # the net wrench late and fit poorly; they take the best-placed robot's z_C instead.
    com: tuple[float, float] = (NAN, NAN)
    com_std: float = NAN
    com_age: int = 0
    com_source: int = 0                # the robot that fitted it (0: none) ...
    com_session: int = 0               # ... and the stamp that robot started at (a restart is a new source)
    # Per edge of edge_ids, the age in samples of this robot's pairings on it (1 in lockstep):
    # both ends take the larger one, so that they scale their consensus corrections alike.
    edge_lag: tuple[int, ...] = ()
    # The team angle after this sample, rad: this robot's integral of the rate, held to its
    # neighbours' by consensus (agent.py, _step_team_angle). NaN: none yet.
    team_angle: float = NAN
    # Robots found gone whose input samples a survivor feeds into the consensus in their
    # stead (agent.py, _custody), flooded: the totals still count them, so the fits may go on.
    kept_ids: tuple[int, ...] = ()
    # The smallest id no robot is known to have found gone, min-flooded (0: none claimed).
    leader: int = 0
    # The robots this robot's totals count: num_agents, or more once the consensus counted a
    # robot that joined (agent.py, _step_team_size). A z_C relayed from a robot that counts
    # another team is about another contact centroid. 0: unknown.
    team_size: int = 0
    # With totals "tree" (spanning_tree.py): the neighbour this robot takes for its parent (0:
    # none), its depth below the root (255: no path); the sums over its subtree it sent up
    # for the last few stamps (the first tree_up_count entries of tree), then the team's
    # totals it sent down, ENTRY (5) numbers an entry (the stamp less stamp_ns,
    # force x, y, torque term, robots counted); and every stamp up to tree_through whose sum
    # it will ever send up, it has.
    tree_parent: int = 0
    tree_depth: int = 255
    tree_up_count: int = 0
    tree: tuple[float, ...] = ()
    tree_through: int = 0

    def edge(self, neighbor: int) -> tuple[float, float] | None:
        try:
            index = self.edge_ids.index(neighbor)
        except ValueError:
            return None
        x, y = self.edge_z[2 * index], self.edge_z[2 * index + 1]
        if math.isnan(x) or math.isnan(y):
            return None
        return (x, y)

    def problem(self) -> str | None:
        # NaN and inf survive a sum (one C loop instead of a check per value); a sum that
        # overflows holds values no load has, and is refused as well. It runs for every
        # message received, so no generator: map() over a builtin.
        if not math.isfinite(sum(self.velocity, 0.0) + sum(self.centroid, 0.0) + sum(self.flow, 0.0)):
            return "non-finite value"
        if len(self.edge_z) != 2 * len(self.edge_ids):
            return "edge_z does not match edge_ids"
        if self.edge_lag and (len(self.edge_lag) != len(self.edge_ids) or min(self.edge_lag) < 1):
            return "edge_lag does not match edge_ids"
        if any(map(math.isinf, self.edge_z)) or math.isinf(self.omega) or math.isinf(self.team_angle):   # NaN: "not yet"
            return "infinite value"
        if self.degree < 1:
            return "degree below 1"
        if len(self.departed_z) != 2 * len(self.departed_ids) or not math.isfinite(sum(self.departed_z, 0.0)):
            return "departed_z does not match departed_ids"
        if self.team_age < 0 or self.converged_age < 0 or self.com_age < 0 or self.com_session < 0:
            return "negative team_age, converged_age, com_age or com_session"
        if (len(self.tree) % ENTRY or ENTRY * self.tree_up_count > len(self.tree)
                or not math.isfinite(sum(self.tree, 0.0))):
            return "tree does not hold whole entries"
        com_std = self.com_std
        if math.isinf(self.com[0]) or math.isinf(self.com[1]) or math.isinf(com_std) or com_std < 0.0:
            return "infinite com or negative com_std"
        return None

    def repeated(self, sample: int) -> "ExchangeMessage":
        return ExchangeMessage(self.agent_id, sample, self.stamp_ns, self.degree, self.velocity,
                               self.centroid, self.omega, self.edge_ids, self.edge_z, self.flow, self.team_age,
                               self.converged_age, self.departed_ids, self.departed_z, self.com, self.com_std,
                               self.com_age, self.com_source, self.com_session, self.edge_lag, self.team_angle,
                               self.kept_ids, self.leader, self.team_size, self.tree_parent, self.tree_depth,
                               self.tree_up_count, self.tree, self.tree_through)


# Bits of Estimate.stages_ready: bit s-1 for stage s.
STAGE_RELATIVE_VELOCITY = 1 << 0
STAGE_DIRECTION = 1 << 1
STAGE_LENGTH = 1 << 2
STAGE_RELATIVE_POSITION = 1 << 3
STAGE_CENTROID = 1 << 4
STAGE_RATE = 1 << 5
STAGE_MEAN_FORCE = 1 << 6
STAGE_TORQUE = 1 << 7
STAGE_INERTIA_COM = 1 << 8
STAGE_COM_VELOCITY = 1 << 9
STAGE_MASS = 1 << 10


# Bits of Estimate.converged: the quantity is within its converged bound (params.py), by the
# estimator's own uncertainty and the team's agreement.
CONVERGED_MASS = 1 << 0
CONVERGED_INERTIA = 1 << 1
CONVERGED_Z_C = 1 << 2
CONVERGED_Z_I = 1 << 3
CONVERGED_OMEGA = 1 << 4
CONVERGED_V_C = 1 << 5
# Bits of Estimate.identified: the fit's data excite every column of its model.
IDENTIFIED_ROTATION = 1 << 0     # stage 9: J and z_C
IDENTIFIED_TRANSLATION = 1 << 1  # stage 11: m


@dataclass(slots=True)
class Estimate:
    """Robot i's estimate for one input sample; NaN where not estimated yet, or where the
    estimator cannot vouch for the number (its uncertainty above the publishing bound).
    Not frozen: a frozen dataclass of 19 fields costs 2 µs more to build, at every sample."""
    agent_id: int
    sample: int
    stamp_ns: int
    mass: float
    inertia: float
    z_i: tuple[float, float]
    z_c: tuple[float, float]
    omega: float
    v_c: tuple[float, float]
    stages_ready: int
    rejected_samples: int
    rejected_messages: int
    # How far to trust it: one standard deviation (kg, kg m^2, m), and the bits above.
    mass_std: float = NAN
    inertia_std: float = NAN
    z_c_std: float = NAN
    converged: int = 0
    identified: int = 0
    # Friction the fits found (0 where the data did not call for a term; NaN before a fit).
    friction: tuple[float, float] = (NAN, NAN)              # viscous N s/m, Coulomb N
    rotational_friction: tuple[float, float] = (NAN, NAN)   # viscous N m s, Coulomb N m
    # sum over the team of |z_k|^2, m^2 (one more average consensus): the control law's lambda.
    z_norm2_sum: float = NAN
    # Samples for which every robot's m, J and z_C have been converged, as far as this robot
    # knows (0: some robot's are not, or not yet).
    team_converged_age: int = 0
    # Robots known to be gone, with their z (world frame, this sample): {id: (x, y)}, or None.
    departed: dict | None = None
    # Degradation, counted since the agent started (see LoadEstimate.msg).
    missed_samples: int = 0
    lost_messages: int = 0
    late_messages: int = 0
    stale_neighbors: int = 0
    z_i_std: float = NAN
    team_size: int = 0               # robots the totals count (0: unknown)
