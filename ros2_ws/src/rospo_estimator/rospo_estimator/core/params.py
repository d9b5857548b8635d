"""Gains, thresholds and sample time of the estimator, with the thesis' values where it gives them."""
import dataclasses
import math
from dataclasses import dataclass

FRICTION_MODELS = ("none", "viscous", "viscous_coulomb")


@dataclass(frozen=True)
class EstimatorParams:
    num_agents: int
    # Sample time of the input stream, s. The thesis ran its Simulink model at 0.002 s; the
    # bundled experiments come at 100 Hz, like a motion-capture system.
    sample_time: float = 0.01
    # Stage 2: hold the direction while |z_ij dot| is below Th1 (thesis: sqrt(0.002) m/s).
    direction_threshold: float = math.sqrt(0.002)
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
    # Stages 7-8: stages of the cascaded dynamic average consensus (1 = the thesis' algorithm).
    consensus_order: int = 3
    # Report the network average of the robots' own m, J and z_C (one more average consensus on
    # the same messages), so that the robots agree; False reports each robot's own values.
    agreement: bool = True
    # Stage 9: observer gains. The thesis' k_e1 is observer_ke, its k_e2 is observer_k.
    observer_ke: float = 1.0
    observer_k: float = 10.0
    # Stage 9: rotational friction terms estimated alongside z_C and J (thesis model: "none").
    observer_friction: str = "viscous_coulomb"
    observer_friction_gain: float = 5.0
    initial_inertia: float = 1.0
    # Stage 9: "midpoint" (second order, forces held over the sample) or "backward_euler" (the thesis').
    observer_scheme: str = "midpoint"
    # Stage 9: samples between the consensus force/torque and the rate they are paired with.
    observer_input_delay: int = 2
    # Stage 9: time constant of a low-pass on the reported J (0 = none). J is constant, so once
    # the observer has converged the filter only takes out its noise-driven wander.
    inertia_filter_time: float = 5.0
    # Stage 9 starts this long after the robot's own kinematic stages settled, s.
    observer_delay: float = 2.0
    # Stage 11: integration window of the mass regression, s, and its friction model.
    mass_window: float = 3.0
    mass_friction: str = "viscous_coulomb"
    # Stage 11: memory of the mass regression, s (inf = plain least squares, as the thesis).
    mass_memory: float = 60.0
    # Stage 11 starts this long after the observer, s (z_C must be close before v_C is usable).
    mass_delay: float = 10.0
    # A neighbour whose newest data is older than this (s, by stamps) is left out until it speaks again.
    neighbor_timeout: float = 0.5

    def __post_init__(self):
        if self.num_agents < 1:
            raise ValueError(f"num_agents must be at least 1, got {self.num_agents}")
        if not self.sample_time > 0:
            raise ValueError(f"sample_time must be positive, got {self.sample_time}")
        for name in ("observer_friction", "mass_friction"):
            if getattr(self, name) not in FRICTION_MODELS:
                raise ValueError(f"{name} must be one of {FRICTION_MODELS}, got {getattr(self, name)!r}")
        if self.observer_scheme not in ("midpoint", "backward_euler"):
            raise ValueError(f"observer_scheme must be midpoint or backward_euler, got {self.observer_scheme!r}")
        if not 0.0 < self.direction_gain <= 1.0:
            raise ValueError(f"direction_gain must be in (0, 1], got {self.direction_gain}")

    def samples(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.sample_time)))

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def replace(self, **changes) -> "EstimatorParams":
        return dataclasses.replace(self, **changes)
