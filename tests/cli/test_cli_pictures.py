"""`edem plot` and `edem render`: pictures without a viewer.

The thermo lines that `edem plot` reads back are checked against the trajectory (kinetic
energy) and the contact records (touching pairs); the plots must hold drawn curves; a render
of one ellipsoid must have the ellipsoid's proportions from each side, and colours must
follow the chosen attribute."""

from __future__ import annotations

import matplotlib.image
import numpy as np
import pytest
from cli_helpers import (
    assert_bad_input,
    assert_ok,
    case_text,
    colliding_case,
    particle,
    run_edem,
    table,
    write,
)
from scipy import ndimage

from edem_cli.thermo_log import parse

A, B, C = 3e-3, 1e-3, 0.5e-3


@pytest.fixture(scope="module")
def collision(tmp_path_factory):
    root = tmp_path_factory.mktemp("pictures")
    case = colliding_case(output_every=10) + table("output", contacts=True)
    write(root / "case.toml", case)
    assert_ok(run_edem(root, "run", "case.toml", "--out", "run"))
    return root / "run"


def _png(path) -> np.ndarray:
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", path
    return matplotlib.image.imread(path)[:, :, :3]


def _drawn(image: np.ndarray) -> np.ndarray:
    """Pixels that are neither white nor grey: curves, glyphs, colour bars."""
    spread = image.max(axis=2) - image.min(axis=2)
    return spread > 0.15


def test_the_thermo_lines_match_the_trajectory_and_the_contact_records(collision):
    import h5py

    log = parse((collision / "log.txt").read_text())
    with h5py.File(collision / "trajectory.h5", "r") as file:
        steps = file["frames/step"][()]
        kinetic = sum(
            file[f"frames/energy/kinetic_{k}"][()] for k in ("translational", "rotational")
        )
        group = file["frames/contacts"]
        pairs = [
            int(np.count_nonzero(group["particles"][s : s + c, 1] >= 0))
            for s, c in zip(group["start"][()], group["count"][()])
        ]
    np.testing.assert_array_equal(log["step"], steps)
    np.testing.assert_allclose(log["kinetic"], kinetic, rtol=1e-5)
    np.testing.assert_array_equal(log["contacts"], pairs)
    assert max(pairs) == 1 and (log["overlap"] > 0).sum() == sum(pairs)


def test_plot_writes_energy_and_contact_pictures_with_curves(collision, tmp_path):
    result = run_edem(tmp_path, "plot", str(collision), "--out", "plots")
    assert_ok(result)
    for name in ("energies.png", "contacts.png"):
        image = _png(tmp_path / "plots" / name)
        assert _drawn(image).sum() > 500, name  # coloured curves, not an empty frame
    assert not (tmp_path / "plots" / "electrostatics.png").exists()  # no solves
    assert_ok(run_edem(tmp_path, "plot", str(collision)))  # into the run folder
    assert (collision / "energies.png").is_file()
    # The run folder with its pictures is still one edem may --overwrite.
    assert_ok(run_edem(collision.parent, "run", "case.toml", "--out", "run", "--overwrite"))
    assert not (collision / "energies.png").exists()


def test_plot_shows_the_solves_of_an_electrostatics_run(tmp_path):
    case = case_text(
        name="charged",
        dt=1e-6,
        steps=4,
        output_every=2,
        particles=[
            particle(semi_axes=[1e-3] * 3, position=[0.0, 0.0, 0.0], charge=1e-12),
            particle(semi_axes=[1e-3] * 3, position=[2.5e-3, 0.0, 0.0], charge=-1e-12),
        ],
        extra=table(
            "electrostatics",
            enabled=True,
            patches_per_unit_sphere=80,
            update_every=1,
            local_refinement=False,
        ),
    )
    write(tmp_path / "case.toml", case)
    assert_ok(run_edem(tmp_path, "run", "case.toml", "--out", "run"))
    log = parse((tmp_path / "run" / "log.txt").read_text())
    # Step 0 solves once from nothing; each later frame counts the solves of its 2 steps
    # (from a warm start that may need no GMRES iteration).
    assert log["solves"].tolist() == [1.0, 2.0, 2.0] and log["iterations"][0] > 0
    assert_ok(run_edem(tmp_path, "plot", "run"))
    assert _drawn(_png(tmp_path / "run" / "electrostatics.png")).sum() > 500


def _extent(image: np.ndarray) -> tuple[int, int]:
    """Width and height in pixels of the largest blob that is not white (the particle, its
    shaded rim included)."""
    labels, count = ndimage.label(image.min(axis=2) < 0.9)
    sizes = ndimage.sum(np.ones_like(labels), labels, range(1, count + 1))
    rows, columns = ndimage.find_objects(labels)[int(np.argmax(sizes))]
    return columns.stop - columns.start, rows.stop - rows.start


@pytest.mark.parametrize("view, ratio", [("front", A / C), ("top", A / B), ("iso", None)])
def test_a_render_of_one_ellipsoid_along_x_has_its_proportions(tmp_path, view, ratio):
    write(tmp_path / "case.toml", case_text(name="one", steps=0,
          particles=[particle(semi_axes=[A, B, C], velocity=[0.1, 0.0, 0.0])]))  # fmt: skip
    assert_ok(run_edem(tmp_path, "run", "case.toml", "--out", "run"))
    result = run_edem(tmp_path, "render", "run", "--view", view)
    assert_ok(result)
    width, height = _extent(_png(tmp_path / "run" / "render_0.png"))
    if ratio is None:
        assert width > height  # seen from the side and above, still longest across
    else:
        assert width / height == pytest.approx(ratio, rel=0.06)


@pytest.mark.slow
def test_render_colours_follow_the_attribute_and_bad_options_are_refused(tmp_path):
    write(tmp_path / "case.toml", case_text(name="two", steps=0, particles=[
        particle(semi_axes=[B] * 3, position=[0.0, 0.0, 0.0], velocity=[0.0, 0.0, 0.0]),
        particle(semi_axes=[B] * 3, position=[4 * B, 0.0, 0.0], velocity=[1.0, 0.0, 0.0]),
    ]))  # fmt: skip
    assert_ok(run_edem(tmp_path, "run", "case.toml", "--out", "run"))
    assert_ok(run_edem(tmp_path, "render", "run", "--view", "front", "--out", "speed.png"))
    image = _png(tmp_path / "speed.png")
    labels, count = ndimage.label(_drawn(image))
    boxes = ndimage.find_objects(labels)
    spheres = sorted(range(count), key=lambda k: boxes[k][1].start)[:2]  # left to right
    # The brightest pixel of each sphere: viridis runs from purple (slow) to yellow (fast).
    tops = []
    for k in spheres:
        pixels = image[labels == k + 1]
        tops.append(pixels[pixels.sum(axis=1).argmax()])
    assert tops[0][2] > tops[0][1] and tops[1][1] > tops[1][2]  # blue-ish, then yellow-green
    assert_ok(run_edem(tmp_path, "render", "run", "--view", "front", "--pixels", "400",
                       "--out", "small.png"))  # fmt: skip
    assert _png(tmp_path / "small.png").shape[1] == image.shape[1] // 2  # 400 of 800 across
    assert_bad_input(run_edem(tmp_path, "render", "run", "--view", "under"), "--view", "iso")
    assert_bad_input(run_edem(tmp_path, "render", "run", "--color-by", "x"), "speed")
    assert_bad_input(run_edem(tmp_path, "render", "run", "--frame", "5"), "--frame 5", "1 complete")
