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
