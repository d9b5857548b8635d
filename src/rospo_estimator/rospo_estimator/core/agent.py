"""One robot's estimator: stages 1-11 driven by its own samples and its neighbours' messages.

Timing, the same in the network runner and on the ROS graph: the robot handles its input
samples in order; when it handles sample k it has its neighbours' messages (in lockstep, the
ones they sent after sample k-1; live, whatever has arrived). Everything pairs by stamp: edges
pair a neighbour's velocity with our own of the same stamp (so in lockstep stages 1-4 and 6
describe sample k-1 and stage 5 turns them forward by omega*Ts), and the consensus pairs a
neighbour's running sums with our own of the same sample.
"""
import math
from collections import deque
from collections.abc import Mapping, Sequence

from rospo_estimator.core.arrival_lag import ArrivalLag
from rospo_estimator.core.average_consensus import AverageConsensus
from rospo_estimator.core.centroid import CentroidConsensus, agreed_edge
from rospo_estimator.core.edge import EdgeEstimator
from rospo_estimator.core.graph import metropolis_weight
from rospo_estimator.core.mass_fit import THRUST_BLOCK, MassFit
from rospo_estimator.core.messages import (CONVERGED_INERTIA, CONVERGED_MASS, CONVERGED_OMEGA, CONVERGED_V_C, CONVERGED_Z_C,
                       CONVERGED_Z_I, IDENTIFIED_ROTATION, IDENTIFIED_TRANSLATION, NAN, STAGE_CENTROID,
                       STAGE_COM_VELOCITY, STAGE_DIRECTION, STAGE_INERTIA_COM, STAGE_LENGTH, STAGE_MASS,
                       STAGE_MEAN_FORCE, STAGE_RATE, STAGE_RELATIVE_POSITION, STAGE_RELATIVE_VELOCITY,
                       STAGE_TORQUE, Estimate, ExchangeMessage, Measurement)
from rospo_estimator.core.params import EstimatorParams
from rospo_estimator.core.planar import rotate, velocity_at
from rospo_estimator.core.rate_prediction import RatePrediction
from rospo_estimator.core.rotation_fit import RotationFit
from rospo_estimator.core.spanning_tree import SpanningTreeTotals
from rospo_estimator.core.steady import Steady

NAN2 = (NAN, NAN)
_HISTORY = 64   # own velocities kept for pairing with late neighbour messages
_BRIDGE_SAMPLES = 5   # an edge steps over this many lost samples; more restart its window
# A neighbour silent for this many neighbor_timeouts is taken for gone (dead), for good: a
# robot starved of CPU for 0.9 s on a loaded machine was taken for gone at one timeout, and
# custody of a robot that had really died passed to the wrong survivor (z_i 13 cm off). The
# silence is counted in this robot's own samples handled, not in stamps: after a stall of the
# whole machine (2.5 s), every robot took every other for gone (z_i 27 cm off).
_DEPARTURE_TIMEOUTS = 4
_TURN_MEMORY = 10.0   # s of the robot's own integrated rotation kept, to carry edges over gaps ...
_TURN_BRIDGE = 1.0    # ... in which it may have missed its own samples for this long, s
_FRAME_SPEED = 3.0    # the body frame follows its edge fully above this many direction thresholds ...
# ... with the gain of a Kalman filter whose rate errs by this much (rad/s) against its
# direction's noise (see _body_frame), at most the gain per sample below
_FRAME_RATE_ERROR = 0.1
_FRAME_GAIN = 0.1
# Channels of the agreement average after the three of stages 7-8: weights and weighted values.
# z_C is not among them: it turns with the load, and an average consensus of a rotating vector
# lags it by several centimetres on slow graphs, while every robot's own z_C is already close.
_AGREED = ("w_rotation", "inertia", "inertia_std", "w_mass", "mass", "mass_std")
# Then the centroid state, whose network mean must be zero (see stage 5 below), the robots it
# stands for (1, and one more per gone neighbour it keeps: _custody), 1 for the one robot that
# leads (its mean is 1 / the robots in the consensus), and |z_i|^2, whose sum over the team
# the control law needs (control.py).
_CENTROID = ("z_x", "z_y", "members", "leader")
_DYNAMICS = CONVERGED_MASS | CONVERGED_INERTIA | CONVERGED_Z_C
_CLAIM_BITS = (CONVERGED_INERTIA, CONVERGED_MASS)   # the quantities whose first claim waits for a run of their std
_WRENCH = 3            # the net force x, y and torque of stages 7-8: the consensus' first channels
_CHANNELS = _WRENCH + len(_AGREED) + len(_CENTROID) + 1
_CENTROID_AT = _WRENCH + len(_AGREED)
# With pool_rotation, single-stage channels after those: stage 9's normal equations in the team
# frame and each model's own residual (15 + 5 + 2 + up to 3, NestedLeastSquares.sums), and 1 for
# a robot that has rows in them, so that the mean over the robots with rows is known.
# The agreement average weighs each robot's value by its precision, (publish bound / relative
# std)^2: 1 for a value just good enough to publish, at most this. On slow graphs (stars, long
# paths) the robots far from the middle see the net wrench late and fit poorly; the team's
# value is then the best-placed robot's, not an even mix.
_MAX_WEIGHT = 1e6
# The network mean of the centroid states (the common offset taken out of z_i) is low-passed
# with this time constant, s, turning with the load. Live, the consensus pairs messages of
# varying age, and a rotating state's average jitters by centimetres from one sample to the
# next, while the offset itself only drifts.
_MEAN_TIME = 0.5
_LAG_WINDOW = 2.0      # s of a neighbour's arrivals whose lag the consensus gain is set for
_FRESH_SAMPLES = 3     # a neighbour's z is taken while its edge's newest pair is this recent
_MAX_LAG = 0.08        # s: a pairing lag beyond this holds the team's fits ...
_MAX_LAG_POOLED = 0.15  # ... with pool_rotation
_MAX_LAG_TREE = 0.5     # ... with the tree's totals, whose rows the consensus' totals then stand in for
                        # only up to the bound above (see _tree_total)
_LOSS_TIME = 2.0       # s over which the fraction of input samples lost is averaged ...
_MAX_LOSS = 0.15       # ... and above which this robot holds the team's fits
_TREE_WAIT_MARGIN = 1.5  # times the tree's longest round trip at the pairing lag: how long totals are waited for
# The robots the consensus counts (_step_team_size) are taken for the team once the count has
# stayed within this of one whole number, more than the team size, for this long, s.
_COUNT_TOLERANCE = 0.05
_COUNT_HOLD = 1.0
_MISCOUNT_HOLD = 0.5   # s the count must differ from n before the fits hold (_team_incomplete)


