# The distances of every robot cylinder for one joint state.
std_msgs/Header header
CylinderDistance[] cylinders   # every cylinder, in description order
float64 min_distance           # over the cylinders whose status is OK; +inf if none
string closest_cylinder        # empty if none
float64 max_distance           # the margin in force
uint32 voxels_in_region
uint64 map_revision
float64 latency                # s, from the joint state's arrival at the node to this publication
