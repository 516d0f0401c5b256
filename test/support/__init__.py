"""Helpers of the tests (no test here): robots, figures, processes, bags, the
network, the package's imports, ROS fixtures, the bad-input table, the fuzzing
strategies and the reference border."""