class AgentEstimator:
    def __init__(self, agent_id: int, neighbors, params: EstimatorParams):
        neighbors = tuple(sorted(int(j) for j in neighbors))
        if not neighbors and params.num_agents > 1:
            raise ValueError(f"agent {agent_id} has no neighbours in a team of {params.num_agents}")
        if agent_id in neighbors:
            raise ValueError(f"agent {agent_id} lists itself as a neighbour")
        self.agent_id = int(agent_id)
        self.neighbors = neighbors
        self.params = p = params
        self.ts_ns = int(round(p.sample_time * 1e9))
        self._fit_delay = p.samples(p.fit_delay)     # in samples: checked at every sample
        self._hold_ns = int(p.publish_hold * 1e9)
        self._tree_wait_ns = int(round(p.tree_max_lag * 1e9))
        # The consensus' totals track the turning wrench too loosely beyond _consensus_lag;
        # the tree's are exact at any lag, and the fits then hold only beyond _MAX_LAG_TREE.
        self._consensus_lag = _MAX_LAG_POOLED if p.pool_rotation else _MAX_LAG
        self._max_lag = _MAX_LAG_TREE if p.totals == "tree" else self._consensus_lag
        self._consensus_late = False        # the pairing lag is beyond _consensus_lag
        self._pool_every = max(1, p.samples(p.fit_solve_period))
        self.timeout_ns = int(round(p.neighbor_timeout * 1e9))
        self.departure_ns = _DEPARTURE_TIMEOUTS * self.timeout_ns
        self._heard_at: dict[int, int] = {}   # own samples handled when each neighbour's newest message came
        self.edges = {j: self._new_edge() for j in neighbors}
        self.centroid = CentroidConsensus(p.sample_time, p.rotate_centroid)
        # The pool: stage 9's sums, stage 11's thrust block, and 1 (the share of robots having them).
        pool = RotationFit.team_sums_size(p.rotation_friction) + THRUST_BLOCK + 1 if p.pool_rotation else 0
        self.consensus = AverageConsensus(_CHANNELS, p.consensus_stages, pool, _WRENCH, p.wrench_consensus_stages)
        self._pool_reference = [0.0] * pool        # own sums, team frame
        self._consensus_mean: list[float] = []     # every channel's mean this sample, the pool's last
        stride = p.samples(p.fit_row_period)
        solve_every = max(1, int(round(p.fit_solve_period / p.fit_row_period)))
        self._fit_args = (p.sample_time, p.samples(p.rotation_window), stride, p.rotation_memory,
                          p.rotation_friction, solve_every, p.friction_f_critical, p.pool_rotation,
                          p.friction_slow_rate, p.friction_slow_share, p.samples(p.rotation_smoothing),
                          p.thrust_tolerance)
        self.rotation: RotationFit | None = None
        self._mass_args = (p.sample_time, p.samples(p.mass_window), stride, p.mass_memory, p.mass_friction,
                           solve_every, p.friction_f_critical, p.mass_row_com_std, p.samples(p.mass_smoothing),
                           p.friction_slow_speed, p.friction_slow_share, p.thrust_tolerance)
        self.mass = MassFit(*self._mass_args)
        self.team_size = p.num_agents         # the robots the totals count: n, more once one joins
        self._count_since: tuple[int, int] | None = None    # (count, since stamp) above team_size
        self._miscount_since: int | None = None              # stamp since the count differs from n
        self._miscounted_long = False                        # ... for _MISCOUNT_HOLD: the fits hold
        self._joins = 0                        # neighbours added since the last step
        # (net force, torque term) per sample, this robot's own share of them, and the stamp
        self._wrench_history: deque[tuple[tuple[float, float], float, tuple[float, float], float, int]] = \
            deque(maxlen=max(2, p.fit_input_delay + 1))
        # With totals "tree": the exact sums, and each sample's rows waiting for their stamps'
        # (_FitRecord); rows fitted on them, on held ones (a stamp lost), on the consensus'.
        self.tree = (SpanningTreeTotals(self.agent_id, p.tree_redundancy, int(round(p.tree_max_lag * 1e9)),
                                        int(round(p.tree_patience * 1e9))) if p.totals == "tree" else None)
        self._records: deque[_FitRecord] = deque()
        self._tree_held: tuple[tuple[float, float], float] | None = None
        self._rate_points: deque[tuple[int, float]] = deque()    # (stamp, the edges' mean rate of it)
        self._previous_stamp = 0
        self.tree_rows = 0
        self.tree_held_rows = 0
        self.consensus_rows = 0
        self.dropped_rows = 0                 # ... and neither: the consensus' were too late to stand in
        self._own_wrench = ((0.0, 0.0), 0.0)      # what this robot fed the consensus this sample
        self._frame_edge: int | None = None   # the neighbour whose edge direction is the body frame
        self._frame = (1.0, 0.0)
        self._frame_set = False
        self._frame_offset = (1.0, 0.0)       # turns the frame edge's direction onto the frame
        # Per quantity (J, m, z_C): held within its converged bound, and within its publishing one.
        self._converged_steady = [Steady(int(p.converged_hold * 1e9)) for _ in range(3)]
        self._published_steady = [Steady(int(p.publish_hold * 1e9)) for _ in range(3)]
        # J and m: since when the std has been within publish_std_share (-1: it is not);
        # and the bits ever published since the fits (re)started (_steady).
        self._std_since = [-1, -1]
        self._claimed = 0
        self._own = _OwnFits()
        self.omega = NAN
        self._rates = RatePrediction(_HISTORY)    # the team rate carried to the state's time
        self._raw = [0.0] * len(_AGREED)     # own outputs fed to the agreement average
        self._centroid_mean = (0.0, 0.0)      # network mean of the centroid states, low-passed, world frame
        self._team_mean = (0.0, 0.0)          # ... the same in the team frame (turned by -team_angle)
        self.team_angle = 0.0                 # this robot's team angle (see _step_team_angle)
        self._team_joined = False             # whether it has taken a neighbour's team angle
        self._mean_jitter2 = 0.0
        self.z_i_std = 0.0                    # of z_i from the offset taken out, m
        self.sample = 0                      # input samples handled (accepted or rejected)
        self.rejected_samples = 0
        self.rejected_messages = 0
        self.missed_samples = 0               # input samples that never came (gaps in the stamps)
        self._rejected_run = 0                # samples rejected since the last one handled
        self._loss_rate = 0.0                 # fraction of input samples lost, lately
        self.lost_messages = 0                # neighbour messages that never came (gaps in their samples)
        self.late_messages = 0                # neighbour messages over a sample old on arrival
        self.joined_neighbors = 0             # neighbours added mid-run (add_neighbor)
        self._joined_edges: set[int] = set()  # ... whose edge's rate waits for its length to settle
        self._gap = 1
        self._last_stamp: int | None = None
        self._history: deque[tuple[int, tuple[float, float]]] = deque(maxlen=_HISTORY)
        self._turned = 0.0                    # integral of the rate over own samples, rad ...
        self._turns: deque[tuple[int, float]] = deque(maxlen=p.samples(_TURN_MEMORY))   # ... per stamp
        self._turned_since = 0                # ... trusted between stamps from this one on
        self._turn_rate = NAN                 # the last rate known, and the stamp it was known at
        self._turn_rate_stamp = 0
        self._latest: dict[int, ExchangeMessage] = {}
        self._received: dict[int, deque[ExchangeMessage]] = {j: deque(maxlen=_HISTORY) for j in neighbors}
        self._sent_history: deque[ExchangeMessage] = deque(maxlen=_HISTORY)
        self._edge_queue: dict[int, list[tuple[int, tuple[float, float]]]] = {}
        self._edge_stamp: dict[int, int] = {}
        self._centroid_paired: dict[int, int] = {}    # per neighbour: the newest pair stage 5 used
        self._sent: ExchangeMessage | None = None
        self._weights: dict[int, float] = {}    # W_ij by the neighbour's degree
        self._lags = {j: ArrivalLag(p.samples(_LAG_WINDOW)) for j in neighbors}   # per neighbour
        self._factors: dict[int, float] = {}         # per neighbour: its lag factor, this sample
        self._arrived_lag: dict[int, int] = {}       # per neighbour: the oldest message accepted this step
        self._kinematics_since: int | None = None
        self._others_settled: tuple[int, tuple[int, ...]] | None = None   # (since, edges still without a length)
        self._own_age = 0                   # samples since our own z_i settled
        self.team_age = 0                   # samples since every robot's did (see _kinematics_settled)
        self.departed: dict[int, tuple[float, float]] = {}   # gone robots' z, world frame, this sample
        self._members = 1.0                 # robots per consensus member, on average (see _custody)
        self._departed_body: dict[int, tuple[float, float]] = {}   # departed's z in our body frame
        self._heard_body: dict[int, tuple[float, float]] = {}      # each neighbour's z, likewise, while heard
        self._keeping: dict[int, tuple[float, float]] = {}   # gone neighbours stood for, their z
        self._kept_inputs: Mapping[int, Measurement] | None = None
        self._kept_fed: set[int] = set()    # ... whose inputs were fed this sample
        self._kept_known: set[int] = set()  # gone robots whose inputs some robot feeds (flooded)
        self._leader = self.agent_id        # the smallest id not known gone, min-flooded
        self._leader_share = 1.0            # the consensus mean of "leads": 1 / robots in the consensus
        self._converged_age = 0             # samples our m, J and z_C have been converged
        self.converged_age = 0              # ... and every robot's, min-flooded like team_age
        self._centroid_since: int | None = None
        self._centroid_anchor: tuple[int, tuple[float, float]] | None = None
        self._centroid_body: tuple[float, float] | None = None
        # The most certain z_C known (own or relayed), held in our body frame, where a rigid
        # load's is constant: (body value, std, age in samples since its robot fitted it, that
        # robot and its session); and what we send of it (world frame at this sample, the rest
        # alike).
        self._com_held: tuple[tuple[float, float], float, int, tuple[int, int]] | None = None
        self._com: tuple[tuple[float, float], float, int, tuple[int, int]] = (NAN2, NAN, 0, (0, 0))
        self._session = 0                    # the stamp of our first sample: who we are since
        self._last_agreed: tuple[float, float, float, float] | None = None
        self._averages = (NAN, NAN)          # the agreement average's J and m last sample (NaN: none)

    def neighbor_states(self) -> dict[int, tuple[int, tuple[float, float]]]:
        """Each neighbour's degree and velocity, from its newest message (for the excitation)."""
        return {j: (m.degree, m.velocity) for j, m in self._latest.items()}

    # -- inputs ---------------------------------------------------------------------------------
    def _accept_messages(self, inbox: Mapping[int, "ExchangeMessage | Sequence[ExchangeMessage]"]) -> None:
        """Take each neighbour's new messages, oldest first; edges will consume every one."""
        latest = self._latest
        for j, got in inbox.items():
            if got is None:
                continue
            for msg in (got,) if isinstance(got, ExchangeMessage) else got:
                previous = latest.get(j)
                if msg is None or msg is previous:
                    continue
                if (j not in self.edges and msg.agent_id == j and j != self.agent_id
                        and self.agent_id in msg.edge_ids and msg.problem() is None
                        and len(msg.flow) == len(self.consensus.flow)):
                    self.add_neighbor(j)
                if (j not in self.edges or msg.agent_id != j or msg.problem() is not None
                        or len(msg.flow) != len(self.consensus.flow)       # another consensus_order, pool_rotation
                        or (previous is not None and msg.stamp_ns < previous.stamp_ns)):
                    self.rejected_messages += 1
                    continue
                if previous is not None and msg.sample > previous.sample + 1:
                    self.lost_messages += msg.sample - previous.sample - 1
                if self._last_stamp is not None and 0 < msg.stamp_ns:
                    if msg.stamp_ns < self._last_stamp:
                        self.late_messages += 1
                    lag = 1 + max(0, round((self._last_stamp - msg.stamp_ns) / self.ts_ns))
                    if lag > self._arrived_lag.get(j, 0):
                        self._arrived_lag[j] = lag
                latest[j] = msg
                if self.tree is not None:
                    self.tree.receive(j, msg.tree_parent, msg.tree_through, msg.stamp_ns, msg.tree_up_count, msg.tree)
                self._heard_at[j] = self.sample
                self._received[j].append(msg)
                if msg.stamp_ns > 0:
                    queue = self._edge_queue.get(j)
                    if queue is None:
                        queue = self._edge_queue[j] = []
                    queue.append((msg.stamp_ns, msg.velocity))

    def add_neighbor(self, j: int) -> None:
        """A robot that lists this one among its neighbours and is not among ours (one added
        mid-run, outside the graph file): an edge like the others from now on. Its running sums
        start from zero and resynchronize as a restarted robot's do; the consensus then counts
        it, and _step_team_size takes it into the totals."""
        j = int(j)
        if j in self.edges or j == self.agent_id:
            return
        p = self.params
        self.neighbors = tuple(sorted((*self.neighbors, j)))
        self.edges[j] = self._new_edge()
        self._received[j] = deque(maxlen=_HISTORY)
        self._lags[j] = ArrivalLag(p.samples(_LAG_WINDOW))
        self._weights.clear()               # our degree changed
        self.joined_neighbors += 1
        self._joins += 1
        self._joined_edges.add(j)

    def _new_edge(self) -> EdgeEstimator:
        p = self.params
        return EdgeEstimator(p.sample_time, p.direction_threshold, p.direction_gain, p.samples(p.length_window),
                             p.length_limit, p.length_settle_tol, p.samples(p.length_settle_time))

    def _live(self, stamp_ns: int) -> list[tuple[int, ExchangeMessage]]:
        return [(j, m) for j, m in self._latest.items() if stamp_ns - m.stamp_ns <= self.timeout_ns]

    def _pairs_newest_first(self, j: int, after: int = 0) -> list[tuple[ExchangeMessage, ExchangeMessage]]:
        """(j's message, ours) of each sample stamp after `after` that both of us have sent a
        message for, newest first; only the first when `after` is 0 (both histories are
        walked from their newest end: the match is near it)."""
        found: list[tuple[ExchangeMessage, ExchangeMessage]] = []
        own_iter = reversed(self._sent_history)
        own = next(own_iter, None)
        for theirs in reversed(self._received[j]):
            stamp = theirs.stamp_ns
            if stamp <= after:
                break
            while own is not None and own.stamp_ns > stamp:
                own = next(own_iter, None)
            if own is None:
                break
            if own.stamp_ns == stamp:
                found.append((theirs, own))
                if not after:
                    break
        return found

    def _paired(self, j: int) -> tuple[ExchangeMessage, ExchangeMessage] | None:
        """(j's message, ours) of the newest sample stamp both of us have sent a message for."""
        found = self._pairs_newest_first(j)
        return found[0] if found else None

    def _new_pairs(self, j: int) -> list[tuple[ExchangeMessage, ExchangeMessage]]:
        """(j's message, ours) of every sample stamp both of us have sent a message for and that
        stage 5 has not used yet, oldest first. Each pair is used once: its correction is
        integrated, and a pair used twice at one end and once at the other moves sum_i z_i."""
        done = self._centroid_paired.get(j, 0)
        received = self._received[j]
        if not received or received[-1].stamp_ns <= done:
            return []
        found = self._pairs_newest_first(j, done)
        if found:
            found.reverse()
            self._centroid_paired[j] = found[-1][0].stamp_ns
        return found

    def _own_velocity(self, stamp_ns: int) -> tuple[float, float] | None:
        for stamp, velocity in reversed(self._history):
            if stamp == stamp_ns:
                return velocity
            if stamp < stamp_ns:
                return None
        return None

    # -- the step -------------------------------------------------------------------------------
    @property
    def keeping(self) -> tuple[int, ...]:
        """The gone neighbours this robot stands for (see _custody): their input samples, if
        they still come (the platform runs on), are wanted in step's `kept`."""
        return tuple(self._keeping)

    def step(self, measurement: Measurement, inbox,
             kept: Mapping[int, Measurement] | None = None) -> tuple[ExchangeMessage, Estimate | None]:
        """Handle one input sample. inbox: per neighbour, its newest message or every message
        received since the last step (oldest first); kept: the newest input sample of each
        gone neighbour in `keeping`, where there is one. A rejected sample changes no estimate."""
        k = self.sample
        self.sample += 1
        self._accept_messages(inbox)
        self._kept_inputs = kept
        if measurement.problem() is not None or (self._last_stamp is not None
                                                 and measurement.stamp_ns <= self._last_stamp):
            self.rejected_samples += 1
            self._rejected_run += 1
            if self._sent is None:      # stamp 0: "no data yet", never paired, never live
                return self._message(k, 0, (0.0, 0.0)), None
            return self._sent.repeated(k), None
        stamp = measurement.stamp_ns
        if self._last_stamp is None:
            self._session = stamp
            self._gap = 1
        else:
            # Sample times since the last sample handled: more than one where input samples were
            # lost (live, a bridge that fell behind): what turns with the load turns that much
            # further, and the fits integrate over that time.
            self._gap = max(1, round((stamp - self._last_stamp) / self.ts_ns))
            self.missed_samples += max(0, self._gap - 1 - self._rejected_run)   # rejected ones came
            a = min(1.0, self.params.sample_time * self._gap / _LOSS_TIME)
            self._loss_rate += a * ((self._gap - 1) / self._gap - self._loss_rate)
        self._rejected_run = 0
        previous = self._last_stamp if self._last_stamp is not None else stamp
        self._previous_stamp = previous
        self._last_stamp = stamp
        self._history.append((stamp, measurement.velocity))
        self._step_turned(stamp, previous)

        rates, rate_stamp = self._step_edges(stamp)
        if rates:
            rate = sum(rates, 0.0) / len(rates)
            self._rates.add(rate_stamp, rate)
            points = self._rate_points
            if self.tree is not None and (not points or rate_stamp > points[-1][0]):
                points.append((rate_stamp, rate))
            self.omega = self._rates.at(previous, self.ts_ns)
        else:
            self.omega = NAN
        omega = 0.0 if math.isnan(self.omega) else self.omega
        live = self._live(stamp)           # the neighbours still heard from, once per sample
        pairs = [pair for j, _ in live if (pair := self._paired(j)) is not None]
        centroid_pairs = [pair for j, _ in live for pair in self._new_pairs(j)]
        self._track_lags()
        self._factors.clear()
        self._step_team_angle(centroid_pairs, omega)
        self._claim_leader(live)
        state, z_i = self._step_centroid(centroid_pairs, omega, previous)
        mean = self._step_consensus(measurement, z_i, state, pairs)
        if self.tree is not None:
            (fx, fy), torque_term = self._own_wrench
            self.tree.step(stamp, (fx, fy, torque_term, 1.0 + len(self._keeping)), self._leader,
                           [(j, m.leader, m.tree_depth, m.tree_parent) for j, m in live])
        self._step_team_size(stamp, live)
        n = self.team_size
        # f~ = n f_mean (n known, as the thesis; more once a robot joins), the mean over the
        # team's members (_custody)
        scale = n / self._members
        total_force = (scale * mean[0], scale * mean[1])
        total_torque = scale * mean[2]
        kinematics = self._kinematics_settled(stamp, omega, z_i, live)
        self._track_departed(stamp, omega, z_i)
        z_c = self._step_dynamics(stamp, omega, z_i, measurement.velocity, total_force, total_torque, live)
        held = self._com_held
        z_c_std = NAN if held is None else self._com_score(held[1], held[2])
        if not rates:
            # No edge with a neighbour still heard from: no rate, so the body frame is lost and
            # z_C cannot be turned with the load (a robot whose only neighbour died).
            z_c, z_c_std = NAN2, NAN
        inertia, inertia_std, mass, mass_std, converged = self._agreed(mean, z_c_std)
        identified = self._own.identified | self._identified(inertia, mass)
        converged = self._held(stamp, converged, inertia, mass)
        published = self._steady(stamp, inertia, inertia_std, mass, mass_std, z_c_std)
        converged &= published
        if not published & CONVERGED_INERTIA:
            inertia = inertia_std = NAN
        if not published & CONVERGED_MASS:
            mass = mass_std = NAN
        if not published & CONVERGED_Z_C:
            z_c, z_c_std = NAN2, NAN
        self._converged_age = self._converged_age + 1 if converged & _DYNAMICS == _DYNAMICS else 0
        age = self._converged_age
        for _, m in live:
            theirs = m.converged_age + self._samples_since(m, stamp)
            if theirs < age:
                age = theirs
        self.converged_age = age
        own = self._own
        v_c = self._com_velocity(omega, z_i, z_c, measurement.velocity)

        ready = STAGE_MEAN_FORCE
        if self._edge_stamp:
            ready |= STAGE_RELATIVE_VELOCITY | STAGE_DIRECTION
        if kinematics:
            ready |= STAGE_LENGTH | STAGE_RELATIVE_POSITION
        if self._centroid_since is not None:
            ready |= STAGE_CENTROID | STAGE_TORQUE
        if rates:
            ready |= STAGE_RATE
        if not math.isnan(inertia):
            ready |= STAGE_INERTIA_COM
        if not math.isnan(v_c[0]):
            ready |= STAGE_COM_VELOCITY
        if not math.isnan(mass):
            ready |= STAGE_MASS
        if rates:
            converged |= CONVERGED_OMEGA
        if self._centroid_since is not None and self.z_i_std <= self.params.centroid_settle_tol:
            converged |= CONVERGED_Z_I
            if rates and converged & CONVERGED_Z_C:
                converged |= CONVERGED_V_C
        estimate = Estimate(
            agent_id=self.agent_id, sample=k, stamp_ns=stamp,
            mass=mass, inertia=inertia,
            z_i=z_i if self._centroid_since is not None and self.z_i_std <= self.params.publish_com_std and rates
            else NAN2, z_c=z_c, omega=self.omega, v_c=v_c,
            stages_ready=ready, rejected_samples=self.rejected_samples,
            rejected_messages=self.rejected_messages,
            mass_std=mass_std, inertia_std=inertia_std, z_c_std=z_c_std,
            converged=converged, identified=identified,
            friction=own.friction, rotational_friction=own.rotational_friction,
            z_norm2_sum=n * mean[_CHANNELS - 1] / self._members if self._centroid_since is not None else NAN,
            team_converged_age=self.converged_age, departed=dict(self.departed) if self.departed else None,
            missed_samples=self.missed_samples, lost_messages=self.lost_messages,
            late_messages=self.late_messages, stale_neighbors=len(self.neighbors) - len(live),
            z_i_std=self.z_i_std if self._centroid_since is not None else NAN, team_size=self.team_size)
        message = self._message(k, stamp, measurement.velocity)
        self._sent = message
        self._sent_history.append(message)
        return message, estimate

    def _step_edges(self, stamp: int) -> tuple[list[float], int]:
        """Stages 1-4 and 6 on each edge, pairing velocities of the same stamp, in stamp order;
        returns the rates of the edges that have a length and a neighbour still heard from, and
        the mean stamp they describe.
        Live, a neighbour may be ahead: its data newer than our own sample waits in the queue."""
        for j, queued in self._edge_queue.items():
            edge = self.edges[j]
            waiting = []
            for data_stamp, velocity in queued:
                last = self._edge_stamp.get(j)
                if last is not None and data_stamp <= last:
                    continue
                if data_stamp > stamp:
                    waiting.append((data_stamp, velocity))
                    continue
                own = self._own_velocity(data_stamp)
                if own is None:
                    continue
                steps = 1 if last is None else round((data_stamp - last) / self.ts_ns)
                if last is not None and steps > _BRIDGE_SAMPLES:
                    # The window restarts, and the direction is turned by the load's rotation
                    # over the whole gap: turned by one sample only, after a robot starved of
                    # CPU for 0.9 s its rate came out 0.24 rad/s off until the direction caught
                    # up; by the edge's last rate, a neighbour back after 5 s left it 0.3 rad/s
                    # RMS off for the rest of the run.
                    turn = self._turn_between(last, data_stamp)
                    if turn is None:
                        edge.lost()
                    else:
                        edge.gap(turn)
                edge.step((own[0] - velocity[0], own[1] - velocity[1]), max(1, steps))
                self._edge_stamp[j] = data_stamp
            queued[:] = waiting
        rates = []
        stamps = 0
        # An edge added mid-run gives its rate only once its length has settled, or where no
        # other edge gives one: one that joins while the load only translates gets a length
        # from noise, and when the load turned robot 1's rate was 8.8 mrad/s off on average,
        # 46 RMS, for 5 s (rospo_noisy's closed loop, robot 4 joining at 60 s).
        held = self._joined_edges
        unsettled: list[tuple[float, int]] = []
        for j, e in self.edges.items():
            edge_stamp = self._edge_stamp.get(j, 0)
            if e.ready and stamp - edge_stamp <= self.timeout_ns:
                if held and j in held and not e.measured:
                    unsettled.append((e.omega, edge_stamp))
                    continue
                rates.append(e.omega)
                stamps += edge_stamp
        if held:
            held.difference_update([j for j in held if self.edges[j].measured])
            if not rates:
                for rate, edge_stamp in unsettled:
                    rates.append(rate)
                    stamps += edge_stamp
        return rates, stamps // len(rates) if rates else 0

    def _step_turned(self, stamp: int, previous: int) -> None:
        """The load's rotation as this robot's own rate integrates it, per stamp, from the
        previous sample's rate: trusted only while no more than _TURN_BRIDGE passed without a
        rate known (own samples missed, or none of its edges fresh, as for the first samples
        after the robot was starved of CPU), over which the last rate is carried; over that, a
        constant rate is a guess."""
        if not math.isnan(self.omega):
            self._turn_rate, self._turn_rate_stamp = self.omega, previous
        if math.isnan(self._turn_rate) or (stamp - self._turn_rate_stamp) * 1e-9 > _TURN_BRIDGE:
            self._turned_since = stamp
        else:
            self._turned += self._turn_rate * self.params.sample_time * self._gap
        self._turns.append((stamp, self._turned))

    def _turn_between(self, start: int, end: int) -> float | None:
        """The load's rotation from own stamp `start` to `end`, None where this robot does not know it."""
        if start < self._turned_since:
            return None
        at_end = None
        for stamp, turned in reversed(self._turns):
            if stamp == end:
                at_end = turned
            elif stamp <= start:
                return at_end - turned if stamp == start and at_end is not None else None
        return None

    def _weight(self, degree: int) -> float:
        """W_ij for a neighbour of this degree (cached: it is needed twice per neighbour per sample)."""
        weight = self._weights.get(degree)
        if weight is None:
            weight = self._weights[degree] = metropolis_weight(len(self.neighbors), degree)
        return weight

    def _step_centroid(self, pairs, omega: float, previous: int):
        """Stage 5 on agreed edge vectors, each neighbour's message paired with our own of the
        same sample (in lockstep: both of sample k-1, the last one we handled, `previous`).
        Live, the pair can be older (late messages, lost samples): its centroid and edge are
        turned by the rate to `previous`, the time our state describes. Returns the state and z_i."""
        terms = []
        for theirs, own_msg in pairs:
            their_edge = theirs.edge(self.agent_id)
            own_edge = own_msg.edge(theirs.agent_id)
            if their_edge is None or own_edge is None:
                continue
            weight = self._weight(theirs.degree) * self._lag_factor(theirs)
            (jx, jy), (ix, iy) = theirs.centroid, own_msg.centroid
            difference = (jx - ix, jy - iy)
            lag = (previous - theirs.stamp_ns) * 1e-9
            if lag > 0.0:
                difference = rotate(difference, omega * lag)
            terms.append((weight, difference,
                          agreed_edge(own_edge, their_edge, self.edges[theirs.agent_id].omega, lag)))
        state = self.centroid.step(terms, omega, self._gap)
        # The update keeps sum_i z_i = 0 only while both ends of an edge use opposite vectors at
        # the same step; live, with messages late or reordered, they do not quite, and the error
        # piles up in the sum, which no robot sees. It is common to all robots and the iteration
        # is blind to a common offset, so subtracting the network mean of the states (tracked by
        # the running-sum consensus, which timing cannot upset, then low-passed) removes it.
        mean = self._centroid_mean = rotate(self._team_mean, self.team_angle)
        return state, (state[0] - mean[0], state[1] - mean[1])

    def _step_team_angle(self, pairs, omega: float) -> None:
        """The team angle: a frame turning with the load that every robot shares, in which a
        rigid load's vectors are all but constant. Each robot integrates its rate, and a
        consensus on the pairs (both ends' angles of one sample, as stage 5's) holds the
        integrals together; a robot that starts long after a neighbour takes that one's angle
        at its first pair, so that a restart does not turn the team's frame. The network mean
        of the centroid states is tracked in it (_step_consensus): a consensus of rotating
        vectors lags them by centimetres when messages are late and its gain is scaled down,
        one of all but constant ones does not."""
        psi = self.team_angle + omega * self.params.sample_time * self._gap
        for theirs, own_msg in pairs:
            theirs_psi, own_psi = theirs.team_angle, own_msg.team_angle
            if math.isnan(theirs_psi) or math.isnan(own_psi):
                continue
            if not self._team_joined:
                self._team_joined = True
                if theirs.sample > own_msg.sample + self._fit_delay:
                    psi += theirs_psi - own_psi
                    continue
            psi += self._weight(theirs.degree) * self._lag_factor(theirs) * (theirs_psi - own_psi)
        self.team_angle = psi

    def _track_lags(self) -> None:
        """How old each neighbour's messages are when they arrive, in samples (1: the last
        sample, as in lockstep; see arrival_lag.py). Measured on arrival, so that a neighbour
        that died is not taken for a slow one."""
        arrived = self._arrived_lag
        if arrived:
            for j, lag in arrived.items():
                self._lags[j].add(lag)
            arrived.clear()

    def _edge_gain(self, theirs: ExchangeMessage) -> float:
        """The consensus gain on the edge to `theirs`: consensus_gain times the lag factor."""
        return self.params.consensus_gain * self._lag_factor(theirs)

    def _edge_lag(self, theirs: ExchangeMessage) -> int:
        """The larger of the two ends' lags on the edge to `theirs`, in samples (1 in lockstep)."""
        lag = self._lags[theirs.agent_id].value
        if theirs.edge_lag:
            try:
                lag = max(lag, theirs.edge_lag[theirs.edge_ids.index(self.agent_id)])
            except ValueError:
                pass
        return lag

    def _lag_factor(self, theirs: ExchangeMessage) -> float:
        """For the edge's lag L, min(1, 0.6 pi / (2 L - 1)): a consensus step that acts on values
        L samples old is stable only below pi / (2 L - 1) times the Laplacian's largest
        eigenvalue (under 1.5 for Metropolis weights). Both ends compute the same, so the sums
        (and sum_i z_i) stay exact. Stage 5 and the team angle are such steps too."""
        cached = self._factors.get(theirs.agent_id)
        if cached is not None:
            return cached          # asked three times per neighbour per sample (stages 5, 7-8, the angle)
        lag = self._edge_lag(theirs)
        factor = 1.0 if lag <= 1 else min(1.0, 0.6 * math.pi / (2 * lag - 1))
        self._factors[theirs.agent_id] = factor
        return factor

    def _step_consensus(self, measurement: Measurement, z_i, state, pairs) -> list[float]:
        """Stages 7-8 (f_i and z_i x f_i + tau_i), the agreement channels and the centroid mean."""
        fx, fy = measurement.force
        torque_term = z_i[0] * fy - z_i[1] * fx + measurement.torque
        weight = self._weight
        flows = [(self._edge_gain(theirs) * weight(theirs.degree), theirs.flow, own_msg.flow)
                 for theirs, own_msg in pairs]
        z_norm2 = z_i[0] * z_i[0] + z_i[1] * z_i[1]
        sx, sy = state
        members = 1.0
        self._keeping = kept = self._custody() if self.departed else {}
        self._kept_fed.clear()
        if kept:
            offset = self._centroid_mean
            inputs = self._kept_inputs or {}
            for j, (zx, zy) in kept.items():
                sx += zx + offset[0]
                sy += zy + offset[1]
                z_norm2 += zx * zx + zy * zy
                members += 1.0
                sample = inputs.get(j)
                if (sample is not None and sample.problem() is None
                        and abs(sample.stamp_ns - measurement.stamp_ns) <= self.timeout_ns):
                    # Its force and torque term too, while its inputs still come: the totals
                    # then count it, pushing or not, and the fits may go on.
                    kx, ky = sample.force
                    fx += kx
                    fy += ky
                    torque_term += zx * ky - zy * kx + sample.torque
                    self._kept_fed.add(j)
        team_state = rotate((sx, sy), -self.team_angle)
        leads = 1.0 if self._leader == self.agent_id else 0.0
        self._own_wrench = ((fx, fy), torque_term)
        mean = self.consensus.step([fx, fy, torque_term, *self._raw, *team_state, members, leads, z_norm2,
                                    *self._pool_reference], flows, self._gap)
        self._consensus_mean = mean
        members = mean[_CENTROID_AT + 2]
        self._members = members if members > 0.5 else 1.0
        self._leader_share = mean[_CENTROID_AT + 3]
        self._filter_centroid_mean(mean[_CENTROID_AT] / self._members, mean[_CENTROID_AT + 1] / self._members)
        return mean

    def _counted(self) -> float:
        """The robots the consensus counts: the sum of the members channel (1 per robot, and 1
        more per gone robot stood for), the mean of the members over the mean of "leads" (the
        one leader's 1 over the robots in the consensus). NaN while no one leads."""
        share = self._leader_share
        return self._members / share if share > 1e-6 else NAN

    def _step_team_size(self, stamp: int, live) -> None:
        """n grows when a robot joins: by one when this robot takes a new neighbour (add_neighbor),
        to the largest a neighbour counts (max-flooded), or to what the consensus has counted
        for _COUNT_HOLD (two joined at once). The totals count it from then on, and the fits
        start again: z_i and z_C are about the contact centroid, which moved, and the rows of
        before did not count its force. n never shrinks: a robot that dies is stood for
        (_custody), and one of the graph file that has not started yet is not counted out.
        While the count and n differ, the fits hold (_team_incomplete)."""
        size = self.team_size + 1 if self._joins else self.team_size
        self._joins = 0
        for _, m in live:
            if m.team_size > size:
                size = m.team_size
        counted = self._counted()
        whole = round(counted) if counted == counted else 0
        if whole <= size or abs(counted - whole) > _COUNT_TOLERANCE:
            self._count_since = None
        elif self._count_since is None or self._count_since[0] != whole:
            self._count_since = (whole, stamp)
        elif stamp - self._count_since[1] >= _COUNT_HOLD * 1e9:
            size = whole
            self._count_since = None
        if size > self.team_size:
            self.team_size = size
            self._restart_fits()
        if not self._miscounted():
            self._miscount_since = None
        elif self._miscount_since is None:
            self._miscount_since = stamp
        self._miscounted_long = (self._miscount_since is not None
                                 and stamp - self._miscount_since >= _MISCOUNT_HOLD * 1e9)

    def _restart_fits(self) -> None:
        """Stages 9-11 from nothing, as at start-up: what they held is about another team."""
        self.rotation = None
        self.mass = MassFit(*self._mass_args)
        self._records.clear()
        self._tree_held = None
        self._own = _OwnFits()
        self._raw = [0.0] * len(_AGREED)
        self._pool_reference = [0.0] * len(self._pool_reference)
        self._com_held = None
        self._com = (NAN2, NAN, 0, (0, 0))
        self._last_agreed = None
        self._averages = (NAN, NAN)
        p = self.params
        self._converged_steady = [Steady(int(p.converged_hold * 1e9)) for _ in range(3)]
        self._published_steady = [Steady(int(p.publish_hold * 1e9)) for _ in range(3)]
        self._std_since = [-1, -1]
        self._claimed = 0
        self._converged_age = 0

    def _claim_leader(self, live) -> None:
        """The smallest id that no robot knows gone, min-flooded: the one robot that feeds 1 to
        the "leader" channel, whose mean is then 1 / the robots in the consensus. Ids known
        gone drop out of the flood; a robot that its neighbours list as gone (restarted) does
        not claim it either. In a part of the graph cut off from the rest by a death, the cut
        off leader's claim goes on circulating: nobody there feeds the channel."""
        gone = self.departed
        claim = self.agent_id
        for _, m in live:
            if self.agent_id in m.departed_ids:
                claim = 0
                break
        for _, m in live:
            if m.leader and m.leader not in gone and (claim == 0 or m.leader < claim):
                claim = m.leader
        self._leader = claim

    @property
    def team_split(self) -> bool:
        """A robot is known gone and the robots the consensus counts fall short of n: a death
        cut the graph in parts (or has not been taken in yet: for a few samples after each)."""
        return bool(self.departed) and self._miscounted()

    def _miscounted(self) -> bool:
        """Whether the robots the consensus counts (members per robot, over the share of the
        leader's 1) differ from n: where a death cut the graph in two, or a robot joined and is
        not taken in yet, or num_agents is wrong; or, for a few samples, where an edge's gain
        changed with its lag (_lag_factor): the leader's running sums are then off their
        balance, and its share swings (0.25 to 0.06-0.54 on 4 robots at 500 Hz, live)."""
        counted = self._counted()
        return not abs(counted - self.team_size) <= 0.5

    def _team_incomplete(self) -> bool:
        """The count has differed from n for _MISCOUNT_HOLD: the totals are wrong, and the fits
        hold. Not at once: live at 500 Hz, the swings of a gain change held the fits every few
        hundred milliseconds, and J was published 20 s later than in lockstep, m never."""
        return self._miscounted_long

    def _custody(self) -> dict[int, tuple[float, float]]:
        """The z (world, this sample) of the gone neighbours this robot stands for in the
        centroid's network mean. A gone robot's state leaves the consensus with its edges,
        and the mean of the others' is then the team's less its z over n - 1: every robot's
        z_i moved by |z_j| / (n - 1) (8 cm on a 6-robot ring) to the survivors' centroid,
        and v_C with it. So one survivor feeds the gone robot's state as well, and one more
        member: the one of its neighbours (in its last message) with the smallest id not known
        gone. A neighbour heard again is its own member again."""
        kept = {}
        for j, z in self.departed.items():
            msg = self._latest.get(j)
            if msg is None or self._last_stamp is None or self._last_stamp - msg.stamp_ns <= self.timeout_ns:
                continue
            keeper = min((k for k in msg.edge_ids if k not in self.departed), default=None)
            if keeper == self.agent_id:
                kept[j] = z
        return kept

    def _filter_centroid_mean(self, mx: float, my: float) -> None:
        """The common offset in the team frame, low-passed (see _MEAN_TIME), and the spread of
        what the filter was fed around it: the filter's own error is about that spread times
        sqrt(a / 2)."""
        a = min(1.0, self.params.sample_time * self._gap / _MEAN_TIME)
        lx, ly = self._team_mean
        dx, dy = mx - lx, my - ly
        self._team_mean = (lx + a * dx, ly + a * dy)
        self._mean_jitter2 += a * (dx * dx + dy * dy - self._mean_jitter2)
        self.z_i_std = math.sqrt(0.5 * a * self._mean_jitter2)

    def _kinematics_settled(self, stamp: int, omega: float, z_i, live) -> bool:
        """Whether all our edge lengths have settled. From then on, our longest edge is our body
        frame, and we track when our z_i has settled (it stayed within centroid_settle_tol of
        one value in the body frame for fit_delay s, low-passed: the centroid consensus
        converges only after the lengths), and for how many samples every robot's has: the
        torque term of stage 8 is only right once every robot's z_i is, and a robot whose edge
        never settles leaves the centroid of a split graph, so it holds the team back. That
        count is min-flooded, min(own age, neighbours' counts + 1): the minimum over robots l of
        age_l(k - d_l) + d_l, d_l the distance to l. An unsettled robot holds it at d_l at most,
        the graph's diameter, far below the fit_delay samples it has to reach."""
        p = self.params
        if self._kinematics_since is None:
            if not self._edges_settled(stamp, live):
                return False
            self._kinematics_since = stamp
            # The longest edge turns its ends fastest apart: its direction is the least noisy.
            self._frame_edge = max((j for j, e in self.edges.items() if e.measured),
                                   key=lambda j: abs(self.edges[j].length))
        frame = self._body_frame(stamp, omega)
        if self._centroid_since is None:
            # Low-passed over 0.5 s: live, late messages make z_i jitter by millimetres per step.
            body = (frame[0] * z_i[0] + frame[1] * z_i[1], frame[0] * z_i[1] - frame[1] * z_i[0])
            lp = self._centroid_body
            a = min(1.0, p.sample_time / 0.5)
            body = self._centroid_body = body if lp is None else (lp[0] + a * (body[0] - lp[0]), lp[1] + a * (body[1] - lp[1]))
            anchor = self._centroid_anchor
            if anchor is None or math.dist(anchor[1], body) > p.centroid_settle_tol:
                self._centroid_anchor = anchor = (stamp, body)
            if stamp - anchor[0] >= p.fit_delay * 1e9:
                self._centroid_since = stamp
        else:
            # A neighbour gone silent (dead, cut off) is as good as unsettled: its share of the
            # force and torque stays frozen in every robot's totals, so the fits must not take
            # rows; they hold their values (a load's constants) until it speaks again.
            # So is a robot that loses more than _MAX_LOSS of its inputs: the fits bridge the gaps,
            # but so many leave the consensus and the frame too far behind (J 6 % off at 20 %).
            # And so is one whose messages come (or whose neighbours' come) more than _max_lag
            # late: the consensus, its gain scaled down for the lag, then tracks the turning
            # force and torque too loosely for the fits. Each robot's own fit had z_C 15-23 mm
            # off at 100-110 ms (the bound was 80 ms then); the team's pooled fit (pool_rotation)
            # 1-2 mm, with a std that the consensus error makes 5 times too large. At 150 ms
            # that std keeps everything unpublished, so the fits hold from there.
            # A gone neighbour whose inputs a survivor feeds (_custody) is no longer missing.
            for _, m in live:
                if m.kept_ids:
                    self._kept_known.update(m.kept_ids)
            self._kept_known.update(self._kept_fed)
            silent = len(self.neighbors) - len(live)
            if silent:
                heard = {j for j, _ in live}
                silent = sum(1 for j in self.neighbors if j not in heard
                             and not (j in self._kept_known and (j not in self._keeping or j in self._kept_fed)))
            lag = 0
            for _, m in live:
                edge_lag = self._edge_lag(m)
                if edge_lag > lag:
                    lag = edge_lag
            lag_s = lag * p.sample_time
            self._consensus_late = lag_s > self._consensus_lag
            if self.tree is not None:
                # A stamp's totals come back after up to 2 (n - 1) hops (a path rooted at one
                # end), each about this lag: waited for only tree_max_lag, on a 12-robot path
                # 100 ms late they came too late, the rows took the consensus' totals, and
                # nothing was published.
                self.tree.history_ns = max(self._tree_wait_ns, int(
                    _TREE_WAIT_MARGIN * 2 * (self.team_size - 1) * lag * self.ts_ns))
            degraded = (silent > 0 or self._loss_rate > _MAX_LOSS or lag_s > self._max_lag
                        or self._team_incomplete())
            self._own_age = 0 if degraded else self._own_age + 1
            # Each neighbour still heard from, by its newest message, aged by the samples since
            # it was sent: counting one sample per message, as in lockstep, made the count grow
            # by 1 per lag when messages came late (at 200 Hz 100 ms late, the fits waited 50 s
            # instead of 2).
            age = self._own_age
            for _, m in live:
                theirs = m.team_age + self._samples_since(m, stamp)
                if theirs < age:
                    age = theirs
            self.team_age = age
        return True

    def _edges_settled(self, stamp: int, live) -> bool:
        """Whether our edges have their lengths: all of them, or all but some that stayed
        without one for length_settle_time after the rest had theirs, each with a way round it
        (a common neighbour to which both ends have a length). Two robots pushing close together
        on a load that turns slowly move apart slower than direction_threshold, so their edge is
        never measured; on a complete graph of 12 it held every fit of the team back for the
        whole run (contact points 1.7 cm apart, 50 Hz). The way round keeps stage 5's graph of
        measured edges connected, so the centroid is the whole team's."""
        edges = self.edges
        waiting = tuple(j for j, e in edges.items() if not e.measured)
        if not waiting:
            return bool(edges)
        if len(waiting) == len(edges):
            self._others_settled = None
            return False
        since = self._others_settled
        if since is None or since[1] != waiting:
            self._others_settled = (stamp, waiting)
            return False
        if stamp - since[0] < self.params.length_settle_time * 1e9:
            return False
        heard = dict(live)
        for j in waiting:
            theirs = heard.get(j)
            if theirs is None or not any(l != j and l in edges and edges[l].measured and theirs.edge(l) is not None
                                         for l in theirs.edge_ids):
                return False
        return True

    def _samples_since(self, message: ExchangeMessage, stamp: int) -> int:
        """Sample times from a neighbour's message to our sample `stamp`: 1 in lockstep, where
        its message of sample k-1 meets our sample k; never less (a neighbour ahead of us)."""
        return max(1, (stamp - message.stamp_ns + self.ts_ns // 2) // self.ts_ns)

    def _track_departed(self, stamp: int, omega: float, z_i) -> None:
        """Robots gone: a neighbour silent beyond neighbor_timeout (its z is ours less our edge
        to it, z_ij = p_i - p_j), and those our neighbours found, flooded. Each z is held in
        our body frame, where it is constant (turned on by the rate instead, it drifted with
        the rate's errors: J 1 % off a minute after a death whose robot was stood for).
        One that speaks again is not taken back (the closed loop's team only shrinks)."""
        gone = self.departed
        if self._centroid_since is None:
            for j in gone:
                gone[j] = rotate(gone[j], omega * self.params.sample_time * self._gap)
            return
        fx, fy = self._frame
        body = self._departed_body
        for j, (bx, by) in body.items():
            gone[j] = (fx * bx - fy * by, fy * bx + fx * by)
        found = []
        heard_body = self._heard_body
        for j, msg in self._latest.items():      # one pass: this runs at every sample
            if stamp - msg.stamp_ns > self.departure_ns:
                if (self.sample - self._heard_at.get(j, 0)) * self.ts_ns <= self.departure_ns:
                    continue     # silent over our own stall: we were starved, maybe not it
                held = heard_body.get(j)
                if j not in gone and held is not None:
                    # Its z as it was while it was last heard, in our body frame, where it is
                    # constant. Worked out when it is found silent instead, from our z_i then
                    # and the edge turned on over the silence, it came out 27 mm off on a
                    # 6-robot ring at 200 Hz (our z_i had moved while its last sums stood
                    # frozen in the consensus), and J 1.7 % with it.
                    found.append((j, (fx * held[0] - fy * held[1], fy * held[0] + fx * held[1])))
                continue
            position = self.edges[j].position
            behind = stamp - self._edge_stamp.get(j, 0)
            if position is not None and behind <= _FRESH_SAMPLES * self.ts_ns:
                # The frame describes the previous sample; the edge its newest pair.
                lag = (behind - self.ts_ns) * 1e-9
                if lag:
                    position = rotate(position, omega * lag)
                zx, zy = z_i[0] - position[0], z_i[1] - position[1]
                heard_body[j] = (fx * zx + fy * zy, fx * zy - fy * zx)
            for k, d in enumerate(msg.departed_ids):
                if d not in gone and d != self.agent_id:
                    found.append((d, rotate((msg.departed_z[2 * k], msg.departed_z[2 * k + 1]),
                                            omega * (stamp - msg.stamp_ns) * 1e-9)))
        for j, (zx, zy) in found:
            if j not in gone:
                gone[j] = (zx, zy)
                body[j] = (fx * zx + fy * zy, fx * zy - fy * zx)

    def _switch_frame_edge(self, stamp: int, omega: float, turned: tuple[float, float]) -> int:
        """The frame edge's neighbour went silent: its direction no longer follows the load,
        and pulling the frame towards it turned the frame (and everything held in it: z_C, a
        gone robot's z) away with the rate's errors, 27 mm on a gone robot's z. The longest
        edge still heard from takes over, through the constant angle between its direction
        and the frame now (`turned`), so that the frame itself does not move."""
        live = [j for j, e in self.edges.items() if e.measured and e.direction is not None
                and stamp - self._edge_stamp.get(j, 0) <= self.timeout_ns]
        if not live:
            return self._frame_edge if self._frame_edge is not None else next(iter(self.edges))
        j = max(live, key=lambda k: abs(self.edges[k].length))
        direction = self._direction_at_frame_time(j, stamp, omega)
        if direction is None:
            raise RuntimeError("a frame edge without a direction")     # `live` only has edges with one
        ex, ey = direction
        fx, fy = turned
        # offset such that offset * direction = frame
        self._frame_offset = (fx * ex + fy * ey, fy * ex - fx * ey)
        self._frame_edge = j
        return j

    def _direction_at_frame_time(self, j: int, stamp: int, omega: float) -> tuple[float, float] | None:
        """Edge j's direction at the previous sample (the time the frame describes): turned by
        omega over the time between its newest data and then, which live messages make non-zero."""
        edge = self.edges[j]
        direction = edge.direction
        if direction is None or not edge.signed:
            return None
        lag = (stamp - self.ts_ns - self._edge_stamp.get(j, stamp - self.ts_ns)) * 1e-9
        return rotate(direction, omega * lag) if lag else direction

    def _body_frame(self, stamp: int, omega: float) -> tuple[float, float]:
        """A unit vector turning with the load at the previous sample (the time the rate
        describes). A complementary filter: turned on by omega every sample, and pulled towards
        the frame edge's direction (body-fixed, stage 2; see _direction_at_frame_time), the
        more the less noisy that direction is, and the faster that edge's ends move apart:
        near omega = 0 its direction is mostly noise."""
        frame_edge = self._frame_edge
        if frame_edge is None:
            raise RuntimeError("the body frame is asked for before its edge is chosen")
        turned = rotate(self._frame, omega * self.params.sample_time * self._gap)
        if self._frame_set and stamp - self._edge_stamp.get(frame_edge, stamp) > self.timeout_ns:
            frame_edge = self._switch_frame_edge(stamp, omega, turned)
        edge = self.edges[frame_edge]
        measured = self._direction_at_frame_time(frame_edge, stamp, omega)
        if measured is None:
            if not self._frame_set:
                raise RuntimeError("the body frame is asked for before its edge has a direction")
            measured = turned            # its sign is lost for now (EdgeEstimator.lost): turn only
        elif self._frame_offset[0] != 1.0:
            ox, oy = self._frame_offset
            measured = (ox * measured[0] - oy * measured[1], oy * measured[0] + ox * measured[1])
        if stamp - self._edge_stamp.get(frame_edge, stamp) > self.timeout_ns:
            measured = turned            # no edge left: turn only
        if not self._frame_set:
            self._frame_set = True
            self._frame = measured
            return measured
        fx, fy = turned
        # The gain of a steady Kalman filter whose prediction (omega) errs by _FRAME_RATE_ERROR
        # and whose measurement by the direction's noise, ts sigma_omega / sigma_theta, at most
        # _FRAME_GAIN. The fixed 0.1 alone (20 ms at 500 Hz) passed the direction's noise on to
        # every z_C: 2.0 mm off against the oracle's 0.39 (CoM 34 cm off, lab noise); with
        # lab noise the gain is now 0.005 at 500 Hz, 0.08 at 100 Hz. Without the cap, noise-free
        # runs at 50 Hz came out worse (J 0.006 -> 0.08 %): where the direction is all but
        # exact, what is left of its error is the edge filter's lag, not noise.
        noise = edge.direction_noise
        weight = min(_FRAME_GAIN, self.params.sample_time * self._gap * _FRAME_RATE_ERROR / noise) \
            * min(1.0, (edge.speed / (_FRAME_SPEED * self.params.direction_threshold)) ** 2)
        fx += weight * (measured[0] - fx)
        fy += weight * (measured[1] - fy)
        norm = math.hypot(fx, fy)
        self._frame = (fx / norm, fy / norm)
        return self._frame

    def _step_dynamics(self, stamp: int, omega: float, z_i, velocity, total_force, total_torque, live):
        """Stages 9 and 11, this robot's own fits; returns the z_C it publishes (its own or a
        neighbour's more certain one), NaN while no robot can vouch for one.

        The fits take rows only while every robot's z_i has been settled for fit_delay (the
        min-flooded team_age): a robot that restarts, or joins, sends team_age 0 until its
        kinematics have settled again, and until then the torque term and the totals are
        wrong; the fits pause (their windows restart) and keep publishing their last solution."""
        p = self.params
        self._wrench_history.append((total_force, total_torque, *self._own_wrench, stamp))
        paused = self.team_age < self._fit_delay
        if self.rotation is None and not paused:
            self.rotation = RotationFit(*self._fit_args)
        if self.tree is not None:
            return self._step_dynamics_by_stamp(stamp, omega, z_i, velocity, live, paused)
        # The rate and the frame describe sample k-1 (stage 6 pairs with neighbours' k-1) and
        # forces act from one sample to the next, so the fit gets the wrench of fit_input_delay
        # samples back; z_C is turned forward by omega*Ts to sample k.
        frame = self._frame
        rot = self.rotation
        own = self._own
        if rot is not None:
            # The team frame to our body frame, for pool_rotation's sums.
            turn = rotate(frame, -self.team_angle) if rot.pooled else None
            if rot.pooled and paused and stamp // self.ts_ns % self._pool_every == 0:
                self._export_pool(rot, turn)       # (while rows come, each batch exports them)
            if paused or self._gap > _BRIDGE_SAMPLES:
                rot.gap()
            else:
                held_force, held_torque, own_force, own_torque, _ = self._wrench_history[0]
                if rot.step(omega, frame, held_force, held_torque, self._gap, own_force, own_torque) and rot.pooled:
                    self._export_pool(rot, turn)
                    self._solve_pooled(rot, turn)
                if rot.fit is not own.rotation_fit:
                    own.refresh_rotation(rot, p)
                    self._share(own)
        z_c = self._best_com(stamp, omega, frame, own.body_com if own.rotation_ok else None, own.com_std, live, paused)
        if z_c is None:
            self.mass.gap()           # v_C is not known: the mass windows must not span this
            if own.mass_ok:
                own.drop_mass()
                self._share(own)
            return NAN2
        # Stage 11 on v_C of this sample (stage 10) and the net force held since the last one.
        if paused or self._gap > _BRIDGE_SAMPLES:
            self.mass.gap()
            return z_c
        held = self._wrench_history[-2]
        self.mass.step(self._com_velocity(omega, z_i, z_c, velocity), held[0], self._gap, self._com[1], held[2])
        if self.mass.fit is not own.mass_fit:
            own.refresh_mass(self.mass, p)
            self._share(own)
        return z_c

    def _step_dynamics_by_stamp(self, stamp: int, omega: float, z_i, velocity, live, paused: bool):
        """_step_dynamics with totals "tree": this sample's rows wait (a _FitRecord) until the
        tree's totals of their stamps have come, and are fitted on them, oldest first. The z_C
        published now is that of the fits so far."""
        p = self.params
        frame = self._frame
        rot = self.rotation
        own = self._own
        turn = rotate(frame, -self.team_angle) if rot is not None and rot.pooled else None
        if rot is not None and rot.pooled and paused and stamp // self.ts_ns % self._pool_every == 0:
            self._export_pool(rot, turn)
        z_c = self._best_com(stamp, omega, frame, own.body_com if own.rotation_ok else None, own.com_std, live, paused)
        if z_c is None and own.mass_ok:
            own.drop_mass()
            self._share(own)
        rot_wrench = self._wrench_history[0]
        first = len(self._wrench_history) < 2
        mass_wrench = self._wrench_history[0 if first else -2]
        self._records.append(_FitRecord(
            stamp, rot_wrench[4], mass_wrench[4], self._previous_stamp, omega, frame, self._gap,
            first or paused or self._gap > _BRIDGE_SAMPLES, velocity, z_i, NAN2 if z_c is None else z_c,
            self._com[1], rot_wrench[0], rot_wrench[1], rot_wrench[2], rot_wrench[3], mass_wrench[0],
            mass_wrench[2], not self._consensus_late))
        tree = self.tree
        assert tree is not None
        records = self._records
        n = self.team_size
        while records:
            r = records[0]
            if stamp - r.stamp < tree.history_ns and (
                    r.mass_stamp > tree.newest_total
                    or (r.mass_stamp not in tree.totals or r.rot_stamp not in tree.totals)
                    and tree.newest_total - r.mass_stamp < tree.patience_ns):
                break                      # (a stamp's totals may yet come out of order)
            records.popleft()
            rot_total = self._tree_total(r.rot_stamp, n, r.force, r.torque, r.consensus_ok)
            mass_total = self._tree_total(r.mass_stamp, n, r.mass_force, 0.0, r.consensus_ok)
            # The rate as the edges found it for the stamps themselves, now that they have
            # been paired: the one this sample had was carried forward from older pairings,
            # and its error, which follows the load's angular acceleration, biased J (-1.2 %
            # with messages 100 ms late).
            omega_then = self._rate_at(r.omega_stamp, r.omega)
            if rot is not None:
                if r.stop or rot_total is None:
                    rot.gap()
                else:
                    if rot.step(omega_then, r.frame, rot_total[0], rot_total[1], r.gap, r.own_force,
                                r.own_torque) and rot.pooled:
                        self._export_pool(rot, turn)
                        self._solve_pooled(rot, turn)
                    if rot.fit is not own.rotation_fit:
                        own.refresh_rotation(rot, p)
                        self._share(own)
            if r.stop or mass_total is None or math.isnan(r.z_c[0]):
                self.mass.gap()
                continue
            com_velocity = self._com_velocity(self._rate_at(r.stamp, omega_then), r.z_i, r.z_c, r.velocity)
            self.mass.step(com_velocity, mass_total[0], r.gap, r.com_std, r.own_mass_force)
            if self.mass.fit is not own.mass_fit:
                own.refresh_mass(self.mass, p)
                self._share(own)
        points = self._rate_points
        keep = records[0].omega_stamp if records else stamp
        while len(points) > 1 and points[1][0] <= keep:
            points.popleft()
        return NAN2 if z_c is None else z_c

    def _rate_at(self, stamp: int, otherwise: float) -> float:
        """The edges' mean rate at `stamp`, between the two pairings about it; `otherwise`
        where they have not both been made (or are more than _BRIDGE_SAMPLES apart)."""
        before: tuple[int, float] | None = None
        for point in self._rate_points:
            if point[0] >= stamp:
                if point[0] == stamp:
                    return point[1]
                if before is None or point[0] - before[0] > _BRIDGE_SAMPLES * self.ts_ns:
                    return otherwise
                share = (stamp - before[0]) / (point[0] - before[0])
                return before[1] + share * (point[1] - before[1])
            before = point
        return otherwise

    def _tree_total(self, stamp: int, n: int, force, torque: float,
                    consensus_ok: bool) -> tuple[tuple[float, float], float] | None:
        """The tree's totals of `stamp`; the last ones taken where that stamp was lost on
        the way; the consensus' (`force`, `torque`, of the same sample) where the tree has none,
        if they were taken at a lag they track (consensus_ok), else None: the row is a gap."""
        tree = self.tree
        assert tree is not None
        total = tree.total(stamp, n)
        if total is not None:
            self._tree_held = ((total[0], total[1]), total[2])
            self.tree_rows += 1
            return self._tree_held
        held = self._tree_held
        if held is not None and stamp < tree.newest_total and tree.total(tree.newest_total, n) is not None:
            self.tree_held_rows += 1
            return held
        self._tree_held = None
        if not consensus_ok:
            self.dropped_rows += 1
            return None
        self.consensus_rows += 1
        return (force, torque)

    def _export_pool(self, rot: RotationFit, turn) -> None:
        """Our own sums, turned into the team frame (`turn`: from it to our body frame), for the
        next consensus steps (pool_rotation): anew with every batch of rows, and every
        fit_solve_period while the fits pause, so that they follow the team angle (a restart
        turns it: sums left in the old frame turned the team's z_C by 117 degrees when the fits
        went on)."""
        reference = rot.team_sums(turn)
        reference.extend(self.mass.thrust_block())
        reference.append(1.0)
        self._pool_reference = reference

    def _solve_pooled(self, rot: RotationFit, turn) -> None:
        """Stage 9 on the team's mean sums (pool_rotation), turned from the team frame into our
        body frame; stage 11's next solves count the team's thrust block."""
        mean = self._consensus_mean
        having = mean[-1] if len(mean) > _CHANNELS else 0.0
        if having > 0.5 / self.team_size:
            end = len(mean) - 1 - THRUST_BLOCK
            rot.solve_team([v / having for v in mean[_CHANNELS:end]], turn, float(self.team_size))
            self.mass.team_thrust([v / having for v in mean[end:-1]], float(self.team_size))

    def _com_score(self, std: float, age: int) -> float:
        """A held z_C's std counted larger with age: doubled after com_hold_time."""
        return std * (1.0 + age * (self.params.sample_time / self.params.com_hold_time))

    def _best_com(self, stamp: int, omega: float, frame, own_body, own_std: float, live, paused: bool):
        """The z_C to publish among the one we hold, our own fit's, and those our neighbours
        still heard from send; kept in the body frame (`frame`, of the previous sample), where
        it stays valid while its robot is silent or restarting. A newer value from the robot
        that fitted the one we hold, since the same start, replaces it: its fit has seen more
        data, even if it is less sure now (an early fit can be sure and wrong). Between robots
        the smaller _com_score wins, so that an old value fades; ours on a tie. A value is held
        past neighbor_timeout since its robot fitted it only while the team is paused (a robot
        restarts): otherwise a robot whose fit stopped vouching for a value would leave it
        standing. Returns z_C in the world at this sample (turned by omega*Ts), None if none."""
        ts = self.params.sample_time
        score = self._com_score
        max_age = math.inf if paused else self.timeout_ns / self.ts_ns
        best = self._com_held                          # (body, std, age, (robot, session))

        def better(std: float, age: int, source) -> bool:
            if best is None:
                return True
            if source == best[3]:
                return age < best[2]
            return score(std, age) < score(best[1], best[2])

        if best is not None:
            best = (best[0], best[1], best[2] + 1, best[3]) if best[2] + 1 <= max_age else None
        me = (self.agent_id, self._session)
        if own_body is not None and (best is None or better(own_std, 0, me)
                                     or own_std <= score(best[1], best[2])):
            best = (own_body, own_std, 0, me)
        if self._frame_set and not math.isnan(self.omega):     # a relay is turned by our rate
            for _, msg in live:
                std = msg.com_std
                if not std >= 0.0 or (msg.team_size and msg.team_size != self.team_size):
                    continue            # NaN: it knows none; another team: another centroid
                lag = stamp - msg.stamp_ns
                # Live, a neighbour can be ahead of us (lag < 0): its value is not younger
                # than when it was fitted, and an age is sent as an unsigned integer.
                age = max(0, msg.com_age + round(lag / self.ts_ns))
                source = (msg.com_source, msg.com_session)
                if age > max_age or not better(std, age, source):
                    continue
                wx, wy = rotate(msg.com, omega * (lag * 1e-9 - ts))     # world, at the frame's time
                best = ((frame[0] * wx + frame[1] * wy, frame[0] * wy - frame[1] * wx), std, age, source)
        self._com_held = best
        if best is None:
            self._com = (NAN2, NAN, 0, (0, 0))
            return None
        (cx, cy), std, age, source = best
        z_c = rotate((frame[0] * cx - frame[1] * cy, frame[1] * cx + frame[0] * cy), omega * ts)
        self._com = (z_c, std, age, source)
        return z_c

    def _share(self, own: "_OwnFits") -> None:
        """What enters the agreement average: only what this robot vouches for (weight 0
        else), weighted by its precision."""
        p = self.params
        self._raw = [0.0] * 6
        if own.rotation_ok:
            w = _precision(own.inertia_std / own.inertia, p)
            self._raw[0:3] = (w, w * own.inertia, w * own.inertia_std)
        if own.mass_ok:
            w = _precision(own.mass_std / own.mass, p)
            self._raw[3:6] = (w, w * own.mass, w * own.mass_std)

    @staticmethod
    def _com_velocity(omega: float, z_i, z_c, velocity):
        """Stage 10: v_C = v_i - omega Q (z_i + z_C)."""
        return velocity_at(velocity, omega, (z_i[0] + z_c[0], z_i[1] + z_c[1]))

    def _agreed(self, mean, com_std: float):
        """(J, its std, m, its std, converged bits) to report: where asked (agreement), the
        precision-weighted average of the values the robots vouch for, once at least one does
        (a robot that cannot vouch for its own takes the team's); else its own. Converged
        bits are those of the reported values' uncertainty."""
        own = self._own
        inertia, inertia_std, mass, mass_std = own.inertia, own.inertia_std, own.mass, own.mass_std
        if self.params.agreement and self.team_age < self._fit_delay:
            # The team is not settled (a robot restarts or joins): the consensus passes through
            # a transient (its running sums start again from zero), and the fits pause. The
            # team's values of before hold, like the fits' own.
            if self._last_agreed is not None:
                inertia, inertia_std, mass, mass_std = self._last_agreed
        elif self.params.agreement:
            floor = 0.5 / self.team_size      # half a robot of the smallest weight, 1
            aw, aj, ajs, amw, am, ams = mean[_WRENCH:_CENTROID_AT]
            bound = self.params.publish_relative_std
            # A transient of the average (a robot's weight changing at once) can give a value
            # that is not physical (a std not above 0 too), or one less sure than the publishing bound:
            # then our own. With pool_rotation our own J is already the team's, and the average
            # only adds its transients: with messages 100 ms late it swung by 3 % about a
            # pooled J that held within 0.2 %.
            # So can one that moves by more than its std from one sample to the next, which no
            # value of a constant does: a robot's weight changing at once sent a neighbour's m
            # 6 % off for one sample, with a std of 2 % (four stages, 11 robots at 100 Hz).
            last_j, last_m = self._averages
            average_j = aj / aw if aw > floor and aj > 0.0 and 0.0 < ajs <= bound * aj else NAN
            average_m = am / amw if amw > floor and am > 0.0 and 0.0 < ams <= bound * am else NAN
            self._averages = (average_j, average_m)
            if (average_j == average_j and not abs(average_j - last_j) > ajs / aw
                    and not (self._pool_reference and own.rotation_ok)):
                inertia, inertia_std = average_j, ajs / aw
            if average_m == average_m and not abs(average_m - last_m) > ams / amw:
                mass, mass_std = average_m, ams / amw
            if not (math.isnan(inertia) and math.isnan(mass)):
                self._last_agreed = (inertia, inertia_std, mass, mass_std)
        return inertia, inertia_std, mass, mass_std, _converged_bits(self.params, inertia, inertia_std, com_std,
                                                                     mass, mass_std)

    @staticmethod
    def _identified(inertia: float, mass: float) -> int:
        """The team's fits identify what this robot publishes, even where its own do not."""
        return (0 if math.isnan(inertia) else IDENTIFIED_ROTATION) | (0 if math.isnan(mass) else IDENTIFIED_TRANSLATION)

    def _held(self, stamp: int, bits: int, inertia: float, mass: float) -> int:
        """Keep a bit only while its quantity has stayed within its bound of one value for
        converged_hold seconds (z_C in the body frame, where it does not turn)."""
        p = self.params
        return _steady_bits(stamp, self._converged_steady, (
            (CONVERGED_INERTIA, bits & CONVERGED_INERTIA != 0, (inertia,), p.converged_relative_std * inertia),
            (CONVERGED_MASS, bits & CONVERGED_MASS != 0, (mass,), p.converged_relative_std * mass),
            (CONVERGED_Z_C, bits & CONVERGED_Z_C != 0, self._body_com(), p.converged_com_std)))

    def _steady(self, stamp: int, inertia: float, inertia_std: float, mass: float, mass_std: float,
                z_c_std: float) -> int:
        """Bits of the quantities to publish: those that have stayed within publish_steady_*
        of one value for publish_hold seconds (z_C while its std is within publish_steady_com),
        at samples where their std is within publish_std_share of publish_steady_*. A value
        still moving by more than the lab targets is not a claim, nor one whose std is near
        them: values published with an honest std of 7-8 % were 5-6 % off. z_C comes out of
        the same fit as J, and only with it: a fit whose J has not settled yet gave z_C 2.4 cm
        off with a std of 4 mm (hard Coulomb friction, CoM 32 cm off)."""
        p = self.params
        bits = _steady_bits(stamp, self._published_steady, (
            (CONVERGED_INERTIA, not math.isnan(inertia), (inertia,), p.publish_steady_relative * inertia),
            (CONVERGED_MASS, not math.isnan(mass), (mass,), p.publish_steady_relative * mass),
            (CONVERGED_Z_C, self._com_held is not None and z_c_std <= p.publish_steady_com, self._body_com(),
             p.publish_steady_com)))
        # The std, sample by sample, without breaking the hold: the team's std is an average
        # of the robots' by consensus and can jump for a sample (0.7 % to 3.1 % and back), with
        # the value (a J 5.1 % off, std 3.6 %, messages 0-8 samples late). J's and m's first
        # claim starts only once the std has been within the share for publish_hold too: a
        # fit's std falls fastest while its first solves still carry a bias it does not see
        # (the pooled J of 12 robots at 50 Hz, 5.1 % low the moment its std reached 2.3 %).
        # z_C needs no run of its own, since it comes only with a J so claimed: a 5-s run of
        # its std kept a z_C within 1 mm unpublished through the last third (gen_33077).
        share = p.publish_std_share
        if not self._std_run(0, stamp, inertia_std <= share * p.publish_steady_relative * inertia):
            bits &= ~CONVERGED_INERTIA
        if not self._std_run(1, stamp, mass_std <= share * p.publish_steady_relative * mass):
            bits &= ~CONVERGED_MASS
        if not (z_c_std <= share * p.publish_steady_com and bits & CONVERGED_INERTIA):
            bits &= ~CONVERGED_Z_C
        self._claimed |= bits
        return bits

    def _std_run(self, i: int, stamp: int, within: bool) -> bool:
        """Whether quantity i (0 J, 1 m) may be published on its std: within the share now,
        and, before its first claim since the fits (re)started, for publish_hold already."""
        since = self._std_since
        if not within:
            since[i] = -1
            return False
        if since[i] < 0:
            since[i] = stamp
        return self._claimed & _CLAIM_BITS[i] != 0 or stamp - since[i] >= self._hold_ns

    def _body_com(self) -> tuple[float, float]:
        return NAN2 if self._com_held is None else self._com_held[0]

    def _message(self, k: int, stamp: int, velocity) -> ExchangeMessage:
        # Each edge vector is sent as of this message's stamp: the edge describes its newest
        # paired sample, which is one sample back in lockstep but D back when messages come D
        # late, so it is turned forward by its rate over the difference. Without that, the
        # receiver turned it by one sample only: at D = 10 (100 Hz) every edge was 9 samples
        # of rotation off and z_i 3 cm off, and stage 5 never settled.
        edge_z: list[float] = []
        for j in self.neighbors:
            edge = self.edges[j]
            position = edge.position
            if position is None:
                edge_z.extend(NAN2)
                continue
            behind = stamp - self._edge_stamp.get(j, stamp)
            edge_z.extend(rotate(position, edge.omega * behind * 1e-9) if behind > 0 else position)
        return ExchangeMessage(
            agent_id=self.agent_id, sample=k, stamp_ns=stamp, degree=len(self.neighbors),
            velocity=tuple(velocity), centroid=self.centroid.value, omega=self.omega,
            edge_ids=self.neighbors, edge_z=tuple(edge_z), flow=tuple(self.consensus.flow),
            team_age=self.team_age, converged_age=self.converged_age,
            departed_ids=tuple(self.departed) if self.departed else (),
            departed_z=tuple(v for z in self.departed.values() for v in z) if self.departed else (),
            com=self._com[0], com_std=self._com[1], com_age=self._com[2], com_source=self._com[3][0],
            com_session=self._com[3][1], edge_lag=tuple(self._lags[j].value for j in self.neighbors),
            team_angle=self.team_angle, leader=self._leader, kept_ids=tuple(sorted(self._kept_known)) if self._kept_known else (),
            team_size=self.team_size, **self._tree_fields(stamp))

    def _tree_fields(self, stamp: int) -> dict:
        tree = self.tree
        if tree is None:
            return {}
        up_count, entries = tree.fields(stamp)
        return {"tree_parent": tree.parent, "tree_depth": tree.depth, "tree_up_count": up_count, "tree": entries,
                "tree_through": tree.through}


class _FitRecord:
    """One sample's rows for stages 9 and 11, waiting for the tree's totals of their stamps
    (rot_stamp: the wrench stage 9 pairs with this sample's rate, fit_input_delay back;
    mass_stamp: the one held since the last sample), with the consensus' of the same stamps
    and whether they may stand in (consensus_ok: taken at a lag they track))."""
    __slots__ = ("stamp", "rot_stamp", "mass_stamp", "omega_stamp", "omega", "frame", "gap", "stop", "velocity",
                 "z_i", "z_c", "com_std", "force", "torque", "own_force", "own_torque", "mass_force", "own_mass_force",
                 "consensus_ok")

    def __init__(self, stamp: int, rot_stamp: int, mass_stamp: int, omega_stamp: int, omega: float,
                 frame: tuple[float, float], gap: int, stop: bool, velocity: tuple[float, float],
                 z_i: tuple[float, float], z_c: tuple[float, float], com_std: float,
                 force: tuple[float, float], torque: float, own_force: tuple[float, float], own_torque: float,
                 mass_force: tuple[float, float], own_mass_force: tuple[float, float], consensus_ok: bool):
        self.stamp = stamp
        self.rot_stamp = rot_stamp
        self.mass_stamp = mass_stamp
        self.omega_stamp = omega_stamp
        self.omega = omega
        self.frame = frame
        self.gap = gap
        self.stop = stop
        self.velocity = velocity
        self.z_i = z_i
        self.z_c = z_c
        self.com_std = com_std
        self.force = force
        self.torque = torque
        self.own_force = own_force
        self.own_torque = own_torque
        self.mass_force = mass_force
        self.own_mass_force = own_mass_force
        self.consensus_ok = consensus_ok


def _precision(relative_std: float, p: EstimatorParams) -> float:
    """Weight of a value in the agreement average: 1 at the publishing bound, at most _MAX_WEIGHT."""
    if not relative_std > 0.0:
        return _MAX_WEIGHT
    return min(_MAX_WEIGHT, (p.publish_relative_std / relative_std) ** 2)


def _steady_bits(stamp: int, steadies: list[Steady], checks) -> int:
    """The bits of the candidates (bit, candidate, value, tolerance) whose value has held still;
    a quantity that is not a candidate starts its hold again."""
    bits = 0
    for steady, (bit, candidate, value, tolerance) in zip(steadies, checks):
        if not candidate:
            steady.reset()
        elif steady.update(stamp, value, tolerance):
            bits |= bit
    return bits


def _converged_bits(p: EstimatorParams, inertia, inertia_std, com_std, mass, mass_std) -> int:
    """Bits of the quantities whose uncertainty is within the converged bound."""
    bits = 0
    if inertia_std <= p.converged_relative_std * inertia:
        bits |= CONVERGED_INERTIA
    if com_std <= p.converged_com_std:
        bits |= CONVERGED_Z_C
    if mass_std <= p.converged_relative_std * mass:
        bits |= CONVERGED_MASS
    return bits


class _OwnFits:
    """What this robot's own fits vouch for, worked out again only when a fit is solved anew
    (every fit_solve_period), not at every sample."""

    def __init__(self):
        self.rotation_fit = self.mass_fit = None        # the fits these values were taken from
        self.rotation_ok = self.mass_ok = False
        self.inertia = self.inertia_std = self.com_std = self.mass = self.mass_std = NAN
        self.body_com = NAN2
        self.friction = self.rotational_friction = NAN2
        self.identified = self.converged = 0

    def refresh_rotation(self, rot: RotationFit, p: EstimatorParams) -> None:
        fit = self.rotation_fit = rot.fit
        self.rotational_friction = rot.friction
        inertia, inertia_std, com_std = rot.inertia, rot.inertia_std, rot.com_std
        self.rotation_ok = (fit is not None and fit.excitation >= p.min_excitation and inertia > 0.0
                            and inertia_std <= p.publish_relative_std * inertia and com_std <= p.publish_com_std)
        if self.rotation_ok:
            self.inertia, self.inertia_std, self.com_std, self.body_com = inertia, inertia_std, com_std, rot.body_com
        else:
            self.inertia = self.inertia_std = self.com_std = NAN
            self.body_com = NAN2
        self._bits(p)

    def drop_mass(self) -> None:
        """No z_C is known any more, hence no v_C: the mass rests on it."""
        self.mass_ok = False
        self.mass = self.mass_std = NAN
        self.identified &= ~IDENTIFIED_TRANSLATION
        self.converged &= ~CONVERGED_MASS

    def refresh_mass(self, est: MassFit, p: EstimatorParams) -> None:
        fit = self.mass_fit = est.fit
        self.friction = est.friction
        mass, mass_std = est.mass, est.mass_std
        self.mass_ok = (fit is not None and fit.excitation >= p.min_excitation
                        and mass > 0.0 and mass_std <= p.publish_relative_std * mass)
        self.mass, self.mass_std = (mass, mass_std) if self.mass_ok else (NAN, NAN)
        self._bits(p)

    def _bits(self, p: EstimatorParams) -> None:
        self.identified = ((IDENTIFIED_ROTATION if self.rotation_ok else 0)
                           | (IDENTIFIED_TRANSLATION if self.mass_ok else 0))
        self.converged = _converged_bits(p, self.inertia, self.inertia_std, self.com_std, self.mass, self.mass_std)
