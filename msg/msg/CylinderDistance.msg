# The distance of one robot cylinder to the occupied voxels of the map, in header.frame_id of the DistanceArray.
uint8 OK=0
uint8 OUT_OF_RANGE=1   # no occupied voxel within max_distance
uint8 NO_POSE=2        # a joint this cylinder depends on has never been received, or its robot's are stale
uint8 NO_MAP=3         # no map yet
string cylinder
string link
uint8 status
float64 distance       # m; +inf when OUT_OF_RANGE, NaN when NO_POSE or NO_MAP; 0 when in_collision
bool in_collision
geometry_msgs/Point cylinder_point   # closest point on the cylinder, header.frame_id; NaN unless OK
geometry_msgs/Point obstacle_point   # closest point on the voxel; NaN unless OK
geometry_msgs/Point voxel_center     # NaN unless OK
float64 voxel_size
