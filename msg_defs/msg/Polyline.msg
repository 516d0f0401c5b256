# Part of the polygonal border of a cross-section bounded by one outside condition.

# The condition bounding the workspace along this polyline (singular, no_solution,
# tension, ground, min_tension, rest_length, interference, stability, region, or
# a custom one).
string condition
# True when the polyline closes on itself (its last vertex joins the first).
bool closed
# Vertices in order, the workspace on the left [m], world frame, at the
# section's altitude.
float64[] x
float64[] y
