"""`edem run` with electrostatics on cases where nothing is meshed: point charges only (and
write_surface_charge asked for) run to the end, with Coulomb forces and no surface datasets."""

import h5py
import numpy as np
from cli_helpers import assert_ok, case_text, material, particle, run_edem, table, write


def test_point_charges_only_with_surface_charge_requested(tmp_path):
    sphere = [2e-4, 2e-4, 2e-4]
    text = case_text(
        name="points",
        dt=1e-6,
        steps=3,
        output_every=1,
        materials=[material(permittivity=1.0)],
        particles=[
            particle(semi_axes=sphere, position=[0.0, 0.0, 0.0], charge=1e-12),
            particle(semi_axes=sphere, position=[1e-3, 0.0, 0.0], charge=-1e-12),
        ],
        extra=table("electrostatics", enabled=True, write_surface_charge=True),
    )
    write(tmp_path / "case.toml", text)
    assert_ok(run_edem(tmp_path, "run", "case.toml"))
    with h5py.File(tmp_path / "runs" / "points" / "trajectory.h5") as f:
        assert "surface" not in f and "surface_charge" not in f["frames"]
        force = f["frames/force_electric"][0]
    coulomb = 1e-24 / (4 * np.pi * 8.8541878128e-12 * 1e-6)
    np.testing.assert_allclose(force[0], [coulomb, 0.0, 0.0], rtol=1e-12)  # attracted
    np.testing.assert_allclose(force[1], -force[0], rtol=1e-12)
