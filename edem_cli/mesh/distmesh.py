"""DistMesh-style node relaxation on an ellipsoid (Persson & Strang 2004, SIAM Rev. 46:329).

Surface version: a truss of linear repulsive springs, F = max(L0 - L, 0) along each edge with
L0 = FSCALE sqrt(mean(L^2)) (uniform size), moves the nodes; every move is followed by a
projection back onto P = 0. Since an ellipsoid is strictly convex, the convex hull of nodes on
its surface is a valid closed triangulation (every node a hull vertex), so Qhull provides the
first one. The hull is Delaunay only in the affine image (x/a, y/b, z/c), the unit sphere,
though: on an elongated ellipsoid it is all slivers. Lawson edge flips make and keep it
Delaunay on the surface itself as the nodes move (DistMesh retriangulates for the same
reason). No per-node Python loops; sums use np.bincount in a fixed order, so the same inputs
give the same bits.
"""

from __future__ import annotations

import numpy as np

from edem_cli.mesh.geometry import project_to_ellipsoid

FSCALE = 1.2  # rest length / rms bar length: every bar pushes (Persson & Strang)
DELTAT = 0.2  # pseudo-time step of the force iteration (Persson & Strang)
DPTOL = 1e-3  # stop when the largest node move < DPTOL * mean edge length ...
MAX_ITERATIONS = 300  # ... or after this many steps (defects keep gliding slowly; see relax)


def spiral_nodes(semi: np.ndarray, n: int) -> np.ndarray:
    """n nodes (n, 3) on the ellipsoid, roughly area-uniform and locally near-hexagonal: a
    generalised spiral (Rakhmanov, Saff & Zhou 1994, Math. Res. Lett. 1:647) around the
    longest axis. Node k sits at area fraction (k + 1/2)/n from one pole and advances along its
    ring by the lattice spacing d = sqrt(2 S / (sqrt(3) n)), so successive turns lie ~d apart."""
    order = np.argsort(-semi, kind="stable")
    a, b, c = semi[order]
    # dA/dtheta for x = a cos(t), y = b sin(t) cos(f), z = c sin(t) sin(f), midpoint rule in f.
    t = np.linspace(0.0, np.pi, 2049)
    f = (np.arange(256) + 0.5) * (2.0 * np.pi / 256)
    st, ct = np.sin(t)[:, None], np.cos(t)[:, None]
    sf, cf = np.sin(f)[None, :], np.cos(f)[None, :]
    cross = np.stack(
        np.broadcast_arrays(b * c * st * ct, a * c * st**2 * cf, a * b * st**2 * sf), axis=-1
    )
    density = 2.0 * np.pi * np.linalg.norm(cross, axis=-1).mean(axis=1)
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * (t[1] - t[0]))))
    theta = np.interp((np.arange(n) + 0.5) / n * cum[-1], cum, t)
    # Arc length along the ring ellipse (b cos f, c sin f): all rings are similar ellipses.
    fg = np.linspace(0.0, 2.0 * np.pi, 4097)
    speed = np.hypot(b * np.sin(fg), c * np.cos(fg))
    arc = np.concatenate(([0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * (fg[1] - fg[0]))))
    spacing = np.sqrt(2.0 * cum[-1] / (np.sqrt(3.0) * n))
    turn = np.cumsum(spacing / (arc[-1] * np.maximum(np.sin(theta), 1e-300))) % 1.0
    phi = np.interp(turn * arc[-1], arc, fg)
    nodes = np.empty((n, 3))
    nodes[:, order] = np.column_stack(
        (a * np.cos(theta), b * np.sin(theta) * np.cos(phi), c * np.sin(theta) * np.sin(phi))
    )
    return nodes


def hull_triangles(p: np.ndarray) -> np.ndarray:
    """Convex-hull triangles (T, 3) int64 of surface nodes, each turned counter-clockwise seen
    from outside (Qhull's facet order is arbitrary; its facet planes point outward)."""
    from scipy.spatial import ConvexHull  # most of a second to import: only when meshing

    hull = ConvexHull(p)
    if hull.vertices.size != len(p):
        raise RuntimeError("mesh: a node fell off the convex hull (nodes not on the surface?)")
    tri = hull.simplices.astype(np.int64)
    e1, e2 = p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]]
    flip = np.einsum("ij,ij->i", np.cross(e1, e2), hull.equations[:, :3]) < 0.0
    tri[flip] = tri[flip][:, ::-1]
    return tri


def adjacency(tri: np.ndarray, n_nodes: int) -> tuple[np.ndarray, ...]:
    """Per edge of a closed, consistently oriented mesh: its triangles t1, t2 and local slots
    m1, m2 (edge i -> j is tri[t1, m1] -> tri[t1, m1 + 1]; t2 holds j -> i), and its sorted
    key min * V + max. Each edge is two opposite half-edges, adjacent after a sort by key."""
    half = np.concatenate((tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]))
    key = np.minimum(half[:, 0], half[:, 1]) * n_nodes + np.maximum(half[:, 0], half[:, 1])
    order = np.argsort(key, kind="stable").reshape(-1, 2)
    if np.any(key[order[:, 0]] != key[order[:, 1]]) or np.any(
        half[order[:, 0], 0] != half[order[:, 1], 1]
    ):
        raise RuntimeError("mesh: triangulation is not a closed, consistently oriented manifold")
    t, m = order % len(tri), order // len(tri)
    return t[:, 0], m[:, 0], t[:, 1], m[:, 1], key[order[:, 0]]


