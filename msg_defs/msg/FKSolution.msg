# One solution of the forward kinematics: a pose of the platform held by its c
# sagging cables (3 to 12) of the given rest lengths.  SI units; index i = cable i+1;
# every per-cable array has c values.

# Position of G [m] and orientation (unit quaternion) in the world frame.
geometry_msgs/Pose pose
# The same orientation as roll, pitch, yaw [rad], R = Rz(yaw) Ry(pitch) Rx(roll).
float64[3] rpy
# Force components on cable i at the platform [N] (as in IKSolution).
float64[] fx
float64[] fz
# Tension of cable i at its winch [N].
float64[] tension_at_winch
# Largest scaled residual of the 2c + 6 equations (dimensionless).
float64 residual
# Condition number of the scaled reduced IK Jacobian at this pose.
float64 condition_number
# Workspace conditions this pose violates: tension_above_limit, below_ground, near_singular,
# escaped (a rest length above 10 chords or fx below 1e-6 of the platform weight).
string[] flags
