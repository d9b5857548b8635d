"""Gains, thresholds and sample time of the estimator, with the thesis' values where it gives them."""
import dataclasses
from dataclasses import dataclass

FRICTION_MODELS = ("auto", "none", "viscous", "viscous_coulomb")
TOTALS = ("consensus", "tree")


@dataclass(frozen=True)
class EstimatorParams:
    num_agents: int
    # Sample time of the input stream, s. The thesis ran its Simulink model at 0.002 s; the
    # bundled experiments come at 100 Hz, like a motion-capture system.
    sample_time: float = 0.01
    # Stage 2: hold the direction while |z_ij dot| is below Th1, m/s. The thesis' sqrt(0.002)
    # = 0.045 kept short edges (10 cm at 0.5 rad/s) from ever settling; 0.02 is four times a
    # motion-capture lab's relative-velocity noise.
    direction_threshold: float = 0.02
    # Stage 2: weight of a new direction sample against the rate-propagated one (1 = raw, as the
    # thesis; lower averages motion-capture noise without lag, the prediction turning it by omega*Ts).
    direction_gain: float = 0.05
    # Stage 3: baseline of the windowed least squares for the signed length, s.
    length_window: float = 0.5
    # Stage 3: saturation of the signed length, m (thesis: 30).
    length_limit: float = 30.0
    # Stage 3: the length is settled once it moved less than this (m) over length_settle_time
    # (thesis: 0.002 m over 10000 samples of 2 ms).
    length_settle_tol: float = 0.002
    length_settle_time: float = 5.0
    # Stage 5: turn the consensus state by omega * Ts every sample, so it does not lag the rotation.
    rotate_centroid: bool = True
    # Stages 7-8: stages of the cascaded dynamic average consensus (1 = the thesis' algorithm);
    # 0 chooses by the rate (consensus_stages): 4 below 75 samples/s, 3 from there.
    consensus_order: int = 0
    # Stages for the net force and torque alone (the fits' inputs), at least consensus_order's;
    # 0 chooses by the rate (wrench_consensus_stages): 4 below 150 samples/s, else as the others.
    wrench_consensus_order: int = 0
    # Scales every robot's consensus corrections (set it alike at every robot, so that the sums
    # stay exact). Each edge already scales its own by its measured lag L, the older end's, by
    # min(1, 0.6 pi / (2 L - 1)) (0.63 at 2 samples, 0.38 at 3, 0.27 at 4): without it, messages
    # 3 and more samples late made the running sums oscillate and grow without bound.
    consensus_gain: float = 1.0
    # Report the network average of the robots' own m, J and z_C (one more average consensus on
    # the same messages), so that the robots agree; False reports each robot's own values.
    agreement: bool = True
    # Solve stage 9 on the team's mean of every robot's normal equations (in the team frame; one
    # more single-stage consensus, 26 numbers per message), not on the robot's own alone. Each
    # robot's totals carry the consensus' tracking error; those errors sum to zero over the team,
    # so in the mean they cancel to first order: with messages 100 ms late, z_C 0.5 mm off
    # instead of 12-30 mm. Set it alike at every robot (the messages' length depends on it).
    pool_rotation: bool = True
    # Stages 9 and 11 are least-squares fits on the integrated laws of motion (rotation_fit.py,
    # mass_fit.py). Friction models: "auto" lets the data choose (none, viscous, viscous +
    # Coulomb); the others force one.
    rotation_friction: str = "auto"
    mass_friction: str = "auto"
    # Integration windows of the two fits, s.
    rotation_window: float = 1.5
    mass_window: float = 3.0
    # Memory of the fits (exponential forgetting), s: early rows, made while the kinematic and
    # consensus estimates were still settling, fade out.
    rotation_memory: float = 60.0
    mass_memory: float = 60.0
    # Stage 11's rows carry the error of the z_C that v_C was computed with: a row whose z_C
    # std was above this (m) is weighted down by (this / std)^2 (inf: every row alike).
    mass_row_com_std: float = 0.006
    # Stage 11 takes v_C, and every integrand with it, through one moving average this long,
    # s: v_C's noise at a window's ends would bias m low (mass_fit.py, moving_average.py).
    mass_smoothing: float = 0.1
    # Stage 9 takes the rate, and every integrand with it, through one moving average this
    # long, s (0: none): the rate's noise at a window's ends is white, and biased J low and
    # its std high (rotation_fit.py). Only with thrust_tolerance does the std stay honest.
    rotation_smoothing: float = 0.1
    # Each robot's thrust coefficient may be off by this much (relative standard deviation,
    # independent between robots): stages 9's and 11's covariances count what that does to J,
    # z_C and m (pool_rotation). No residual shows it, and in lab noise it is most of the error.
    thrust_tolerance: float = 0.01
    # One row every fit_row_period s, one solve every fit_solve_period s.
    fit_row_period: float = 0.02
    fit_solve_period: float = 0.1
    # F statistic a friction term must beat to enter a fit.
    friction_f_critical: float = 10.0
    # Below these a load creeps or sticks, where no smooth friction law holds: a fit's row is
    # weighted by 1 - (share of its window spent slower) / friction_slow_share, at least 0
    # (friction.slow_weight; 0 rad/s or m/s: every row alike).
    friction_slow_rate: float = 0.1
    friction_slow_speed: float = 0.04
    friction_slow_share: float = 0.5
    # Samples between the consensus force/torque and the rate they are paired with.
    fit_input_delay: int = 2
    # Where stages 9 and 11 take the team's net force and torque from: "tree", each stamp's
    # exact sums up and down a spanning tree (spanning_tree.py), paired by stamp with this
    # robot's kinematics of that stamp, some hops late (where the tree does not count the whole
    # team, the consensus'); or "consensus", stages 7-8, at once, with the consensus' tracking
    # error, which grows with the messages' delay: at 100 ms J's std was four times the
    # tree's. In lockstep the tree did as well or better over seeds 35000-35019 (mass median
    # 0.05 -> 0.02 % noise-free, 0.28 -> 0.23 % lab). Set it alike at every robot.
    totals: str = "tree"
    # With totals "tree": the stamps each message repeats each way (one lost message loses
    # none); how long a robot waits for a stamp's totals before it takes the consensus', s,
    # at least (longer where the tree's round trip at the messages' lag is: 2 (n - 1) hops,
    # times 1.5); and how long for one that newer ones have gone past (it may come out of
    # order) before it gives it up, s: the fits then hold the last totals over it.
    tree_redundancy: int = 3
    tree_max_lag: float = 2.0
    tree_patience: float = 0.15
    # A robot's z_i counts as settled once it stayed within centroid_settle_tol (m) of one value
    # in the body frame for fit_delay s; stage 9 starts once every robot's has (by consensus).
    centroid_settle_tol: float = 0.01
    fit_delay: float = 2.0
    # A robot's own fit counts (it is shared with the team and may be published) once its
    # standard deviation is below publish_*, and is flagged converged below converged_*
    # (relative for m and J, metres for z_C); before, it is NaN. The converged bounds are a
    # third of the lab-noise targets (5 %, 2 cm).
    publish_relative_std: float = 0.1
    publish_com_std: float = 0.05
    converged_relative_std: float = 0.015
    converged_com_std: float = 0.006
    # ... and only once it has also stayed within those bounds (of m, J, and of z_C in the body
    # frame) for this long, s: an uncertainty taken from the residuals cannot see every bias.
    converged_hold: float = 5.0
    # A quantity is published (not NaN) only once it has also stayed within publish_steady_*
    # (the lab-noise targets: relative for m and J, metres for z_C in the body frame) of one
    # value for publish_hold s, and z_C only while its std is within publish_steady_com: the
    # first solves after a fit is excited can be off by more than their std says.
    publish_steady_relative: float = 0.05
    publish_steady_com: float = 0.02
    publish_hold: float = 5.0
    # ... and only while its std is within this share of those bounds (3 %, 1.2 cm): values
    # published with an honest std of 7-8 % were 5-6 % off, beyond the targets. J and m are
    # first published (since the fits (re)started) only once that std has held for
    # publish_hold s too: a J 5.1 % off was published the moment its std fell to 2.3 %.
    publish_std_share: float = 0.6
    # Smallest eigenvalue of a fit's normalized information matrix below which the data do not
    # identify the load (its columns are nearly collinear: no excitation).
    min_excitation: float = 1e-3
    # A z_C relayed from another robot (the most certain one is; see agent.py) is held in the
    # body frame, its std counted larger with age: doubled after this long, s.
    com_hold_time: float = 30.0
    # A neighbour whose newest data is older than this (s, by stamps) is left out until it speaks again.
    neighbor_timeout: float = 0.5

    def __post_init__(self):
        if self.num_agents < 1:
            raise ValueError(f"num_agents must be at least 1, got {self.num_agents}")
        if not self.sample_time > 0:
            raise ValueError(f"sample_time must be positive, got {self.sample_time}")
        for name in ("rotation_friction", "mass_friction"):
            if getattr(self, name) not in FRICTION_MODELS:
                raise ValueError(f"{name} must be one of {FRICTION_MODELS}, got {getattr(self, name)!r}")
        for name in ("com_hold_time", "rotation_window", "mass_window", "rotation_memory", "mass_memory",
                     "mass_row_com_std", "mass_smoothing", "fit_row_period", "fit_solve_period",
                     "publish_steady_relative", "publish_steady_com", "publish_std_share", "friction_slow_share"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        for name in ("rotation_smoothing", "thrust_tolerance"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be at least 0, got {getattr(self, name)}")
        if self.consensus_order < 0:
            raise ValueError(f"consensus_order must be at least 0 (0: by the rate), got {self.consensus_order}")
        if self.wrench_consensus_order and self.wrench_consensus_order < self.consensus_stages:
            raise ValueError(f"wrench_consensus_order must be at least the other channels' "
                             f"{self.consensus_stages} stages (or 0: by the rate), got {self.wrench_consensus_order}")
        if not 0.0 < self.consensus_gain <= 1.0:
            raise ValueError(f"consensus_gain must be in (0, 1], got {self.consensus_gain}")
        for name in ("converged_hold", "publish_hold", "friction_slow_rate", "friction_slow_speed"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be at least 0, got {getattr(self, name)}")
        if self.totals not in TOTALS:
            raise ValueError(f"totals must be one of {TOTALS}, got {self.totals!r}")
        if self.tree_redundancy < 1 or not self.tree_max_lag > 0 or not 0 < self.tree_patience < self.tree_max_lag:
            raise ValueError(f"tree_redundancy must be at least 1, tree_max_lag positive and tree_patience in "
                             f"(0, tree_max_lag), got {self.tree_redundancy}, {self.tree_max_lag} and {self.tree_patience}")
        if self.fit_input_delay < 0:
            raise ValueError(f"fit_input_delay must be at least 0, got {self.fit_input_delay}")
        if not 0.0 < self.direction_gain <= 1.0:
            raise ValueError(f"direction_gain must be in (0, 1], got {self.direction_gain}")

    @property
    def consensus_stages(self) -> int:
        """The consensus order in use. Its tracking error is of the order of the order-th
        difference of the totals from one sample to the next, which grows as the rate falls:
        at 50 Hz, 9-12 robots fitted J 4-5 % off with three stages (the true totals: 0.1 %).
        Four there took the noise-free runs all in target from 70 to 74 of 84 (seeds 21000-21199
        and 24000-24199 at 50 Hz; lab 73 to 76); five there published more values beyond the
        targets. At 100 Hz four on every channel took a 12-robot star from a J std of 3.4 %
        (NaN) to 0.9 % (gen_29003), but on the 4-robot rospo_noisy the closed loop tracked v_C
        1.57 times the known-parameter controller (1.5 is the goal), and after a death a
        robot's consensus of |z_i|^2 went negative for a while: three stay there, and the net
        wrench alone runs four (wrench_consensus_stages; the loop then tracks at 1.43)."""
        if self.consensus_order:
            return self.consensus_order
        return 4 if self.sample_time > 1.0 / 75.0 else 3

    @property
    def wrench_consensus_stages(self) -> int:
        """The stages the net force and torque run. The fits see the consensus' tracking error
        of these three channels alone, and stage 9 pooled over the team (pool_rotation) holds it
        in its residual: a fourth stage at 100 Hz took a 12-robot star from a J std of 3.4 %
        (NaN) to 0.9 % (J 0.2 % off, gen_29003), and the noise-free runs all three in target of
        29000-29029 from 26 to 27 (lab 25 to 26, z_C's oracle ratio 1.51 to 1.39); on the 100
        Hz members of 30000-30079, 10 to 11 of 14 (lab 12 to 13), none published beyond the
        targets. The centroid, the counts and |z_i|^2 keep consensus_stages (above)."""
        if self.wrench_consensus_order:
            return self.wrench_consensus_order
        if self.consensus_order:
            return self.consensus_order
        return max(self.consensus_stages, 4 if self.sample_time > 1.0 / 150.0 else 3)

    def samples(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.sample_time)))

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def replace(self, **changes) -> "EstimatorParams":
        return dataclasses.replace(self, **changes)
