# The safety verdict of ODT: for monitoring, verification and a safety controller's plausibility
# checks. ODT is not a safety-rated function (no performance level, no SIL).
# Published for every processed joint state and, between them, by a timer at safety.rate, so it
# never goes quiet; the topic offers a Deadline QoS of twice the timer's period.
uint8 OK=0               # every cylinder verified clear of its thresholds
uint8 WARNING=1          # some cylinder at or below its warning threshold
uint8 PROTECTIVE_STOP=2  # some cylinder at or below its stop threshold
uint8 UNKNOWN=3          # something could not be verified from current data: never read it as OK
std_msgs/Header header   # the joint state's stamp (a timer's message: the node's clock); world frame
uint8 state              # across cylinders: PROTECTIVE_STOP > UNKNOWN > WARNING > OK
string cylinder          # the cylinder that decided it; empty if none did
string obstacle          # the class of the obstacle that decided it: static, sensed, any, robot; empty if none
float64 distance         # m, that cylinder's distance to it; NaN if none, +inf out of range
float64 threshold        # m, the threshold in force that decided it (with SSM: S_p, or S_p + warning margin)
float64 joint_state_age  # s, age of the last joint state at publication (its stamp to the node's clock)
float64 map_age          # s, age of the map at publication (since it last changed)
string[] reasons         # every cause of a state other than OK
