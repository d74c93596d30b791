"""trajectory.xdmf, the ParaView description of a run (io/xdmf.py), and `edem export`.

The XDMF is checked against the HDF5 file it points into (every reference resolves, frame t
reads frame t) and the shape tensor against its definition (eigenvalues the semi-axes,
eigenvectors the body axes, from scipy's rotations); then a real ParaView, where installed
(Debian's paraview and python3-paraview, under xvfb-run), opens the file, steps through its
frames and draws the glyphs: their bounds and the picture show each ellipsoid along its long
axis.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import h5py
import numpy as np
import pytest
from cli_helpers import assert_bad_input, assert_ok, case_text, particle, run_edem, write
from scipy import ndimage
from scipy.spatial.transform import Rotation

A, B, C = 3e-3, 1e-3, 0.5e-3
"""Semi-axes of the two glyph-test ellipsoids, m."""
GLYPH_CASE = case_text(
    name="glyphs",
    dt=1e-6,
    steps=4,
    output_every=2,
    particles=[
        particle(semi_axes=[A, B, C], position=[0.0, 0.0, 0.0]),
        # Turned by 90 degrees about z: its long axis along y.
        particle(semi_axes=[A, B, C], position=[0.0, 0.01, 0.0], euler=[np.pi / 2, 0.0, 0.0]),
    ],
)
PARAVIEW_SCRIPT = Path(__file__).parent / "viewers" / "paraview_glyphs.py"
CRASHED = (-6, -11, 134, 139)
"""Exit codes of a process that SIGABRT or SIGSEGV killed (directly, or through a shell)."""
DISPLAY_RETRIES = 3
"""ParaView runs again this many times after a crash at its display probe (twice in a row
was seen with a pour and the suite beside it on 2 cores)."""


@pytest.fixture(scope="module")
def glyph_run(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("glyphs")
    write(root / "case.toml", GLYPH_CASE)
    assert_ok(run_edem(root, "run", "case.toml", "--out", "run"))
    return root / "run"


def _references(xdmf: Path) -> list[tuple[ElementTree.Element, ElementTree.Element | None]]:
    """(HDF DataItem, enclosing HyperSlab DataItem or None) for every HDF reference."""
    root = ElementTree.parse(xdmf).getroot()
    found = []
    for item in root.iter("DataItem"):
        if item.get("ItemType") == "HyperSlab":
            slab, whole = list(item)
            found.append((whole, slab))
        elif item.get("Format") == "HDF" and item not in [w for w, _ in found]:
            found.append((item, None))
    return found


def test_every_run_writes_an_xdmf_whose_references_read_the_right_frames(glyph_run):
    xdmf = glyph_run / "trajectory.xdmf"
    root = ElementTree.parse(xdmf).getroot()
    collection = root.find("Domain/Grid")
    assert collection.get("CollectionType") == "Temporal"
    grids = collection.findall("Grid")
    with h5py.File(glyph_run / "trajectory.h5", "r") as file:
        times = file["frames/time"][()]
        assert len(grids) == len(times) == 3
        for t, grid in enumerate(grids):
            assert float(grid.find("Time").get("Value")) == times[t]
            assert int(grid.find("Topology").get("NumberOfElements")) == 2
            names = {a.get("Name") for a in grid.findall("Attribute")}
            assert {"velocity", "angular_velocity", "shape", "charge", "semi_axes"} <= names
        references = _references(xdmf)
        assert len(references) == 3 * 14  # geometry, 6 vectors, quaternion, shape, 5 static
        for whole, slab in references:
            file_name, _, path = whole.text.partition(":")
            assert (glyph_run / file_name).resolve() == (glyph_run / "trajectory.h5").resolve()
            dataset = file[path]
            assert whole.get("Dimensions") == " ".join(map(str, dataset.shape))
            if slab is not None:
                numbers = [int(n) for n in slab.text.split()]
                rank = len(dataset.shape)
                start, count = numbers[:rank], numbers[2 * rank :]
                assert count == [1, *dataset.shape[1:]] and start[1:] == [0] * (rank - 1)
                assert start[0] < dataset.shape[0]
        # The geometry of frame t is frames/position[t].
        starts = [int(g.find("Geometry/DataItem/DataItem").text.split()[0]) for g in grids]
        assert starts == [0, 1, 2]


def test_shape_tensors_have_the_semi_axes_along_the_body_axes(glyph_run):
    with h5py.File(glyph_run / "trajectory.h5", "r") as file:
        shape = file["frames/shape"][-1]
        quaternion = file["frames/quaternion"][-1]
        semi_axes = file["particles/semi_axes"][()]
    for n in range(2):
        values, vectors = np.linalg.eigh(shape[n])
        np.testing.assert_allclose(values, np.sort(semi_axes[n]), rtol=1e-12)
        body_x = Rotation.from_quat(quaternion[n]).apply([1.0, 0.0, 0.0])  # scalar last
        long_axis = vectors[:, np.argmax(values)]
        assert abs(abs(long_axis @ body_x) - 1.0) < 1e-12
    # The second particle's long axis is along y (turned about z), the first's along x.
    assert np.argmax(np.diag(shape[0])) == 0 and np.argmax(np.diag(shape[1])) == 1


def test_export_describes_an_older_trajectory_without_shapes(glyph_run, tmp_path):
    folder = tmp_path / "old"
    shutil.copytree(glyph_run, folder)
    (folder / "trajectory.xdmf").unlink()
    with h5py.File(folder / "trajectory.h5", "r+") as file:
        expected = file["frames/shape"][()]
        del file["frames/shape"]
    result = run_edem(tmp_path, "export", "old", "--format", "xdmf")
    assert_ok(result)
    assert "trajectory.xdmf" in result.stdout
    with h5py.File(folder / "trajectory_shape.h5", "r") as file:
        np.testing.assert_allclose(file["shape"][()], expected, rtol=1e-14, atol=1e-20)
    shapes = [w.text for w, _ in _references(folder / "trajectory.xdmf") if "shape" in w.text]
    assert shapes and all(text == "trajectory_shape.h5:/shape" for text in shapes)


def test_export_refuses_an_unknown_format_and_a_missing_run(glyph_run, tmp_path):
    assert_bad_input(run_edem(tmp_path, "export", str(glyph_run), "--format", "vtk"),
                     "--format", "xdmf")  # fmt: skip
    assert_bad_input(run_edem(tmp_path, "export", "no/such/run"), "no/such/run")


@pytest.mark.skipif(
    shutil.which("pvbatch") is None or shutil.which("xvfb-run") is None,
    reason="ParaView is not installed (Debian: apt install paraview python3-paraview xvfb)",
)
def test_paraview_opens_the_run_and_draws_each_ellipsoid_along_its_long_axis(glyph_run, tmp_path):
    picture, report = tmp_path / "glyphs.png", tmp_path / "glyphs.json"
    command = ["xvfb-run", "-a", "-f", tmp_path / "Xauthority", "pvbatch", PARAVIEW_SCRIPT,
               glyph_run / "trajectory.xdmf", picture, report]  # fmt: skip
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    for _ in range(DISPLAY_RETRIES):
        if result.returncode not in CRASHED:
            break
        # ParaView 5.11 now and then crashes probing the virtual display's OpenGL on a busy
        # machine, before it reads anything: that is the display, not the file. Again.
        result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True,
                                timeout=300)  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    seen = json.loads(report.read_text())
    with h5py.File(glyph_run / "trajectory.h5", "r") as file:
        np.testing.assert_allclose(seen["times"], file["frames/time"][()], rtol=1e-15)
    assert seen["points"] == [2, 2, 2]
    assert {"shape", "velocity", "charge"} <= set(seen["arrays"])
    # Glyphs: one along x at the origin, one along y at y = 0.01 m (tessellation: 0.2%).
    expected = [-A, A, -B, 0.01 + A, -C, C]
    np.testing.assert_allclose(seen["bounds"], expected, rtol=0, atol=2e-3 * A)
    # The picture, looking down z: two bright blobs, the lower wider than tall, the upper
    # taller than wide, in the ratio A : B.
    image = plt_image(picture)
    labels, count = ndimage.label(image.max(axis=2) > 0.3)
    assert count == 2
    boxes = sorted(ndimage.find_objects(labels), key=lambda box: -box[0].start)
    (low_rows, low_cols), (high_rows, high_cols) = boxes
    width = low_cols.stop - low_cols.start
    height = low_rows.stop - low_rows.start
    assert width / height == pytest.approx(A / B, rel=0.1)
    width = high_cols.stop - high_cols.start
    height = high_rows.stop - high_rows.start
    assert height / width == pytest.approx(A / B, rel=0.1)


def plt_image(path: Path) -> np.ndarray:
    """A PNG as an (H, W, channels) array of floats in [0, 1]."""
    import matplotlib.image

    return matplotlib.image.imread(path)


def test_ovito_reads_the_lammps_dump_as_oriented_ellipsoids(glyph_run, tmp_path):
    """OVITO's own reader (the ovito module from PyPI, the `viewers` extra) must find every
    frame, the semi-axes as Aspherical Shape and the body axes where the quaternions put
    them."""
    io = pytest.importorskip("ovito.io", reason="the ovito module is not installed "
                             "(pip install '.[viewers]')")  # fmt: skip
    result = run_edem(tmp_path, "export", str(glyph_run), "--format", "lammps-dump",
                      "--out", "glyphs.dump")  # fmt: skip
    assert_ok(result)
    pipeline = io.import_file(str(tmp_path / "glyphs.dump"))
    assert pipeline.source.num_frames == 3
    data = pipeline.compute(2)
    particles = data.particles
    np.testing.assert_allclose(particles.positions, [[0, 0, 0], [0, 0.01, 0]], atol=1e-9)
    np.testing.assert_allclose(particles["Aspherical Shape"], [[A, B, C]] * 2, rtol=1e-6)
    orientation = np.asarray(particles["Orientation"])  # x, y, z, w
    long_axes = Rotation.from_quat(orientation).apply([1.0, 0.0, 0.0])
    np.testing.assert_allclose(np.abs(long_axes), [[1, 0, 0], [0, 1, 0]], atol=1e-6)
    with h5py.File(glyph_run / "trajectory.h5", "r") as file:
        np.testing.assert_allclose(particles["Charge"], file["particles/charge"][()])
