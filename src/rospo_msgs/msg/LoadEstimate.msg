# One robot's estimate of the load, for one input sample.
# Quantities not estimated yet are NaN.

std_msgs/Header header        # stamp = stamp of the input sample this estimate is for; frame_id "world"
uint32 agent_id
float64 mass                  # kg
float64 inertia               # kg m^2, about the CoM
geometry_msgs/Vector3 z_i     # p_i - p_G, world frame, m (z = 0)
geometry_msgs/Vector3 z_c     # p_G - p_C, world frame, m (z = 0)
float64 omega                 # rad/s
geometry_msgs/Vector3 v_c     # CoM velocity, world frame, m/s (z = 0)

# Extensions (not part of the stable surface of interfaces.md section 3).
uint64 sample                 # index of the input sample since the agent started
uint32 stages_ready           # bit s-1 set when stage s (1..11) has an estimate
uint32 rejected_samples       # own input samples rejected so far (NaN, inf, stale)
uint32 rejected_messages      # neighbour messages rejected so far (NaN, inf, stale, foreign)

# How far to trust it (extensions). One standard deviation of mass (kg), inertia (kg m^2) and
# z_c (m, the larger principal one), all three counting the declared thrust_tolerance
# (a thrust error no residual shows); NaN with the quantity. A quantity is published (not NaN)
# only once its standard deviation is below the publishing bound (z_c: 2 cm) and its value has
# stayed within the lab-noise targets (5 %, 2 cm) of one value for publish_hold (5 s), and never
# when m <= 0 or J <= 0. v_c is published with z_c.
float64 mass_std
float64 inertia_std
float64 z_c_std
uint32 converged              # bits: 1 mass, 2 inertia, 4 z_c, 8 z_i, 16 omega, 32 v_c within the converged bound
uint32 identified             # bits: 1 the rotation fit (J, z_c) is excited, 2 the translation fit (mass) too
float64[2] friction           # translational viscous (N s/m) and Coulomb (N) friction found; 0 = not called for
float64[2] rotational_friction   # rotational viscous (N m s) and Coulomb (N m)
float64 z_norm2_sum           # sum over the team of |z_k|^2, m^2 (consensus), for the control law; NaN before z_i settles
uint32 team_converged_age     # samples for which every robot's m, J and z_c have been converged (0: not all yet); the closed loop switches on it

# Degradation (extensions), counted since the agent started: live inputs lost or late.
uint32 missed_samples         # own input samples that never came (gaps in the input stamps)
uint32 lost_messages          # neighbour messages that never came (gaps in their sample numbers)
uint32 late_messages          # neighbour messages more than one sample old when they arrived
uint32 stale_neighbors        # neighbours not heard from within neighbor_timeout, now
float64 z_i_std               # m: uncertainty of z_i from the common offset taken out of it
uint32 team_size              # robots the totals count: num_agents, or more once a robot outside the graph file joined
