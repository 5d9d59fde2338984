# For every cylinder that has partners, its nearest partner of each kind, for one joint state.
std_msgs/Header header                         # the stamp of the newest joint state combined; the world frame
string[] robots                                # the robots whose joint states were combined ("" for the one of robot.*)
builtin_interfaces/Time[] joint_state_stamps   # the stamp of each robot's joint state, in the order of robots
PairDistance[] pairs                           # in cylinder order, ROBOT before SELF
float64 max_distance                           # the margin in force, m
