"""Ellipsoid surface meshes (edem_cli/mesh) against closed forms: exact surface areas, curvature
formulas, the Euler characteristic, the draft's Table 1 patch counts, divergence-theorem
moments, and the cache contract (scale invariance, same bits, atomic disk files)."""

import math
import time

import numpy as np
import pytest
from scipy import integrate

from edem_cli import mesh
from edem_cli.mesh import distmesh

TABLE_1 = [956, 1564, 2204, 2812, 3516, 4092, 4732, 5340]  # draft Table 1, b = c = 1, a = 1..8


def on_surface_residual(points, semi):
    """|x^2/a^2 + y^2/b^2 + z^2/c^2 - 1| per point (about twice the relative distance)."""
    return np.abs(np.sum((points / semi) ** 2, axis=-1) - 1.0)


def flat_normals(m):
    c = m.vertices[m.triangles]
    return np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])


def triangle_quality(m):
    """q = 2 r_in / r_circ = (b + c - a)(c + a - b)(a + b - c) / (a b c); 1 if equilateral."""
    c = m.vertices[m.triangles]
    a, b, d = (np.linalg.norm(c[:, (k + 1) % 3] - c[:, (k + 2) % 3], axis=1) for k in range(3))
    return (b + d - a) * (d + a - b) * (a + b - d) / (a * b * d)


@pytest.fixture(scope="module")
def sphere():
    return mesh.shape_mesh([0.5e-3] * 3)


@pytest.fixture(scope="module")
def prolate8():
    """The largest Table 1 shape, timed from an empty memory cache."""
    mesh.clear_memory_cache()
    start = time.perf_counter()
    m = mesh.shape_mesh([8e-3, 1e-3, 1e-3])
    return m, time.perf_counter() - start


@pytest.fixture(scope="module")
def triaxial():
    return mesh.shape_mesh([1.0, 3.0, 2.0])


@pytest.fixture(params=["sphere", "prolate8", "triaxial"])
def any_mesh(request):
    m = request.getfixturevalue(request.param)
    return m[0] if isinstance(m, tuple) else m


# --- closed forms -------------------------------------------------------------------------


def test_surface_area_closed_forms():
    r = 0.7
    assert mesh.ellipsoid_surface_area([r, r, r]) == pytest.approx(4 * math.pi * r**2, rel=1e-14)
    a, b = 3.0, 1.2  # prolate x^2/a^2 + (y^2 + z^2)/b^2 = 1
    e = math.sqrt(1 - b**2 / a**2)
    prolate = 2 * math.pi * b**2 * (1 + a / (b * e) * math.asin(e))
    assert mesh.ellipsoid_surface_area([b, a, b]) == pytest.approx(prolate, rel=1e-13)
    a, c = 2.0, 0.3  # oblate (x^2 + y^2)/a^2 + z^2/c^2 = 1
    e = math.sqrt(1 - c**2 / a**2)
    oblate = 2 * math.pi * a**2 * (1 + (1 - e**2) / e * math.atanh(e))
    assert mesh.ellipsoid_surface_area([a, a, c]) == pytest.approx(oblate, rel=1e-13)
    assert mesh.ellipsoid_surface_area([5e-3, 5e-3, 7.5e-4]) == pytest.approx(
        oblate * 2.5e-3**2, rel=1e-13
    )


def test_surface_area_triaxial_by_quadrature():
    a, b, c = 3.0, 2.0, 1.0

    def density(t, f):  # |r_t x r_f| for (a sin t cos f, b sin t sin f, c cos t)
        st, ct = math.sin(t), math.cos(t)
        return st * math.sqrt(
            (b * c * st * math.cos(f)) ** 2 + (a * c * st * math.sin(f)) ** 2 + (a * b * ct) ** 2
        )

    area, _ = integrate.dblquad(density, 0, 2 * math.pi, 0, math.pi, epsabs=0, epsrel=1e-12)
    assert mesh.ellipsoid_surface_area([a, b, c]) == pytest.approx(area, rel=1e-10)


