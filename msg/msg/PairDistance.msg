# The nearest cylinder of one kind to one cylinder, in header.frame_id of the PairDistanceArray.
uint8 ROBOT=0          # kind: a cylinder of another robot
uint8 SELF=1           # kind: a cylinder of the same robot that may collide with it
uint8 OK=0             # status: a cylinder of this kind within max_distance
uint8 OUT_OF_RANGE=1   # status: none within max_distance
uint8 NO_POSE=2        # status: this cylinder or one of its partners of this kind has no pose
string cylinder
string other           # the nearest cylinder of this kind; empty unless OK
uint8 kind
uint8 status
float64 distance       # m; +inf when OUT_OF_RANGE, NaN when NO_POSE; 0 when in_collision
bool in_collision
geometry_msgs/Point cylinder_point   # closest point on the cylinder, header.frame_id; NaN unless OK
geometry_msgs/Point other_point      # closest point on the other cylinder; NaN unless OK
