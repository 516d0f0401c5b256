# MARIONET-CRANE on 3 of its 6 winches: an under-constrained crane (docs/method.md, section 11).
#
# Design rationale: the smallest crane that holds a platform off the ground: winches
# A1, A3 and A5 of config/marionet_crane.yaml (a triangle around the cross-section's
# start) with the attachment points b1, b3, b5 of their cables, every other number
# MARIONET-CRANE's, but for the attachment points' height: 50 cm above G instead
# of 3-7 cm below it, the platform hanging below its cables as a crane's load does
# (with G above them, the level equilibrium tips over: stability is issue 27's
# condition).  Imposed: the position of G; roll, pitch and yaw are free,
# solved with the forces (kinematics.crane).
#
# Units: every length in this file (winch and attachment points, cable diameter,
# ground altitude, cross-section altitude and start pose) is in `length_unit`;
# the loader converts them to metres.  Other quantities are SI: Pa, kg/m, N, kg.
name: MARIONET-CRANE-3
length_unit: cm

# Winch points A_i, world frame (z up).
winches:
  - [-325.9, -47.5, 882.6]
  - [953.8, 379.7, 1153.3]
  - [-250.5, 1681.0, 864.9]

# Attachment points b_i, platform frame (origin at the centre of mass G).
attachments:
  - [-10.0, -93.0, 50.0]
  - [27.0, 50.0, 50.0]
  - [-27.0, 50.0, 50.0]

cable:
  young_modulus: 100.0e9    # Pa
  diameter: 0.4             # length_unit (4 mm)
  linear_density: 0.079     # kg/m
  max_tension: 13734.0      # N

platform:
  mass: 100.0               # kg

ground_altitude: 0.0        # length_unit

# The cross-section of the paper: altitude of G, platform orientation (roll, pitch,
# yaw in radians) and a start pose (x, y) with a known single IK solution.
cross_section:
  altitude: 200.0           # length_unit
  rpy: [0.0, 0.0, 0.0]      # rad
  start: [300.0, 800.0]     # length_unit
