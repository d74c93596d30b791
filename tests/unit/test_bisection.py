"""LEPP refinement of ellipsoid meshes (kernels/bisection.py) against independent checks: a closed
outward 2-manifold on the surface (directed edges, Euler characteristic), the size criterion
re-evaluated in numpy, the exact surface area (Carlson's R_G), the Rosenberg-Stenger angle bound,
the projected midpoint of a single bisection, untouched far triangles, bit-for-bit determinism,
the cap, and the distance estimate against exact sphere distances and sampled ellipsoids."""

import numpy as np
import pytest

from edem_cli.kernels.bisection import influence_distance, refine
from edem_cli.mesh import shape_mesh
from edem_cli.mesh.geometry import (
    ellipsoid_surface_area,
    flat_areas,
    project_to_ellipsoid,
    subdivide,
)

NO_CAP = 10**7
SPHERE = np.array([1.0, 1.0, 1.0])
PROLATE = np.array([3.0, 1.0, 1.0])
NEAR_POINT = np.array([[1.02, 0.0, 0.0, 0.0]])  # 0.02 outside the unit sphere, on the x axis


@pytest.fixture(scope="module")
def sphere():
    m = shape_mesh(SPHERE, 956)
    return np.array(m.vertices), np.array(m.triangles)


@pytest.fixture(scope="module")
def prolate():
    m = shape_mesh(PROLATE, 956)
    return np.array(m.vertices), np.array(m.triangles)


def rotation(seed):
    """A rotation matrix (3, 3) from the QR factors of a seeded Gaussian matrix."""
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def neighbour_quadric(semi, rot):
    """Q = R diag(1/s^2) R^T of an ellipsoid with semi-axes semi along the columns of rot."""
    return rot @ np.diag(1.0 / np.asarray(semi) ** 2) @ rot.T


def numpy_size(x, quadric, centre, points, h0, slope, h_max):
    """h(x) = min(h_max, h0 + slope d(x), slope d_points(x)) at x (n, 3), d written out
    again in numpy."""
    d = np.full(len(x), np.inf)
    for q, t in zip(quadric, centre):
        y = x - t
        qy = y @ q  # Q symmetric
        value = np.einsum("ij,ij->i", y, qy) - 1.0
        d = np.minimum(d, np.maximum(0.0, value / (2.0 * np.linalg.norm(qy, axis=1))))
    d_points = np.full(len(x), np.inf)
    for p in points:
        d_points = np.minimum(d_points, np.maximum(0.0, np.linalg.norm(x - p[:3], axis=1) - p[3]))
    d = np.minimum(d, d_points)
    return np.minimum(np.minimum(h_max, h0 + slope * d), slope * d_points)


def edge_lengths(v, t):
    """Lengths (T, 3) of the edges corner k -> corner k + 1."""
    c = v[t]
    return np.linalg.norm(c[:, [1, 2, 0]] - c, axis=2)


def min_angles(v, t):
    """Smallest interior angle (T,) in degrees of each flat triangle."""
    c = v[t]
    out = []
    for k in range(3):
        u, w = c[:, (k + 1) % 3] - c[:, k], c[:, (k + 2) % 3] - c[:, k]
        cos = np.einsum("ij,ij->i", u, w) / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1)
        out.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return np.min(out, axis=0)


def centroids(v, t, semi):
    return project_to_ellipsoid(v[t].mean(axis=1), semi)


def assert_closed_outward_on_surface(v, t, semi):
    """Every directed edge once and its reverse once, V - E + T = 2, every vertex used, every
    flat normal outward at the centroid, every vertex on the surface to 1e-12."""
    n_v, n_t = len(v), len(t)
    directed = np.concatenate((t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]))
    key = directed[:, 0] * n_v + directed[:, 1]
    reverse = directed[:, 1] * n_v + directed[:, 0]
    assert len(np.unique(key)) == 3 * n_t, "a directed edge appears twice"
    assert np.all(np.isin(reverse, key)), "an edge has no reverse: not closed"
    assert np.all(directed[:, 0] != directed[:, 1])
    n_edges = 3 * n_t // 2
    assert n_v - n_edges + n_t == 2
    assert np.array_equal(np.unique(t), np.arange(n_v))
    c = v[t]
    normal = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    gradient = c.mean(axis=1) / semi**2
    assert np.all(np.einsum("ij,ij->i", normal, gradient) > 0.0)
    assert np.abs(np.sum((v / semi) ** 2, axis=1) - 1.0).max() < 1e-12


