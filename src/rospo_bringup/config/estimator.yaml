# Estimator parameters for every agent (the core's defaults). Pass with --params FILE to
# scripts/rospo, or params_file:= to the launch files. Docs: rospo_estimator/core/params.py.
/**:
  ros__parameters:
    direction_threshold: 0.02
    direction_gain: 0.05
    length_window: 0.5
    length_limit: 30.0
    length_settle_tol: 0.002
    length_settle_time: 5.0
    rotate_centroid: true
    consensus_order: 0          # 0: by the rate, 4 stages below 75 samples/s, 3 from there
    wrench_consensus_order: 0   # the net force and torque alone; 0: 4 below 150 samples/s, else as above
    agreement: true
    pool_rotation: true         # stage 9 on the team's mean normal equations (set alike everywhere)
    rotation_friction: "auto"
    mass_friction: "auto"
    rotation_window: 1.5
    mass_window: 3.0
    rotation_memory: 60.0
    mass_memory: 60.0
    mass_row_com_std: 0.006
    mass_smoothing: 0.1         # s: moving average of v_C and the force in stage 11
    rotation_smoothing: 0.1     # s: moving average of the rate and the torque in stage 9
    thrust_tolerance: 0.01      # relative std of each robot's thrust coefficient, in stages 9's and 11's covariances
    fit_row_period: 0.02
    fit_solve_period: 0.1
    friction_f_critical: 10.0
    friction_slow_rate: 0.1     # rad/s and m/s: rows of windows spent below these, where a load
    friction_slow_speed: 0.04   # creeps or sticks, weigh less; 0 turns it off
    friction_slow_share: 0.5    # ... down to 0 at this share of the window
    fit_input_delay: 2
    totals: "tree"              # exact sums up a spanning tree; "consensus": stages 7-8's (set alike everywhere)
    tree_redundancy: 3          # with "tree": stamps each message repeats each way
    tree_max_lag: 2.0           # s a stamp's totals are waited for at least (longer where the tree's round trip at the lag is), then the consensus' are taken
    tree_patience: 0.15         # s one that newer ones went past is waited for (out of order), then held over
    fit_delay: 2.0
    publish_relative_std: 0.1
    publish_com_std: 0.05
    converged_relative_std: 0.015
    converged_com_std: 0.006
    converged_hold: 5.0
    publish_steady_relative: 0.05
    publish_steady_com: 0.02
    publish_hold: 5.0
    publish_std_share: 0.6
    min_excitation: 0.001
    com_hold_time: 30.0
    neighbor_timeout: 0.5
