# One pose of the approximate border of a horizontal workspace cross-section.

# Position of the platform's centre of mass G in the section plane [m], world frame.
float64 x
float64 y
# True when the pose is in the workspace (no outside condition holds).
bool inside
# Primary outside condition making the pose out: "none" for in poses, else one of
# singular, no_solution, tension, ground, min_tension, rest_length, region
# (just outside the bounding region, not solved).
string condition
# Every outside condition that holds at this pose.
string[] violated
# Certificate of the pose's IK solution, for in poses when the request set
# certify (docs/method.md, section 7): certified when h <= 1/2; then a unique
# solution of the 18 equations lies within certificate_r0 of the computed one
# and no other within certificate_r1 (radii in scaled unknowns fx/F, fz/F,
# L0/L: dimensionless).  NaN where not asked, not an in pose or not certified.
bool certified
float64 certificate_h
float64 certificate_r0
float64 certificate_r1