def assert_refinement_of(out, v0, t0):
    """The coarse vertices keep their rows; parents are sorted and cover every coarse
    triangle; an unsplit coarse triangle keeps its row of vertex indices."""
    v, t, parent, _ = out
    assert v.dtype == np.float64 and t.dtype == np.int64 and parent.dtype == np.int64
    assert np.array_equal(v[: len(v0)], v0)
    assert np.all(np.diff(parent) >= 0)
    counts = np.bincount(parent, minlength=len(t0))
    assert len(counts) == len(t0) and counts.min() >= 1
    single = np.flatnonzero(counts == 1)
    rows = np.searchsorted(parent, single)
    assert np.array_equal(t[rows], t0[single])


# --- the distance estimate ------------------------------------------------------------------


def test_sphere_distance_estimate_is_the_documented_fraction_of_the_exact_distance():
    rng = np.random.default_rng(1)
    r, t = 0.7, np.array([0.3, -0.2, 0.5])
    quadric = np.eye(3)[None] / r**2
    for _ in range(50):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        rho = r + rng.uniform(1e-3, 5.0)
        x = t + rho * direction
        d = influence_distance(x, quadric, t[None], np.zeros((0, 4)))
        delta = rho - r
        assert d == pytest.approx(delta * (rho + r) / (2.0 * rho), rel=1e-12)
        assert d <= delta
        points = np.array([[*t, r]])
        e = influence_distance(x, np.zeros((0, 3, 3)), np.zeros((0, 3)), points)
        assert e == pytest.approx(delta, rel=1e-12)
    assert influence_distance(t, quadric, t[None], np.zeros((0, 4))) == 0.0


def test_ellipsoid_distance_estimate_is_a_lower_bound_and_first_order_exact():
    semi, rot, t = np.array([0.9, 0.4, 0.25]), rotation(3), np.array([2.0, 0.5, -0.3])
    quadric = neighbour_quadric(semi, rot)[None]
    # dense sample of the surface: its nearest sample is at least the true distance
    u, w = np.meshgrid(np.linspace(0, np.pi, 400), np.linspace(0, 2 * np.pi, 800))
    body = np.stack((np.sin(u) * np.cos(w), np.sin(u) * np.sin(w), np.cos(u)), -1).reshape(-1, 3)
    surface = (body * semi) @ rot.T + t
    rng = np.random.default_rng(5)
    for _ in range(30):
        x = t + rng.normal(size=3) * 1.5
        sampled = np.linalg.norm(surface - x, axis=1).min()
        d = influence_distance(x, quadric, t[None], np.zeros((0, 4)))
        if np.sum(((x - t) @ rot / semi) ** 2) <= 1.0:
            assert d == 0.0
        else:
            assert 0.0 < d <= sampled
    # a small step eps along the outward normal: d = eps (1 + O(eps))
    for k in range(20):
        y = project_to_ellipsoid(rng.normal(size=(1, 3)), semi)[0]
        normal = rot @ (y / semi**2)
        normal /= np.linalg.norm(normal)
        for eps in (1e-3, 1e-5):
            x = t + rot @ y + eps * normal
            d = influence_distance(x, quadric, t[None], np.zeros((0, 4)))
            assert d == pytest.approx(eps, rel=30 * eps), k


# --- refinement -----------------------------------------------------------------------------


def test_no_influence_returns_the_mesh_unchanged(sphere):
    v0, t0 = sphere
    v, t, parent, capped = refine(v0, t0, SPHERE, None, None, None, 0.01, 0.1, 0.01, NO_CAP)
    assert np.array_equal(v, v0) and np.array_equal(t, t0)
    assert np.array_equal(parent, np.arange(len(t0))) and not capped


def test_open_or_misoriented_mesh_is_refused(sphere):
    v0, t0 = sphere
    with pytest.raises(ValueError, match="not closed"):
        refine(v0, t0[1:], SPHERE, None, None, NEAR_POINT, 0.01, 0.1, 0.5, NO_CAP)
    flipped = t0.copy()
    flipped[0] = flipped[0, ::-1]
    with pytest.raises(ValueError, match="twice"):
        refine(v0, flipped, SPHERE, None, None, NEAR_POINT, 0.01, 0.1, 0.5, NO_CAP)


