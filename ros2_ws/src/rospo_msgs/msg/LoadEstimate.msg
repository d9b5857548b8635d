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
