# An 8-cable fully constrained robot (docs/method.md, section 11).
#
# Design rationale: the layout of the fully constrained robots of the field
# (IPAnema 3 of Fraunhofer IPA and others): four cables from the top corners
# of the frame and four from its bottom corners, so that the cables can pull
# the platform in every direction and the tension distribution has internal
# forces of its own (their size is set by the distribution, docs/method.md,
# section 11).  The frame is CoGiRo-size-8's (15 m x 11 m x 6 m), its lower
# exit points 0.3 m above the ground, and the platform the same 1 m x 1 m x 0.5 m
# box, its top corners held from the top and its bottom corners from below, so
# that the two 8-cable robots compare cable for cable (same 4 mm steel rope as
# MARIONET-CRANE).  These are design values, not a copy of a built robot.
#
# Units: every length in this file is in `length_unit`; other quantities SI.
name: frame-8-fully-constrained
length_unit: m

winches:
  - [0.0, 0.0, 6.0]
  - [15.0, 0.0, 6.0]
  - [15.0, 11.0, 6.0]
  - [0.0, 11.0, 6.0]
  - [0.0, 0.0, 0.3]
  - [15.0, 0.0, 0.3]
  - [15.0, 11.0, 0.3]
  - [0.0, 11.0, 0.3]

attachments:
  - [-0.5, -0.5, 0.25]
  - [0.5, -0.5, 0.25]
  - [0.5, 0.5, 0.25]
  - [-0.5, 0.5, 0.25]
  - [-0.5, -0.5, -0.25]
  - [0.5, -0.5, -0.25]
  - [0.5, 0.5, -0.25]
  - [-0.5, 0.5, -0.25]

cable:
  young_modulus: 100.0e9    # Pa
  diameter: 0.004           # length_unit (4 mm)
  linear_density: 0.079     # kg/m
  max_tension: 13734.0      # N

platform:
  mass: 100.0               # kg

ground_altitude: 0.0        # length_unit

cross_section:
  altitude: 3.0             # length_unit
  rpy: [0.0, 0.0, 0.0]      # rad
  start: [7.5, 5.5]         # length_unit
