# An 8-cable suspended robot of CoGiRo's size (docs/method.md, section 11).
#
# CoGiRo (LIRMM and Tecnalia) is a suspended parallel robot of 8 cables in a
# frame of 15 m x 11 m x 6 m (Gouttefarde et al., IEEE T-RO 2015); its exact
# exit and attachment points are not published as a table, so this robot is a
# design of that size and that layout, not a copy: the 8 exit points are at the
# top of the frame's four posts, two per post, 0.2 m apart along the frame's
# sides; the platform is a 1 m x 1 m x 0.5 m box whose two cables from each post
# cross, one to a top corner and one to a bottom corner, as in CoGiRo's
# "crossed" suspended arrangement, which holds the platform's orientation
# better than cables to the nearest corners.  Along each side of the frame the
# two cables that cross each other (1 and 3, 4 and 6, 5 and 7, 8 and 2) go one
# to a top and one to a bottom corner: the nearest pair is then 0.25-0.28 m
# apart in the middle of the frame, and cables touch only on thin lines of
# poses near the posts (the interference condition, docs/method.md section 12).
# With both to top corners (this file before interface 0.4.0) they passed
# within millimetres of each other at nearly every pose, and touched at the
# symmetric ones.  The cable is MARIONET-CRANE's (a 4 mm steel rope) so that
# both robots compare cable for cable.
#
# Units: every length in this file is in `length_unit`; other quantities SI.
name: CoGiRo-size-8
length_unit: m

winches:
  - [0.2, 0.0, 6.0]
  - [0.0, 0.2, 6.0]
  - [14.8, 0.0, 6.0]
  - [15.0, 0.2, 6.0]
  - [14.8, 11.0, 6.0]
  - [15.0, 10.8, 6.0]
  - [0.2, 11.0, 6.0]
  - [0.0, 10.8, 6.0]

attachments:
  - [0.5, -0.5, 0.25]
  - [-0.5, 0.5, -0.25]
  - [-0.5, -0.5, -0.25]
  - [0.5, 0.5, 0.25]
  - [-0.5, 0.5, 0.25]
  - [0.5, -0.5, -0.25]
  - [0.5, 0.5, -0.25]
  - [-0.5, -0.5, 0.25]

cable:
  young_modulus: 100.0e9    # Pa
  diameter: 0.004           # length_unit (4 mm)
  linear_density: 0.079     # kg/m
  max_tension: 13734.0      # N

platform:
  mass: 100.0               # kg

ground_altitude: 0.0        # length_unit

cross_section:
  altitude: 2.5             # length_unit
  rpy: [0.0, 0.0, 0.0]      # rad
  start: [7.5, 5.5]         # length_unit
