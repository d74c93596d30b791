"""Physical constants (SI), each defined once."""

VACUUM_PERMITTIVITY = 8.8541878128e-12
"""eps0, F/m (CODATA 2018)."""
