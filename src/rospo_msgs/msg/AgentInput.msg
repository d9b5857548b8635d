# One robot's input sample in one message: what /agent_<i>/contact_twist and /agent_<i>/force
# carry (interfaces.md section 3), together on their one stamp. rospo's bridge publishes it on
# /agent_<i>/input for every sample, and the split pair only while something subscribes to them:
# one delivery per robot and sample instead of two is what lets the graph keep up at 500 Hz on
# two cores. An agent takes whichever comes; once this one does, it leaves the pair.
std_msgs/Header header              # stamp of the sample; frame_id "world"
geometry_msgs/Vector3 velocity      # contact-point velocity, world frame, m/s (z = 0)
geometry_msgs/Vector3 force         # force the robot applies, world frame, N (z = 0)
float64 torque                      # the robot's own torque about z, N m (0 on ROSPO)
