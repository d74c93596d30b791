"""Induced-charge electrostatics by boundary elements (docs/physics.md sections 5-6).

    layout.py          which bodies carry patches; the patch set of one solve (refinement)
    solve.py           the boundary-element operator, its preconditioner, GMRES
    near_smoother.py   the preconditioner's second step: close pairs across bodies, sparse
    induced_charge.py  InducedCharge: one solve per call, warm-started (the stage's solver)
    forces.py          forces, torques and energy from a solved surface charge
    near.py            near corrections; own_pairs.py: a body's own, kept between solves
    backends.py        Coulomb sums: direct and fmm; proxy.py: near direct, far equivalent
    octree.py          all bodies' sums at once by fmm.py's octree fast multipole method
    registry.py        the backends by name (the electrostatics.backend key)

This file imports nothing, so that the case models can validate a backend name without
loading the numerical modules.
"""
