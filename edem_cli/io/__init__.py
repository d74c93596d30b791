"""Trajectory and checkpoint files."""
