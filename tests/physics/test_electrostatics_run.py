"""The electrostatics stage through `edem run` (subprocess, as a user runs it): two charged
dielectric ellipsoids close enough for local refinement, in a field, kappa_m = 1.5,
update_every = 3, write_surface_charge = true.

- every frame carries nonzero electric forces, torques and electrostatic energy, and the net
  electric force is (q1 + q2) E (the mutual forces cancel);
- the surface/ datasets and frames/surface_charge have the documented shapes, the meshes lie
  on the particles' normalised surfaces, and each particle's surface charge integrates to its
  free charge;
- resume is bitwise: 14 steps straight equal 0 -> 4 (or 5), --resume -> 14, interrupted at
  steps that are not multiples of update_every, with and without local refinement;
- the solve cadence: the held forces change at steps 3, 6, 9, 12.
"""

from concurrent.futures import ThreadPoolExecutor

import h5py
import numpy as np
import pytest
from electrostatics_helpers import check_ok, ellipsoid_surface_area, run_edem

UPDATE_EVERY = 3
STEPS = 14
FIELD = [3.0e4, 1.0e5, -2.0e4]
CHARGE = [2.0e-11, -1.5e-11]
SEMI_AXES = [[1.0e-3, 0.5e-3, 0.5e-3], [0.8e-3, 0.6e-3, 0.4e-3]]

CASE = f"""
name = "electrostatic_pair"
[medium]
permittivity = 1.5
[field]
external = {FIELD}
[time]
dt = 1.5e-6
steps = {STEPS}
output_every = 1
checkpoint_every = 5
[electrostatics]
enabled = true
patches_per_unit_sphere = 200
update_every = {UPDATE_EVERY}
write_surface_charge = true
[[material]]
name = "glass"
density = 2500.0
youngs_modulus = 1e7
poisson_ratio = 0.25
permittivity = 4.0
[[particle]]
material = "glass"
semi_axes = {SEMI_AXES[0]}
position = [-1.15e-3, 0.0, 0.0]
euler = [0.3, 0.2, 0.0]
velocity = [0.2, 0.0, 0.0]
angular_velocity = [50.0, -30.0, 20.0]
charge = {CHARGE[0]}
[[particle]]
material = "glass"
semi_axes = {SEMI_AXES[1]}
position = [1.0e-3, 0.2e-3, 0.0]
euler = [1.0, 0.5, -0.4]
velocity = [-0.2, 0.05, 0.01]
charge = {CHARGE[1]}
"""


def datasets(path, group="/"):
    found = {}
    with h5py.File(path, "r") as file:
        file[group].visititems(
            lambda name, obj: (
                found.__setitem__(f"{group}/{name}".strip("/"), obj[()])
                if isinstance(obj, h5py.Dataset)
                else None
            )
        )
    return found


