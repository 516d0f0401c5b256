# A place on a path: on segment index (from waypoint index to index + 1; -1 at
# the first waypoint itself), the last inside pose, within 1 mm and 1 mrad of
# the crossing, and the condition that holds beyond it.
int32 index
geometry_msgs/Pose pose
# singular, no_solution, tension, ground, min_tension or rest_length.
string condition
# Arc length of the position from the first waypoint [m].
float64 arc_length
