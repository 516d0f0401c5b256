"""Reachability along a controller's requests: one pose (pose_check), a path
with its margins and first violation, and the stream's follower (path)."""