VARIANTS = {  # name: (extra arguments, the step the interrupted run stops at)
    "refined": ((), 4),
    "unrefined": (("--set", "electrostatics.local_refinement=false"), 5),
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """For each of VARIANTS, in root/<name>: `straight` (STEPS steps) and `resumed` (stopped at
    its step, then --resume to STEPS), two CLI calls at a time."""
    root = tmp_path_factory.mktemp("electrostatic_run")
    cache = root / "mesh-cache"
    works = {}
    for name in VARIANTS:
        works[name] = root / name
        works[name].mkdir()
        (works[name] / "case.toml").write_text(CASE, encoding="utf-8")
    with ThreadPoolExecutor(max_workers=2) as pool:
        first = [
            pool.submit(
                run_edem,
                works[name],
                "run",
                "case.toml",
                "--out",
                out,
                *extra,
                *(("--set", f"time.steps={stop}") if out == "resumed" else ()),
                cache=cache,
            )
            for name, (extra, stop) in VARIANTS.items()
            for out in ("straight", "resumed")
        ]
        for future in first:
            check_ok(future.result())
        for name, (_, stop) in VARIANTS.items():
            with h5py.File(works[name] / "resumed" / "checkpoint.h5", "r") as file:
                assert int(file.attrs["step"]) == stop
        second = [
            pool.submit(
                run_edem,
                works[name],
                "run",
                "case.toml",
                "--out",
                "resumed",
                "--resume",
                *extra,
                "--set",
                f"time.steps={STEPS}",
                cache=cache,
            )
            for name, (extra, _) in VARIANTS.items()
        ]
        for future in second:
            check_ok(future.result())
    return works


def test_frames_carry_electric_forces_torques_and_energy(runs):
    frames = datasets(runs["refined"] / "straight" / "trajectory.h5", "frames")
    np.testing.assert_array_equal(frames["frames/step"], np.arange(STEPS + 1))
    force, torque = frames["frames/force_electric"], frames["frames/torque_electric"]
    assert force.shape == torque.shape == (STEPS + 1, 2, 3)
    assert np.all(np.linalg.norm(force, axis=2) > 0)
    assert np.all(np.linalg.norm(torque, axis=2) > 0)
    energy = frames["frames/energy/electrostatic"]
    assert energy.shape == (STEPS + 1,) and np.all(energy != 0) and np.all(np.isfinite(energy))
    # internal forces cancel: the net electric force is the total charge times the field
    net = force.sum(axis=1) - sum(CHARGE) * np.array(FIELD)
    assert np.abs(net).max() < 1e-10 * np.abs(force).max()
    # opposite charges attract: particle 0 (at -x) is pulled towards +x
    assert np.all(force[:, 0, 0] > 0) and np.all(force[:, 1, 0] < 0)


def test_surface_datasets_have_the_documented_shapes(runs):
    path = runs["refined"] / "straight" / "trajectory.h5"
    surface = datasets(path, "surface")
    frames = datasets(path, "frames")
    np.testing.assert_array_equal(surface["surface/particle"], [0, 1])
    mesh = surface["surface/mesh"]
    scale = surface["surface/scale"]
    start = surface["surface/patch_start"]
    assert mesh.shape == (2,) and scale.shape == (2,) and start.shape == (3,)
    np.testing.assert_allclose(scale, np.min(SEMI_AXES, axis=1), rtol=1e-15)
    assert start[0] == 0
    charge = frames["frames/surface_charge"]
    assert charge.shape == (STEPS + 1, start[-1])
    assert np.all(np.isfinite(charge))
    for b in range(2):
        vertices = surface[f"surface/mesh_{mesh[b]}/vertices"]
        triangles = surface[f"surface/mesh_{mesh[b]}/triangles"]
        assert vertices.shape[1] == 3 and triangles.shape[1] == 3
        assert triangles.shape[0] == 2 * vertices.shape[0] - 4  # closed genus-0 mesh
        assert start[b + 1] - start[b] == triangles.shape[0]
        semi = np.array(SEMI_AXES[b]) / scale[b]
        np.testing.assert_allclose(((vertices / semi) ** 2).sum(axis=1), 1.0, atol=1e-9)
        # each particle's total (free + induced) charge integrates to its free charge:
        # flat triangle areas, scaled to the exact surface area, times sigma
        corners = vertices[triangles] * scale[b]
        flat = 0.5 * np.linalg.norm(
            np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
        )
        area = flat * ellipsoid_surface_area(SEMI_AXES[b]) / flat.sum()
        total = charge[:, start[b] : start[b + 1]] @ area
        np.testing.assert_allclose(total, CHARGE[b], rtol=1e-2)
        assert np.any(charge[:, start[b] : start[b + 1]].std(axis=1) > 0)  # it is polarised


def test_resumed_run_has_the_same_datasets(runs):
    for work in runs.values():
        for group in ("frames", "particles", "surface"):
            a = datasets(work / "straight" / "trajectory.h5", group)
            b = datasets(work / "resumed" / "trajectory.h5", group)
            assert sorted(a) == sorted(b), group
            assert all(a[name].shape == b[name].shape for name in a), group
        a = datasets(work / "straight" / "checkpoint.h5")
        assert "electrostatics/bound_density" in a, sorted(a)
        assert sorted(a) == sorted(datasets(work / "resumed" / "checkpoint.h5"))
    assert all(stop % UPDATE_EVERY != 0 for _, stop in VARIANTS.values())  # off cadence


@pytest.mark.parametrize("variant", ["unrefined", "refined"])
def test_resume_is_bitwise_identical(runs, variant):
    """STEPS steps straight == 0 -> stop, --resume -> STEPS: every dataset of the trajectory
    and of the final checkpoint (np.array_equal)."""
    straight, resumed = runs[variant] / "straight", runs[variant] / "resumed"
    differ = []
    for group in ("frames", "particles", "surface"):
        a = datasets(straight / "trajectory.h5", group)
        b = datasets(resumed / "trajectory.h5", group)
        for name in a:
            if not np.array_equal(a[name], b[name]):
                frame = (
                    next(
                        (
                            t
                            for t in range(len(a[name]))
                            if not np.array_equal(a[name][t], b[name][t])
                        ),
                        None,
                    )
                    if group == "frames"
                    else None
                )
                differ.append(f"{name} (first at frame {frame})")
    a, b = datasets(straight / "checkpoint.h5"), datasets(resumed / "checkpoint.h5")
    differ += [f"checkpoint {name}" for name in a if not np.array_equal(a[name], b[name])]
    assert not differ, differ


def test_forces_are_solved_every_update_every_steps(runs):
    """Frame n carries the forces at x_n. With update_every = 3 they must be solved at steps
    0, 3, 6, ... and held (bit for bit) in between."""
    force = datasets(runs["unrefined"] / "straight" / "trajectory.h5", "frames")[
        "frames/force_electric"
    ]
    changed = [n for n in range(1, STEPS + 1) if not np.array_equal(force[n], force[n - 1])]
    assert changed == list(range(UPDATE_EVERY, STEPS + 1, UPDATE_EVERY)), (
        f"electric forces change at steps {changed}"
    )


def test_the_xdmf_places_the_surface_meshes_at_every_frame(runs):
    """trajectory.xdmf's "surfaces" collection: the meshes of trajectory_surface.h5, at frame
    t each vertex at R(q)^T scale v + x_c (placed here with scipy's rotations), one cell per
    patch of frames/surface_charge."""
    import xml.etree.ElementTree as ElementTree

    from scipy.spatial.transform import Rotation

    folder = runs["refined"] / "straight"
    surface = datasets(folder / "trajectory.h5", "surface")
    frames = datasets(folder / "trajectory.h5", "frames")
    root = ElementTree.parse(folder / "trajectory.xdmf").getroot()
    collections = {grid.get("Name"): grid for grid in root.find("Domain")}
    grids = collections["surfaces"].findall("Grid")
    assert len(grids) == frames["frames/step"].shape[0]
    with h5py.File(folder / "trajectory_surface.h5", "r") as placed:
        vertices, triangles = placed["vertices"][()], placed["triangles"][()]
    assert triangles.shape[0] == frames["frames/surface_charge"].shape[1]
    assert all(int(g.find("Topology").get("NumberOfElements")) == len(triangles) for g in grids)
    for t in (0, len(grids) - 1):
        expected = []
        for b, particle in enumerate(surface["surface/particle"]):
            body = surface[f"surface/mesh_{surface['surface/mesh'][b]}/vertices"]
            rotation = Rotation.from_quat(frames["frames/quaternion"][t, particle])
            expected.append(rotation.apply(body * surface["surface/scale"][b])
                            + frames["frames/position"][t, particle])  # fmt: skip
        np.testing.assert_allclose(vertices[t], np.concatenate(expected), rtol=0, atol=1e-15)
