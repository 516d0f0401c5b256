"""Certificates in ball arithmetic: a true solution near a computed pose
(poses), and whole grid cells proven in or out (cells)."""
