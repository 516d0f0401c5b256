# Margins of one IK solution to the workspace conditions, SI units, positive
# inside the workspace.  NaN where a margin does not apply.

# The smallest, over the cables, of a cable's tension limit minus its largest tension [N].
float64 tension
# Smallest tension along any cable minus the min_tension limit [N]; NaN when no limit.
float64 min_tension
# Altitude of each cable's lowest point above the ground [m].
float64[] ground_clearance
# Distance of each rest length to its nearest bound [m]; NaN when no bound is set.
float64[] rest_length
# With the interference condition: the distance between the two checked cables
# nearest their clearance (their radii plus the robot file's clearance) minus that
# clearance [m]; NaN without it (cables sharing a platform point are not checked).
float64 cable_clearance
# With the stability condition: the smallest eigenvalue of the platform's
# stiffness at fixed rest lengths, rotations counted as the arc they move the
# farthest attachment point through [N/m], positive where the equilibrium is
# stable; NaN without it.
float64 smallest_stiffness
# Condition number of the scaled reduced IK Jacobian (dimensionless; the
# singular limit is 1e8).
float64 condition_number
# Arc length along the path from this pose to the next place the path leaves
# the workspace (a requested condition's crossing or the end of the branch,
# located as the first violation is) [m]; NaN where the path does not leave it
# after this pose, at a pose outside, and at the last pose of a path (so always
# in the stream's answers: their pose ends the step).
float64 distance_to_border