def test_single_bisection_places_the_projected_midpoint_of_the_longest_edge(sphere):
    v0, t0 = sphere
    lengths = edge_lengths(v0, t0)
    distinct = np.unique(lengths)
    h0 = 0.5 * (distinct[-1] + distinct[-2])  # only the longest edge exceeds it
    # the unit sphere itself as the influence: d = 0 on it, so h = h0 everywhere
    v, t, parent, capped = refine(
        v0, t0, SPHERE, np.eye(3)[None], np.zeros((1, 3)), None, h0, 0.0, 1.0, NO_CAP
    )
    assert not capped and len(v) == len(v0) + 1 and len(t) == len(t0) + 2
    hit, k = np.nonzero(lengths == distinct[-1])
    assert len(hit) == 2
    a, b = t0[hit[0], k[0]], t0[hit[0], (k[0] + 1) % 3]
    expected = project_to_ellipsoid(0.5 * (v0[a] + v0[b])[None], SPHERE)[0]
    np.testing.assert_allclose(v[-1], expected, rtol=0, atol=2e-16)
    split = np.flatnonzero(np.bincount(parent) == 2)
    assert np.array_equal(split, np.sort(hit))
    m = len(v0)
    for p in split:
        children = t[parent == p]
        opposite = (set(t0[p]) - {a, b}).pop()
        assert {frozenset(c) for c in children.tolist()} == {
            frozenset((a, m, opposite)),
            frozenset((b, m, opposite)),
        }
    assert_closed_outward_on_surface(v, t, SPHERE)


