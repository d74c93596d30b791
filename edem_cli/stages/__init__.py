"""The stages of a step; their order is fixed in edem_cli.stepper."""

PARALLEL_FROM = 512
"""Loops over fewer items than this run on one thread (thread start-up would dominate).
With the OpenMP layer a parallel region costs about 3 us here; at 512 spheres the pass takes
45 us on 2 threads against 58 us on one, and 648 pairs 42 us against 49 us."""
