# What robot i sends its graph neighbours after computing sample k.
# Size grows with the robot's degree only, never with the number of robots.

std_msgs/Header header        # stamp of sample k; frame_id "world"
uint32 agent_id
uint64 sample                 # k
uint32 degree                 # |N_i|, for the Metropolis weights
float64[2] velocity           # v_i(k), contact velocity, world frame, m/s
float64[2] centroid           # z_i estimate (p_i - p_G) after sample k, m
float64 omega                 # own rate estimate, rad/s (NaN until known)
uint32[] edge_ids             # neighbour j of each edge estimate below
float64[] edge_z              # own z_ij estimate per neighbour, x then y (NaN until known)
float64[] flow                # running sums of the cascaded consensus: per stage mean-force x, y, torque term and the
                              # other channels (agent.py); then, with pool_rotation, the single-stage ones: stage 9's normal equations and thrust block, stage 11's thrust block
uint32 team_age               # samples for which every robot's z_i has been settled, as far as this robot knows
uint32 converged_age          # samples for which every robot's m, J and z_C have been converged, as far as this robot knows
uint32[] departed_ids         # robots found gone (silent beyond the neighbour timeout), flooded
float64[] departed_z          # their z (world frame, at this message's stamp), x then y
float64[2] com                # the most certain z_C this robot knows, own or relayed: world frame, at this stamp, m
float64 com_std               # its standard deviation, m (NaN: none known)
uint32 com_age                # samples since the robot that fitted it did so
uint32 com_source             # the robot that fitted it (0: none)
int64 com_session             # the stamp that robot started at, ns (a restart makes a new source)
uint32[] edge_lag             # per edge of edge_ids: how many samples old this robot's pairings on it are (1 in lockstep)
float64 team_angle              # the team's frame angle after sample k, rad: own integral of the rate, held to the neighbours' by consensus (NaN: none)
uint32[] kept_ids               # robots found gone whose input samples a survivor feeds into the consensus in their stead, flooded
uint32 leader                   # the smallest id no robot is known to have found gone, min-flooded (0: none)
uint32 team_size                # the robots this robot's totals count: num_agents, or more once a robot joined (0: unknown)
# With the estimator's totals "tree" (spanning_tree.py; else 0, 255, 0, empty, 0): exact team totals up and down a spanning tree
uint32 tree_parent              # the neighbour this robot takes for its parent toward the root (the leader); 0: none
uint32 tree_depth               # hops to the root (255: no path)
uint32 tree_up_count            # entries of tree sent up (sums over this robot's subtree); the rest are the team's totals sent down
float64[] tree                  # 5 per entry, for the last few stamps: the stamp less this message's (ns, a whole number),
                                # force x, y (N), torque term about the contact centroid (N m), robots counted
int64 tree_through              # every stamp up to this one (ns) whose sum it will ever send up, it has sent
