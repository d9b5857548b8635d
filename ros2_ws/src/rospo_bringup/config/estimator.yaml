# Estimator parameters for every agent (the core's defaults). Pass with --params FILE to
# scripts/rospo, or params_file:= to the launch files. Docs: rospo_estimator/core/params.py.
/**:
  ros__parameters:
    direction_threshold: 0.044721359549995794
    direction_gain: 0.05
    length_window: 0.5
    length_limit: 30.0
    length_settle_tol: 0.002
    length_settle_time: 5.0
    rotate_centroid: true
    consensus_order: 3
    agreement: true
    observer_ke: 1.0
    observer_k: 10.0
    observer_friction: "viscous_coulomb"
    observer_friction_gain: 5.0
    initial_inertia: 1.0
    observer_scheme: "midpoint"
    observer_input_delay: 2
    inertia_filter_time: 5.0
    observer_delay: 2.0
    mass_window: 3.0
    mass_friction: "viscous_coulomb"
    mass_memory: 60.0
    mass_delay: 10.0
    neighbor_timeout: 0.5