def test_projection_lands_on_the_surface():
    semi = np.array([3.0, 2.0, 0.5])
    rng = np.random.default_rng(7)
    points = rng.uniform(-6, 6, (500, 3))
    points = points[np.linalg.norm(points, axis=1) > 0.1]
    on = mesh.project_to_ellipsoid(points, semi)
    assert np.max(on_surface_residual(on, semi)) < 2e-14
    np.testing.assert_array_equal(mesh.project_to_ellipsoid(on, semi), on)  # already there
    # A point a small distance eps off the surface along the normal comes back to within eps^2.
    n = on / semi**2
    n /= np.linalg.norm(n, axis=1)[:, None]
    back = mesh.project_to_ellipsoid(on + 1e-4 * n, semi)
    assert np.max(np.linalg.norm(back - on, axis=1)) < 1e-6
    with pytest.raises(ValueError, match="centre"):
        mesh.project_to_ellipsoid([[0.0, 0.0, 0.0]], semi)


def test_mean_curvature_closed_forms():
    r = 2.5
    rng = np.random.default_rng(1)
    p = mesh.project_to_ellipsoid(rng.normal(size=(20, 3)), [r, r, r])
    np.testing.assert_allclose(mesh.ellipsoid_mean_curvature(p, [r, r, r]), 1 / r, rtol=1e-14)
    for a, b in [(3.0, 1.0), (0.5, 2.0)]:  # x^2/a^2 + (y^2 + z^2)/b^2 = 1
        pole, equator = [[a, 0, 0]], [[0, b, 0]]
        assert mesh.ellipsoid_mean_curvature(pole, [a, b, b])[0] == pytest.approx(
            a / b**2, rel=1e-14
        )  # both principal curvatures a/b^2
        assert mesh.ellipsoid_mean_curvature(equator, [a, b, b])[0] == pytest.approx(
            (1 / b + b / a**2) / 2, rel=1e-14
        )  # principal curvatures 1/b and b/a^2
    a, b, c = 3.0, 2.0, 1.0
    vertices = [[a, 0, 0], [0, b, 0], [0, 0, c]]
    np.testing.assert_allclose(
        mesh.ellipsoid_mean_curvature(vertices, [a, b, c]),
        [
            a * (1 / b**2 + 1 / c**2) / 2,
            b * (1 / a**2 + 1 / c**2) / 2,
            c * (1 / a**2 + 1 / b**2) / 2,
        ],
        rtol=1e-14,
    )


def test_mean_curvature_is_half_the_divergence_of_the_normal():
    """H = div(n)/2 with n = grad P/|grad P| extended off the surface; central differences."""
    semi = np.array([3.0, 2.0, 1.0])
    rng = np.random.default_rng(3)
    p = mesh.project_to_ellipsoid(rng.normal(size=(30, 3)), semi)

    def normal(x):
        g = x / semi**2
        return g / np.linalg.norm(g, axis=-1)[..., None]

    step = 1e-5
    div = sum(
        (normal(p + step * e)[:, k] - normal(p - step * e)[:, k]) / (2 * step)
        for k, e in enumerate(np.eye(3))
    )
    np.testing.assert_allclose(mesh.ellipsoid_mean_curvature(p, semi), div / 2, rtol=1e-7)


def test_patch_counts_reproduce_table_1():
    counts = [mesh.target_patch_count([a, 1, 1], 956) for a in range(1, 9)]
    assert counts == [956, 1594, 2230, 2868, 3506, 4142, 4780, 5418]  # the rule, exactly
    for count, paper in zip(counts, TABLE_1):
        assert abs(count / paper - 1) < 0.1  # the brief: within 10%
    for r in [1e-6, 5e-4, 1.0, 3e3]:
        assert mesh.target_patch_count([r, r, r], 956) == 956
    assert mesh.target_patch_count([1, 8, 1], 956) == mesh.target_patch_count(
        [8e-3, 1e-3, 1e-3], 956
    )
    assert all(
        mesh.target_patch_count([a, 1.3, 1], n) % 2 == 0 for a in (1, 2.2, 7) for n in (5, 99, 956)
    )
    assert mesh.target_patch_count([1, 1, 1], 1) == 4
    with pytest.raises(ValueError, match="patches_per_unit_sphere"):
        mesh.target_patch_count([1, 1, 1], 0)
    with pytest.raises(ValueError, match="semi_axes"):
        mesh.shape_mesh([1.0, -1.0, 1.0])


# --- the meshes -----------------------------------------------------------------------------