def corner_cotangents(
    p: np.ndarray, tri: np.ndarray, semi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Cotangents (T, 3) of the flat triangles' corner angles and the facing test (T,): the
    right-hand normal against grad P at the first corner (False: the triangle is folded)."""
    q0, q1, q2 = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
    e0, e1, e2 = q2 - q1, q0 - q2, q1 - q0  # edge opposite corner 0, 1, 2
    normal = np.cross(e2, -e1)
    twice_area = np.sqrt(np.einsum("ij,ij->i", normal, normal))
    dots = -np.column_stack(
        (
            np.einsum("ij,ij->i", e1, e2),
            np.einsum("ij,ij->i", e2, e0),
            np.einsum("ij,ij->i", e0, e1),
        )
    )
    return dots / twice_area[:, None], np.einsum("ij,ij->i", normal, q0 / semi**2) > 0.0


def delaunay_flips(
    p: np.ndarray, tri: np.ndarray, semi: np.ndarray, adj: tuple | None = None
) -> tuple:
    """Lawson edge flips until every edge is locally Delaunay on the flat-triangle surface
    (cot alpha + cot beta >= 0 for the two angles opposite an edge; Bobenko & Springborn 2007,
    Discrete Comput. Geom. 38:740). Returns (triangles, adjacency, all triangles face out).
    The hull of surface nodes is Delaunay only in the affine image (x/a, y/b, z/c) on the unit
    sphere, so on an elongated ellipsoid it is full of slivers; flips repair that. Each round
    flips, worst first, a set of edges no two of which share a triangle."""
    tri = tri.copy()
    adj = adjacency(tri, len(p)) if adj is None else adj
    for _ in range(500):
        t1, m1, t2, m2, key = adj
        cot, outward = corner_cotangents(p, tri, semi)
        bad = -(cot[t1, (m1 + 2) % 3] + cot[t2, (m2 + 2) % 3])
        cand = np.flatnonzero(bad > 1e-12)
        if cand.size == 0:
            break
        cand = cand[np.argsort(-bad[cand], kind="stable")]
        rank, order = np.full(len(tri), cand.size), np.arange(cand.size)
        np.minimum.at(rank, t1[cand], order)
        np.minimum.at(rank, t2[cand], order)
        cand = cand[(rank[t1[cand]] == order) & (rank[t2[cand]] == order)]
        i, j = tri[t1[cand], m1[cand]], tri[t1[cand], (m1[cand] + 1) % 3]
        k, m = tri[t1[cand], (m1[cand] + 2) % 3], tri[t2[cand], (m2[cand] + 2) % 3]
        # The new edge k-m must not exist already, nor come from two flips at once.
        new = np.minimum(k, m) * len(p) + np.maximum(k, m)
        _, first, count = np.unique(new, return_index=True, return_counts=True)
        keep = np.zeros(cand.size, bool)
        keep[first[count == 1]] = True
        keep &= ~np.isin(new, key)
        if not keep.any():
            break
        tri[t1[cand[keep]]] = np.column_stack((i, m, k))[keep]
        tri[t2[cand[keep]]] = np.column_stack((m, j, k))[keep]
        adj = adjacency(tri, len(p))
    return tri, adj, bool(outward.all())


def relax(semi: np.ndarray, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """DistMesh force equilibrium on the ellipsoid (Persson & Strang 2004):
    bar forces F = max(L0 - L, 0) along each edge with L0 = FSCALE sqrt(mean(L^2)) (uniform
    size), p <- project(p + DELTAT F_total), the connectivity kept Delaunay by edge flips.
    Returns nodes (n, 3) and outward triangles (2 n - 4, 3) int64. On a closed surface the
    largest-move test rarely fires: the five- and seven-fold defects keep gliding slowly (a
    near-zero-energy mode, now and then a flip), so MAX_ITERATIONS usually ends the loop; the
    quality has plateaued by then (about 150 steps)."""
    p = project_to_ellipsoid(spiral_nodes(semi, n_nodes), semi)
    tri, adj, _ = delaunay_flips(p, hull_triangles(p), semi)
    for _ in range(MAX_ITERATIONS):
        t1, m1 = adj[0], adj[1]
        b0, b1 = tri[t1, m1], tri[t1, (m1 + 1) % 3]
        vec = p[b0] - p[b1]
        length = np.linalg.norm(vec, axis=1)
        rest = FSCALE * np.sqrt(np.mean(length**2))
        fvec = (np.maximum(rest - length, 0.0) / length)[:, None] * vec
        # Fixed-order sums (np.bincount), never order-dependent scatter: same inputs, same bits.
        force = np.column_stack(
            [
                np.bincount(b0, fvec[:, k], n_nodes) - np.bincount(b1, fvec[:, k], n_nodes)
                for k in range(3)
            ]
        )
        moved = project_to_ellipsoid(p + DELTAT * force, semi)
        step = np.max(np.linalg.norm(moved - p, axis=1))
        p = moved
        tri, adj, outward = delaunay_flips(p, tri, semi, adj)
        if not outward:  # a node jumped a neighbour: start over from the hull
            tri, adj, _ = delaunay_flips(p, hull_triangles(p), semi)
        if step < DPTOL * length.mean():
            break
    return p, tri