CASES = {
    "sphere, point 0.02 outside": (
        "sphere",
        SPHERE,
        None,
        None,
        NEAR_POINT,
        (0.005, 0.2, 0.5),
    ),
    "prolate, rotated ellipsoid alongside": (
        "prolate",
        PROLATE,
        neighbour_quadric([1.2, 0.5, 0.4], rotation(7))[None],
        np.array([[0.5, 2.2, 0.3]]),
        None,
        (0.01, 0.3, 0.4),
    ),
    "prolate, sphere at the tip and a point": (
        "prolate",
        PROLATE,
        np.eye(3)[None] / 0.5**2,
        np.array([[3.6, 0.0, 0.2]]),
        np.array([[-1.0, 0.0, -1.3, 0.1]]),
        (0.01, 0.25, 0.3),
    ),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def refined(request):
    mesh, semi, quadric, centre, points, (h0, slope, h_max) = CASES[request.param]
    v0, t0 = request.getfixturevalue(mesh)
    out = refine(v0, t0, semi, quadric, centre, points, h0, slope, h_max, NO_CAP)
    quadric = np.zeros((0, 3, 3)) if quadric is None else quadric
    centre = np.zeros((0, 3)) if centre is None else centre
    points = np.zeros((0, 4)) if points is None else points
    return out, v0, t0, semi, (quadric, centre, points, h0, slope, h_max)


def test_refined_mesh_is_a_closed_outward_manifold_on_the_surface(refined):
    (v, t, parent, capped), v0, t0, semi, _ = refined
    assert not capped and len(t) > len(t0)
    assert_closed_outward_on_surface(v, t, semi)
    assert_refinement_of((v, t, parent, capped), v0, t0)


def test_every_longest_edge_is_within_the_size_field(refined):
    (v, t, _, _), _, _, semi, field = refined
    h = numpy_size(centroids(v, t, semi), *field)
    assert np.all(edge_lengths(v, t).max(axis=1) <= h * (1.0 + 1e-12))


def test_no_more_triangles_than_a_small_multiple_of_the_ideal_count(refined):
    """Ideal: per coarse triangle, the curved area over the area sqrt(3)/4 h^2 of an
    equilateral triangle of edge h, at least 1; integrated on 4^3 projected sub-triangles."""
    (_, t, _, _), v0, t0, semi, field = refined
    corners = subdivide(v0, t0, semi, 3)
    h = numpy_size(project_to_ellipsoid(corners.mean(axis=2).reshape(-1, 3), semi), *field).reshape(
        corners.shape[:2]
    )
    ideal = np.maximum(1.0, np.sum(flat_areas(corners) / (np.sqrt(3.0) / 4.0 * h**2), axis=1))
    ratio = len(t) / ideal.sum()
    print(f"\n{len(t0)} -> {len(t)} triangles, {ratio:.2f} x the ideal {ideal.sum():.0f}")
    assert ratio < 4.0


def test_minimum_angle_is_at_least_half_the_coarse_minimum(refined):
    (v, t, _, _), v0, t0, _, _ = refined
    coarse, fine = min_angles(v0, t0).min(), min_angles(v, t).min()
    print(f"\nminimum angle {coarse:.2f} -> {fine:.2f} degrees")
    assert fine >= 0.5 * coarse


def test_same_input_same_bits(refined):
    (v, t, parent, capped), v0, t0, semi, (quadric, centre, points, h0, slope, h_max) = refined
    again = refine(v0.copy(), t0.copy(), semi, quadric, centre, points, h0, slope, h_max, NO_CAP)
    assert v.tobytes() == again[0].tobytes()
    assert t.tobytes() == again[1].tobytes()
    assert parent.tobytes() == again[2].tobytes()
    assert capped == again[3]


def test_grading_towards_a_near_point(sphere):
    v0, t0 = sphere
    h0, slope, h_max = 0.005, 0.2, 0.5
    v, t, parent, capped = refine(v0, t0, SPHERE, None, None, NEAR_POINT, h0, slope, h_max, NO_CAP)
    assert not capped
    x = centroids(v, t, SPHERE)
    d = np.linalg.norm(x - NEAR_POINT[0, :3], axis=1)
    longest = edge_lengths(v, t).max(axis=1)
    near = d < 0.1
    assert np.all(longest[near] <= (h0 + slope * d[near]) * (1.0 + 1e-12))
    assert longest[np.argmin(d)] <= h0 + slope * 0.03  # the closest triangle: d ~ 0.02
    # far away (the back hemisphere, h = h_max above every coarse edge) nothing is touched
    counts = np.bincount(parent)
    back = centroids(v0, t0, SPHERE)[:, 0] < 0.0
    assert np.all(counts[back] == 1)
    assert edge_lengths(v0, t0).max() < h_max
    print(f"\npoint 0.02 outside: {len(t0)} -> {len(t)} triangles, {np.sum(counts > 1)} split")
    assert len(t) < 6000


@pytest.mark.parametrize("mesh, semi", [("sphere", SPHERE), ("prolate", PROLATE)])
def test_flat_area_converges_to_the_exact_area(mesh, semi, request):
    """Uniform refinement: the body's own surface as the influence (d = 0 on it)."""
    v0, t0 = request.getfixturevalue(mesh)
    exact = ellipsoid_surface_area(semi)
    quadric, centre = np.diag(1.0 / semi**2)[None], np.zeros((1, 3))
    errors, counts = [abs(flat_areas(v0[t0]).sum() - exact) / exact], [len(t0)]
    for h in (0.12, 0.06):
        v, t, _, capped = refine(v0, t0, semi, quadric, centre, None, h, 0.0, 1.0, NO_CAP)
        assert not capped
        assert edge_lengths(v, t).max() <= h
        errors.append(abs(flat_areas(v[t]).sum() - exact) / exact)
        counts.append(len(t))
    print(f"\n{semi}: triangles {counts}, relative area errors {np.array(errors)}")
    assert errors[0] > 2.0 * errors[1] > 4.0 * errors[2]


def test_cap_stops_with_a_conforming_mesh(sphere):
    v0, t0 = sphere
    full = refine(v0, t0, SPHERE, None, None, NEAR_POINT, 0.005, 0.2, 0.5, NO_CAP)
    assert not full[3]
    cap = 1200
    v, t, parent, capped = refine(v0, t0, SPHERE, None, None, NEAR_POINT, 0.005, 0.2, 0.5, cap)
    assert capped and len(t) == cap  # bisections add two triangles; T and the cap are even
    assert_closed_outward_on_surface(v, t, SPHERE)
    assert_refinement_of((v, t, parent, capped), v0, t0)
    exact = refine(v0, t0, SPHERE, None, None, NEAR_POINT, 0.005, 0.2, 0.5, len(full[1]))
    assert not exact[3] and np.array_equal(exact[1], full[1])


def test_bad_arguments_are_named(sphere):
    v0, t0 = sphere
    with pytest.raises(ValueError, match="h0"):
        refine(v0, t0, SPHERE, None, None, NEAR_POINT, 0.0, 0.1, 0.5, NO_CAP)
    with pytest.raises(ValueError, match="quadric"):
        refine(v0, t0, SPHERE, np.eye(3), np.zeros(3), None, 0.01, 0.1, 0.5, NO_CAP)
    with pytest.raises(ValueError, match="points"):
        refine(v0, t0, SPHERE, None, None, [1.02, 0.0, 0.0], 0.01, 0.1, 0.5, NO_CAP)