def test_mesh_is_a_closed_outward_manifold_on_the_surface(any_mesh):
    m = any_mesh
    n_tri, n_vert = len(m.triangles), len(m.vertices)
    assert n_tri == mesh.target_patch_count(m.semi_axes, 956) == 2 * n_vert - 4
    assert m.triangles.dtype == np.int64 and m.triangles.shape == (n_tri, 3)
    assert np.max(on_surface_residual(m.vertices, m.semi_axes)) < 1e-12
    half = np.concatenate((m.triangles[:, [0, 1]], m.triangles[:, [1, 2]], m.triangles[:, [2, 0]]))
    key = half[:, 0] * n_vert + half[:, 1]
    reverse = half[:, 1] * n_vert + half[:, 0]
    assert len(np.unique(key)) == len(key)  # no half-edge twice: oriented, manifold
    assert np.all(np.isin(reverse, key))  # every edge has exactly two triangles
    n_edges = len(key) // 2
    assert n_vert - n_edges + n_tri == 2  # Euler characteristic of a sphere
    assert len(np.unique(m.triangles)) == n_vert
    assert np.all(np.einsum("ij,ij->i", flat_normals(m), m.normal) > 0)  # counter-clockwise


def test_mesh_quality_sphere(sphere):
    q = triangle_quality(sphere)
    assert q.min() > 0.5 and q.mean() > 0.9
    area = np.linalg.norm(flat_normals(sphere), axis=1)
    assert area.max() / area.min() < 3


def test_mesh_quality_and_speed_prolate(prolate8):
    m, seconds = prolate8
    q = triangle_quality(m)
    assert q.min() > 0.5 and q.mean() > 0.9  # the hull alone gives min q ~ 0.002
    assert seconds < 5.0
    start = time.perf_counter()
    again = mesh.shape_mesh([8e-3, 1e-3, 1e-3])
    assert time.perf_counter() - start < 0.05  # a memory hit
    np.testing.assert_array_equal(again.vertices, m.vertices)


