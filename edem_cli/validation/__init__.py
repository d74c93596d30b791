"""The `edem validate` benchmark cases (draft Appendix A.1, A.2 and B, and the DEM impact tests
of Chung & Ooi 2011; docs/physics.md section 7).

One module per benchmark, each with build, reference, compare, plot and run(out, quick):

    a1   energy of a point charge and a neutral dielectric sphere (induced-charge solver)
    a2   torque on a neutral dielectric spheroid in a uniform field (induced-charge solver)
    b    head-on collision of two charged spheres at reduced contact stiffness (full stepper)
    dem  the eight particle-impact tests of Chung & Ooi (contact law, full stepper)

report.py runs them, writes report.json and prints the table. This file imports nothing heavy,
so that the command line can check benchmark names before loading numpy.
"""

NAMES = ("a1", "a2", "b", "dem")
"""Benchmark names in run order."""
