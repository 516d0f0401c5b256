"""The robot and the physics every computation shares: the robot file
(config_file, robot), poses (pose), the elastic catenary's formulas (cable), and
the outside conditions with the one table of their codes (conditions)."""
