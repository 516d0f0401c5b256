# One solution of the inverse kinematics of a robot of c cables (3 to 12) with sagging
# (Irvine elastic catenary) cables.  SI units throughout; index i = cable i+1; every
# per-cable array has c values (interface version 0.1.0: they had 6).

# Orientation of the platform in this solution, roll, pitch, yaw [rad]
# (R = Rz(yaw) Ry(pitch) Rx(roll)): the request's for 6 or more cables; for a
# crane (3 to 5 cables) its imposed angles with the free ones solved (from
# interface version 0.3.0; ignored where an IKSolution is a seed).
float64[3] rpy

# Horizontal component of the force applied on cable i at its platform end B_i,
# in the cable's vertical plane (pointing from winch A_i towards B_i) [N], > 0.
float64[] fx
# Vertical component (z up) of the force applied on cable i at B_i [N].
float64[] fz
# Unstrained (rest) length of cable i [m].
float64[] rest_length
# Tension of cable i at its winch A_i [N].
float64[] tension_at_winch
# Tension of cable i at the platform B_i [N].
float64[] tension_at_platform
# Altitude (world z) of the lowest point of cable i [m].
float64[] lowest_point_z
# Largest scaled residual of the 2c + 6 IK equations (dimensionless).
float64 residual
# Condition number of the scaled reduced 6 x c IK Jacobian (dimensionless);
# large values mean the pose is close to a singularity.
float64 condition_number
# Newton iterations used to reach this solution.
uint32 iterations
