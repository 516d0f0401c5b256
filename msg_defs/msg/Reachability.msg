# Answer to one ~/query (geometry_msgs/PoseStamped), published on ~/reachability.
# SI units.  Consecutive queries follow one IK branch: the node continues from
# its previous answer with the same sub-steps and fold detection as ~/check_path.

# The query's header (stamp and frame), unchanged.
std_msgs/Header header
# True when the pose was reached on the followed branch and no condition holds.
bool reachable
# Primary condition ("none" when reachable): singular, no_solution, tension,
# ground, min_tension, rest_length, or "invalid_query".
string condition
# Why, in words (the field for an invalid query).
string message
# True when this answer continued the previous one (same branch); false after a
# fresh start (the first query, or after the branch was lost).
bool continued
cdpr_workspace_msgs/Margins margins
# The IK solution at the pose; all zeros when none was reached.
cdpr_workspace_msgs/IKSolution solution
