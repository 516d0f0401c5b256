# The border poses of a horizontal workspace cross-section, SI units, world
# frame: pose k is at index k of every per-pose array (one message per pose
# serialises about 40 times slower: a 15 000-pose border took 200 ms to fill,
# send and read as BorderPoint[] in interface 0.2.0, 5 ms as arrays).

# Position of the platform's centre of mass G in the section plane [m].
float64[] x
float64[] y
# True when the pose is in the workspace (no outside condition holds).
bool[] inside
# Primary outside condition making the pose out: "none" for in poses, else one of
# singular, no_solution, tension, ground, min_tension, rest_length, interference,
# stability, region
# (just outside the bounding region, not solved).
string[] condition
# Every outside condition that holds at the pose, comma-separated ("" for in
# poses).
string[] violated
# Robots of 3 to 5 cables (cranes) only: the platform's orientation at the pose,
# roll, pitch, yaw [rad] (R = Rz(yaw) Ry(pitch) Rx(roll)), its free angles
# solved by the pose's own IK solution; NaN at a pose without one.  Empty for 6
# or more cables: the orientation is the request's (the result's rpy).
float64[] roll
float64[] pitch
float64[] yaw
# Certificates of the in poses' IK solutions when the request set certify
# (docs/method.md, section 7); empty otherwise.  Certified when h <= 1/2: then a
# unique solution of the 2n + 6 equations lies within certificate_r0 of the
# computed one and no other within certificate_r1 (radii in scaled unknowns
# fx/s_i, fz/s_i, L0/L, s_i the smaller of the platform weight F and the cable's
# fx, a crane's free angles in rad: dimensionless).  False and NaN at out poses
# and where the test did not run.
bool[] certified
float64[] certificate_h
float64[] certificate_r0
float64[] certificate_r1
# With the stability condition among the request's and certify: bounds of
# the stability margin (docs/method.md, section 13; minus the smallest
# eigenvalue of the scaled stiffness over m g / l, positive when unstable;
# dimensionless) over the solutions each certificate encloses, so a pose is
# certified stable when stability_margin_high < 0.  NaN where the pose is not
# certified; empty otherwise.
float64[] stability_margin_low
float64[] stability_margin_high
