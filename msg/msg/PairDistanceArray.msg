# For every cylinder that has partners, its nearest partner of each kind, for one joint state.
std_msgs/Header header                         # the stamp of the joint state it answers; the world frame
string[] robots                                # the robots whose joint states were combined ("" for the one of robot.*)
builtin_interfaces/Time[] joint_state_stamps   # per robot, in the order of robots, the stamp of the joint state its pose
                                               # is from (of several topics for its joints, the oldest); 0 before any
PairDistance[] pairs                           # in cylinder order, ROBOT before SELF
float64 max_distance                           # the margin in force, m
