"""The stages of a step; their order is fixed in edem_cli.stepper."""

PARALLEL_FROM = 2048
"""Loops over fewer items than this run on one thread (thread start-up would dominate)."""
