# MARIONET-CRANE: suspended 6-cable rescue crane (Merlet, CK 2017, SPEC section 8).
#
# Units: every length in this file (winch and attachment points, cable diameter,
# ground altitude, cross-section altitude and start pose) is in `length_unit`;
# the loader converts them to metres.  Other quantities are SI: Pa, kg/m, N, kg.
name: MARIONET-CRANE
length_unit: cm

# Winch points A_i, world frame (z up).
winches:
  - [-325.9, -47.5, 882.6]
  - [942.1, -348.2, 1155.5]
  - [953.8, 379.7, 1153.3]
  - [557.0, 2041.4, 870.4]
  - [-250.5, 1681.0, 864.9]
  - [-334.2, 942.1, 878.8]

# Attachment points b_i, platform frame (origin at the centre of mass G).
attachments:
  - [-10.0, -93.0, -3.0]
  - [10.0, -93.0, -3.0]
  - [27.0, 50.0, -7.0]
  - [27.0, 50.0, -7.0]
  - [-27.0, 50.0, -7.0]
  - [-27.0, 50.0, -7.0]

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
