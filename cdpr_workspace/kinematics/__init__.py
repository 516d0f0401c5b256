"""Solving the 18 equations: the inverse kinematics (ik over ik_kernel), the
forward kinematics (fk over fk_kernel), the continuation of a solution along a
segment with its folds and events (continuation over continuation_kernel), and
the seeds a check continues from (seeds)."""