def test_patch_geometry_is_exact(any_mesh):
    m = any_mesh
    semi = m.semi_axes
    area = mesh.ellipsoid_surface_area(semi)
    assert m.area.sum() == pytest.approx(area, rel=1e-12)
    assert np.all(m.area > 0)
    assert np.max(on_surface_residual(m.centre, semi)) < 1e-12
    grad = m.centre / semi**2
    np.testing.assert_allclose(
        m.normal, grad / np.linalg.norm(grad, axis=1)[:, None], rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(np.linalg.norm(m.normal, axis=1), 1.0, rtol=1e-15)
    # Divergence theorem: closed surface sum n a = 0 and sum x_k n_k a = volume for each k.
    assert np.linalg.norm((m.normal * m.area[:, None]).sum(axis=0)) / area < 1e-2
    volume = 4 / 3 * math.pi * np.prod(semi)
    moments = np.sum(m.centre * m.normal * m.area[:, None], axis=0)
    np.testing.assert_allclose(moments, volume, rtol=1e-2)
    np.testing.assert_allclose(
        m.mean_curvature, mesh.ellipsoid_mean_curvature(m.centre, semi), rtol=1e-15
    )
    assert np.all(m.mean_curvature > 0)


def test_sphere_patches(sphere):
    np.testing.assert_allclose(sphere.mean_curvature, 1 / 0.5e-3, rtol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(sphere.centre, axis=1), 0.5e-3, rtol=1e-14)


def test_scale_invariance(sphere):
    unit = mesh.shape_mesh([1.0, 1.0, 1.0])
    np.testing.assert_array_equal(unit.triangles, sphere.triangles)
    np.testing.assert_allclose(sphere.vertices / 0.5e-3, unit.vertices, rtol=0, atol=1e-15)
    np.testing.assert_allclose(sphere.area / 0.5e-3**2, unit.area, rtol=1e-14)
    # Semi-axes equal to 12 digits share one mesh.
    nudged = mesh.shape_mesh([0.5e-3, 0.5e-3 * (1 + 1e-14), 0.5e-3])
    np.testing.assert_array_equal(nudged.triangles, sphere.triangles)
    assert np.max(on_surface_residual(nudged.vertices, nudged.semi_axes)) < 1e-12


def test_same_inputs_same_bits():
    semi, n = [2e-3, 1e-3, 1.5e-3], 150
    mesh.clear_memory_cache()
    first = mesh.shape_mesh(semi, n)
    mesh.clear_memory_cache()
    second = mesh.shape_mesh(semi, n)
    assert first is not second
    for name in first.__dataclass_fields__:
        assert getattr(first, name).tobytes() == getattr(second, name).tobytes(), name


def test_mesh_arrays_are_read_only(sphere):
    with pytest.raises(ValueError):
        sphere.vertices[0, 0] = 1.0
    with pytest.raises(ValueError):
        sphere.area[0] = 1.0


# --- the disk cache -------------------------------------------------------------------------


def _no_relax(*args):
    raise AssertionError("relaxation ran; the cache should have answered")


def test_disk_cache_round_trip(tmp_path, monkeypatch):
    folder = tmp_path / "meshes" / "nested"
    semi, n = [3e-3, 1e-3, 1e-3], 120
    mesh.clear_memory_cache()
    made = mesh.shape_mesh(semi, n, cache_dir=folder)
    files = list(folder.iterdir())
    assert [f.suffix for f in files] == [".npz"]  # one file, no temporary left behind
    with np.load(files[0]) as data:
        assert int(data["format_version"]) == mesh.FORMAT_VERSION
        np.testing.assert_array_equal(data["semi_axes"], [3.0, 1.0, 1.0])
        np.testing.assert_allclose(data["vertices"] * 1e-3, made.vertices, rtol=0, atol=1e-18)
    mesh.clear_memory_cache()
    monkeypatch.setattr(distmesh, "relax", _no_relax)
    read = mesh.shape_mesh(semi, n, cache_dir=folder)
    for name in made.__dataclass_fields__:
        assert getattr(made, name).tobytes() == getattr(read, name).tobytes(), name
    mesh.shape_mesh(semi, n, cache_dir=folder)  # and now from memory


@pytest.mark.parametrize("damage", ["garbage", "truncated", "old_version", "other_shape"])
def test_disk_cache_ignores_and_rewrites_bad_files(tmp_path, damage):
    semi, n = [3e-3, 1e-3, 1e-3], 120
    mesh.clear_memory_cache()
    made = mesh.shape_mesh(semi, n, cache_dir=tmp_path)
    (path,) = tmp_path.iterdir()
    good = path.read_bytes()
    if damage == "garbage":
        path.write_bytes(b"not a zip file")
    elif damage == "truncated":
        path.write_bytes(good[: len(good) // 2])
    else:
        with np.load(path) as data:
            fields = dict(data)
        if damage == "old_version":
            fields["format_version"] = np.array(mesh.FORMAT_VERSION + 1)
        else:
            fields["semi_axes"] = np.array([2.0, 1.0, 1.0])
        np.savez(path, **fields)
    mesh.clear_memory_cache()
    rebuilt = mesh.shape_mesh(semi, n, cache_dir=tmp_path)
    np.testing.assert_array_equal(rebuilt.vertices, made.vertices)
    assert path.read_bytes() == good  # rewritten, same bits
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


# --- near-field quadrature ------------------------------------------------------------------


def test_refined_patch_points(sphere, triaxial):
    for m in (sphere, triaxial):
        points, weights = mesh.refined_patch_points(m, 0)
        np.testing.assert_allclose(points[:, 0], m.centre, rtol=0, atol=1e-15 * m.semi_axes.max())
        np.testing.assert_allclose(weights[:, 0], m.area, rtol=1e-14)
        for levels in (1, 2):
            points, weights = mesh.refined_patch_points(m, levels)
            assert points.shape == (len(m.area), 4**levels, 3)
            assert weights.shape == (len(m.area), 4**levels) and np.all(weights > 0)
            np.testing.assert_allclose(weights.sum(axis=1), m.area, rtol=1e-13)
            assert np.max(on_surface_residual(points, m.semi_axes)) < 1e-12
            # Sub-points stay within their own patch: closer to its centre than its size.
            spread = np.linalg.norm(points - m.centre[:, None], axis=-1).max(axis=1)
            assert np.all(spread < np.sqrt(2 * m.area))
    # On the sphere, int x^2 dS = 4 pi R^4 / 3: refinement cuts the quadrature error.
    r = 0.5e-3
    exact = 4 * math.pi * r**4 / 3
    error = [
        abs(np.sum(w * p[..., 0] ** 2) / exact - 1)
        for p, w in (mesh.refined_patch_points(sphere, k) for k in (0, 2))
    ]
    assert error[1] < error[0] / 3 and error[1] < 1e-5
    for bad in (-1, 1.5):
        with pytest.raises(ValueError, match="levels"):
            mesh.refined_patch_points(sphere, bad)
