# Answer to one ~/query (geometry_msgs/PoseStamped), published on ~/reachability.
# SI units.  Consecutive queries follow one IK branch: the node continues from
# its previous answer with the same sub-steps and fold detection as ~/check_path.
#
# Frames: a query's header.frame_id must be empty or the node's frame_id
# parameter ("world" by default); any other frame is answered invalid_query
# (the node transforms nothing).  QoS of ~/query, ~/reachability and
# ~/cable_setpoints, on both sides: reliable, KEEP_LAST 100, volatile.  Queries
# that the keep-last queue overwrote while the node was busy are counted on
# /diagnostics as stream_queries_dropped (one publisher at a time).

# The query's header (stamp and frame), unchanged.
std_msgs/Header header
# True when the pose was reached on the followed branch and no condition holds.
bool reachable
# Primary condition ("none" when reachable): singular, no_solution, tension,
# ground, min_tension, rest_length, interference, or "invalid_query".
string condition
# Why, in words (the field for an invalid query).
string message
# True when this answer continued the previous one (same branch); false after a
# fresh start (the first query, or after the branch was lost).
bool continued
cdpr_workspace_msgs/Margins margins
# The IK solution at the pose; all zeros when none was reached.
cdpr_workspace_msgs/IKSolution solution
