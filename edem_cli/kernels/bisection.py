"""Graded, conforming refinement of an ellipsoid surface mesh by longest-edge bisection (LEPP).

The surface is P(x) = x^2/a^2 + y^2/b^2 + z^2/c^2 - 1 = 0 in the body's own frame, meshed by a
closed triangulation (counter-clockwise seen from outside). A triangle is split while its
longest edge exceeds the size field h at its centre (the flat centroid of its corners projected
onto the surface), with

    h(x) = min(h_max, h0 + slope d(x), slope d_points(x)),

d(x) = min over the influences of d_k(x) >= 0, d_points(x) the same over the points alone:
near a point charge the induced density varies on the scale of the distance to it, so the
size there has no floor (a body's gap region is wider, about sqrt(R d), and h0 serves it).

Influences, all in this body's frame:

- other ellipsoids P_k(x) = (x - t_k)^T Q_k (x - t_k) - 1 (Q_k symmetric positive definite,
  P_k < 0 inside), with the first-order distance estimate d_k(x) = max(0, P_k / |grad P_k|),
  grad P_k = 2 Q_k (x - t_k). P_k is convex, so P_k(y) >= P_k(x) + grad P_k(x) . (y - x) at the
  closest surface point y gives d_k <= the true distance: the estimate errs on the side of
  finer triangles. It is exact to first order at the surface; for a sphere of radius r it is
  delta (rho + r) / (2 rho), delta = rho - r the true distance and rho = |x - t_k|, so it falls
  to delta / 2 far away;
- points p_l with a radius r_l (a sphere): d_l(x) = max(0, |x - p_l| - r_l), exact.

With no influence at all the mesh is returned as it is.

Splitting is Rivara's longest-edge bisection, made conforming by the longest-edge propagation
path (LEPP; Rivara 1997, Int. J. Numer. Meth. Eng. 40:3313; the bisection itself Rivara 1984,
Int. J. Numer. Meth. Eng. 20:745). To split t, follow t, its neighbour across its longest
edge, that one's neighbour across its own longest edge, ... until two triangles share their
longest edge (a terminal pair); bisect both at that edge, and start again from t until t itself
has been bisected. Edges are ranked by length^2, and of two edges of equal length the one whose
(smaller, larger) vertex index pair is lexicographically smaller ranks higher: a strict total
order, so the path strictly climbs in rank and ends, and the output is a deterministic function
of the input bit for bit. The path lives on an explicit
stack. Repeated longest-edge bisection of a planar triangle keeps every angle at least half the
smallest initial angle (Rosenberg & Stenger 1975, Math. Comp. 29:390); here the new vertex is
the edge midpoint projected onto the surface, which perturbs the bound by O((h / R)^2), R a
radius of curvature.

Projection: Newton steps along the gradient, x <- x - P grad P / |grad P|^2 (Persson & Strang
2004, SIAM Rev. 46:329), until |P| < PROJECTION_TOL: the iteration of
edem_cli/mesh/geometry.py project_to_ellipsoid, point by point.

Data: vertices, triangles, their neighbours and parents in preallocated arrays that double
when full. neighbour[t, k] is the triangle across edge k of t, from corner k to corner k + 1
(mod 3); a bisection rewrites each triangle of the pair in place with its child that keeps
the first corner of the shared edge (in that triangle's own order) and appends the other two.
Lengths in metres (or any unit, consistently).
"""

import numpy as np
from numba import njit

PROJECTION_TOL = 1e-14
"""Projection stops when |P| < PROJECTION_TOL (as edem_cli/mesh/geometry.py NEWTON_TOL)."""
MAX_NEWTON = 60
"""At most this many Newton steps per projection (two or three from an edge midpoint)."""


@njit(cache=True)
def project_point(x, inv2):
    """x (3,) m moved onto P = 0 by Newton steps x <- x - P grad P / |grad P|^2, with grad P =
    2 x inv2 (inv2 = 1 / semi^2 (3,) 1/m^2), until |P| < PROJECTION_TOL; a new (3,) array.
    The centre (no gradient) is returned as it is."""
    p0, p1, p2 = x[0], x[1], x[2]
    for _ in range(MAX_NEWTON):
        g0, g1, g2 = p0 * inv2[0], p1 * inv2[1], p2 * inv2[2]  # grad P / 2
        f = p0 * g0 + p1 * g1 + p2 * g2 - 1.0
        if abs(f) < PROJECTION_TOL:
            break
        g2sum = g0 * g0 + g1 * g1 + g2 * g2
        if g2sum == 0.0:
            break
        step = 0.5 * f / g2sum
        p0 -= step * g0
        p1 -= step * g1
        p2 -= step * g2
    out = np.empty(3)
    out[0], out[1], out[2] = p0, p1, p2
    return out


@njit(cache=True)
def influence_distance(x, quadric, centre, points):
    """d(x) = min(min_k d_k, min_l d_l) (m) at x (3,) m, inf without influences.
    quadric (K, 3, 3) 1/m^2 and centre (K, 3) m: ellipsoids (x - t)^T Q (x - t) = 1, with
    d_k = max(0, P_k / |grad P_k|), P_k = (x - t_k)^T Q_k (x - t_k) - 1, grad P_k =
    2 Q_k (x - t_k) (a lower bound on the distance: see the module docstring; 0 inside);
    points (L, 4) m: x, y, z, radius, with d_l = max(0, |x - p_l| - r_l)."""
    d = np.inf
    for k in range(quadric.shape[0]):
        y0, y1, y2 = x[0] - centre[k, 0], x[1] - centre[k, 1], x[2] - centre[k, 2]
        q = quadric[k]
        qy0 = q[0, 0] * y0 + q[0, 1] * y1 + q[0, 2] * y2
        qy1 = q[1, 0] * y0 + q[1, 1] * y1 + q[1, 2] * y2
        qy2 = q[2, 0] * y0 + q[2, 1] * y1 + q[2, 2] * y2
        value = y0 * qy0 + y1 * qy1 + y2 * qy2 - 1.0
        if value <= 0.0:
            return 0.0
        gradient = 2.0 * np.sqrt(qy0 * qy0 + qy1 * qy1 + qy2 * qy2)
        d = min(d, value / gradient)
    for m in range(points.shape[0]):
        y0, y1, y2 = x[0] - points[m, 0], x[1] - points[m, 1], x[2] - points[m, 2]
        gap = np.sqrt(y0 * y0 + y1 * y1 + y2 * y2) - points[m, 3]
        if gap <= 0.0:
            return 0.0
        d = min(d, gap)
    return d


@njit(cache=True)
def size_field(x, quadric, centre, points, h0, slope, h_max):
    """h(x) = min(h_max, h0 + slope d(x), slope d_points(x)) (m) at x (3,) m; d from
    influence_distance, d_points its part over the points alone (h_max without influences).
    h0, h_max m; slope dimensionless."""
    d = influence_distance(x, quadric, centre, points)
    if d == np.inf:
        return h_max
    h = min(h_max, h0 + slope * d)
    if points.shape[0]:
        d_points = influence_distance(x, quadric[:0], centre[:0], points)
        h = min(h, slope * d_points)
    return h


@njit(cache=True)
def triangle_neighbours(triangles, n_vertices):
    """neighbour (T, 3) int64: neighbour[t, k] is the triangle holding the reverse of the
    directed edge (triangles[t, k], triangles[t, (k + 1) % 3]). Raises ValueError unless every
    directed edge appears once and its reverse once (a closed, consistently oriented
    2-manifold). Directed edges are keyed a V + b and sorted; the reverse is a binary search."""
    n = triangles.shape[0]
    keys = np.empty(3 * n, dtype=np.int64)
    for t in range(n):
        for k in range(3):
            keys[3 * t + k] = triangles[t, k] * n_vertices + triangles[t, (k + 1) % 3]
    order = np.argsort(keys, kind="mergesort")
    sorted_keys = keys[order]
    for s in range(1, 3 * n):
        if sorted_keys[s] == sorted_keys[s - 1]:
            raise ValueError(
                "refine: a directed edge appears twice (not a consistently oriented 2-manifold)"
            )
    neighbour = np.empty((n, 3), dtype=np.int64)
    for t in range(n):
        for k in range(3):
            a, b = triangles[t, k], triangles[t, (k + 1) % 3]
            reverse = b * n_vertices + a
            s = np.searchsorted(sorted_keys, reverse)
            if s >= 3 * n or sorted_keys[s] != reverse:
                raise ValueError("refine: an edge has no reverse (the mesh is not closed)")
            neighbour[t, k] = order[s] // 3
    return neighbour


@njit(cache=True, inline="always")
def _length2(vertices, i, j):
    """|v_i - v_j|^2 (m^2); the same bits for (i, j) and (j, i)."""
    d0 = vertices[i, 0] - vertices[j, 0]
    d1 = vertices[i, 1] - vertices[j, 1]
    d2 = vertices[i, 2] - vertices[j, 2]
    return d0 * d0 + d1 * d1 + d2 * d2


@njit(cache=True)
def longest_edge(vertices, triangles, t):
    """(k, length^2 m^2) of the longest edge of triangle t, edge k from corner k to corner
    k + 1. Edges rank by length^2, then by (smaller vertex index, larger vertex index), the
    smaller pair ranking higher: a total order that depends on the edge alone, so two
    triangles agree on a shared edge."""
    best, best_l2, best_lo, best_hi = 0, -1.0, 0, 0
    for k in range(3):
        i, j = triangles[t, k], triangles[t, (k + 1) % 3]
        l2 = _length2(vertices, i, j)
        lo, hi = min(i, j), max(i, j)
        if (
            l2 > best_l2
            or (l2 == best_l2 and lo < best_lo)
            or (l2 == best_l2 and lo == best_lo and hi < best_hi)
        ):
            best, best_l2, best_lo, best_hi = k, l2, lo, hi
    return best, best_l2


@njit(cache=True)
def _needs_split(vertices, triangles, t, inv2, quadric, centre, points, h0, slope, h_max):
    """True if the longest edge of t exceeds h at its flat centroid projected onto P = 0."""
    a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
    x = np.empty(3)
    for m in range(3):
        x[m] = (vertices[a, m] + vertices[b, m] + vertices[c, m]) / 3.0
    h = size_field(project_point(x, inv2), quadric, centre, points, h0, slope, h_max)
    return np.sqrt(longest_edge(vertices, triangles, t)[1]) > h


@njit(cache=True)
def _repoint(triangles, neighbour, t, u, w, new):
    """Set the neighbour of triangle t across its directed edge (u, w) to new."""
    for k in range(3):
        if triangles[t, k] == u and triangles[t, (k + 1) % 3] == w:
            neighbour[t, k] = new
            return


@njit(cache=True)
def _bisect_pair(vertices, triangles, neighbour, parent, checked, nv, nt, s, ks, n, kn, inv2):
    """Bisect the triangles s = (a, b, c) and n = (b, a, d), which share the edge
    (a, b) = (s corner ks, s corner ks + 1) = (n corner kn + 1, n corner kn), at vertex m = nv,
    the midpoint of (a, b) projected onto P = 0. s becomes (a, m, c), n becomes (b, m, d), and
    (m, b, c), (m, a, d) are appended as triangles nt, nt + 1, each with its parent's parent,
    all four counter-clockwise like their parents. The arrays must have room for one more
    vertex and two more triangles."""
    a, b, c = triangles[s, ks], triangles[s, (ks + 1) % 3], triangles[s, (ks + 2) % 3]
    d = triangles[n, (kn + 2) % 3]
    n_bc, n_ca = neighbour[s, (ks + 1) % 3], neighbour[s, (ks + 2) % 3]
    n_ad, n_db = neighbour[n, (kn + 1) % 3], neighbour[n, (kn + 2) % 3]
    x = np.empty(3)
    for k in range(3):
        x[k] = 0.5 * (vertices[a, k] + vertices[b, k])
    vertices[nv] = project_point(x, inv2)
    m, s2, n2 = nv, nt, nt + 1
    triangles[s, 0], triangles[s, 1], triangles[s, 2] = a, m, c
    neighbour[s, 0], neighbour[s, 1], neighbour[s, 2] = n2, s2, n_ca
    triangles[s2, 0], triangles[s2, 1], triangles[s2, 2] = m, b, c
    neighbour[s2, 0], neighbour[s2, 1], neighbour[s2, 2] = n, n_bc, s
    triangles[n, 0], triangles[n, 1], triangles[n, 2] = b, m, d
    neighbour[n, 0], neighbour[n, 1], neighbour[n, 2] = s2, n2, n_db
    triangles[n2, 0], triangles[n2, 1], triangles[n2, 2] = m, a, d
    neighbour[n2, 0], neighbour[n2, 1], neighbour[n2, 2] = s, n_ad, n
    _repoint(triangles, neighbour, n_bc, c, b, s2)
    _repoint(triangles, neighbour, n_ad, d, a, n2)
    parent[s2], parent[n2] = parent[s], parent[n]
    checked[s], checked[n], checked[s2], checked[n2] = False, False, False, False


@njit(cache=True)
def _grown_rows(a, rows):
    """a (N, 3) copied into a new (rows, 3) array of its dtype (rows >= N)."""
    out = np.empty((rows, 3), dtype=a.dtype)
    out[: a.shape[0]] = a
    return out


@njit(cache=True)
def _grown(a, size):
    """a (N,) copied into a new (size,) array of its dtype (size >= N)."""
    out = np.empty(size, dtype=a.dtype)
    out[: a.shape[0]] = a
    return out


@njit(cache=True)
def _sorted_by_parent(triangles, parent, nt, n_parents):
    """The first nt triangles (nt, 3) and parents (nt,), stably sorted by parent (counting
    sort), so within a parent in storage order."""
    start = np.zeros(n_parents + 1, dtype=np.int64)
    for t in range(nt):
        start[parent[t] + 1] += 1
    for p in range(n_parents):
        start[p + 1] += start[p]
    out = np.empty((nt, 3), dtype=np.int64)
    out_parent = np.empty(nt, dtype=np.int64)
    for t in range(nt):
        row = start[parent[t]]
        start[parent[t]] += 1
        out[row] = triangles[t]
        out_parent[row] = parent[t]
    return out, out_parent


@njit(cache=True)
def refine_kernel(vertices, triangles, semi, quadric, centre, points, h0, slope, h_max, max_t):
    """LEPP refinement of a closed ellipsoid mesh until every triangle's longest edge is at
    most h at its projected centroid, or until max_t triangles (see refine; same arguments,
    contiguous float64 / int64 arrays). Returns (vertices (V', 3) m, triangles (T', 3) int64,
    parent (T',) int64, capped).

    Sweeps run over the triangles in storage order (appended children later in the same
    sweep) until one sweep splits nothing; a triangle that passed the test is not tested again
    until a bisection rewrites it. A triangle that fails is split along its LEPP, then tested
    again. capped: a bisection was needed but would have made more than max_t triangles; the
    mesh is then returned as it stands (conforming: bisections come in pairs)."""
    nv0, nt0 = vertices.shape[0], triangles.shape[0]
    if quadric.shape[0] + points.shape[0] == 0:
        return vertices.copy(), triangles.copy(), np.arange(nt0), False
    inv2 = 1.0 / (semi * semi)
    neighbour = triangle_neighbours(triangles, nv0)
    capacity_t = 2 * nt0 + 16
    capacity_v = capacity_t // 2 + 8
    verts = _grown_rows(vertices, capacity_v)
    tris = _grown_rows(triangles, capacity_t)
    nbrs = _grown_rows(neighbour, capacity_t)
    parent = _grown(np.arange(nt0), capacity_t)
    checked = _grown(np.zeros(nt0, dtype=np.bool_), capacity_t)
    stack = np.empty(64, dtype=np.int64)
    nv, nt = nv0, nt0
    capped = False
    changed = True
    while changed and not capped:
        changed = False
        t = 0
        while t < nt and not capped:
            if checked[t]:
                t += 1
                continue
            if not _needs_split(verts, tris, t, inv2, quadric, centre, points, h0, slope, h_max):
                checked[t] = True
                t += 1
                continue
            changed = True
            # Split t along its longest-edge propagation path; t is bisected last.
            stack[0] = t
            depth = 1
            while depth > 0:
                s = stack[depth - 1]
                ks = longest_edge(verts, tris, s)[0]
                n = nbrs[s, ks]
                kn = longest_edge(verts, tris, n)[0]
                if tris[n, (kn + 1) % 3] != tris[s, ks] or tris[n, kn] != tris[s, (ks + 1) % 3]:
                    # n's longest edge is another one: climb the path
                    if depth == stack.shape[0]:
                        stack = _grown(stack, 2 * depth)
                    stack[depth] = n
                    depth += 1
                    continue
                if nt + 2 > max_t:
                    capped = True
                    break
                if nt + 2 > tris.shape[0]:
                    rows = 2 * tris.shape[0]
                    tris = _grown_rows(tris, rows)
                    nbrs = _grown_rows(nbrs, rows)
                    parent = _grown(parent, rows)
                    checked = _grown(checked, rows)
                if nv + 1 > verts.shape[0]:
                    verts = _grown_rows(verts, 2 * verts.shape[0])
                _bisect_pair(verts, tris, nbrs, parent, checked, nv, nt, s, ks, n, kn, inv2)
                nv += 1
                nt += 2
                depth -= 1
    out_tris, out_parent = _sorted_by_parent(tris, parent, nt, nt0)
    return verts[:nv].copy(), out_tris, out_parent, capped


def _influence_array(name, value, row_shape):
    """value as a contiguous float64 (n, *row_shape) array, None or empty as n = 0; a
    ValueError names a wrong shape or a non-finite entry."""
    if value is None or np.size(value) == 0:
        return np.zeros((0, *row_shape))
    out = np.array(value, dtype=np.float64, order="C")
    if out.ndim != 1 + len(row_shape) or out.shape[1:] != row_shape:
        shape = ", ".join(str(k) for k in row_shape)
        raise ValueError(f"refine: {name} must be (n, {shape}), got {out.shape}")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"refine: {name} must be finite")
    return out


def refine(vertices, triangles, semi, quadric, centre, points, h0, slope, h_max, max_triangles):
    """Graded, conforming LEPP refinement of a closed ellipsoid surface mesh (module
    docstring): triangles are bisected until every longest edge is at most
    h(x) = min(h_max, h0 + slope d(x)) at the triangle's flat centroid projected onto the
    surface, new vertices at edge midpoints projected onto the surface.

    vertices (V, 3) m on x^2/a^2 + y^2/b^2 + z^2/c^2 = 1; triangles (T, 3) int, counter-
    clockwise seen from outside, closed; semi (3,) m; quadric (K, 3, 3) 1/m^2 (symmetric
    positive definite) and centre (K, 3) m: the ellipsoids (x - t)^T Q (x - t) = 1 of the
    other bodies in this body's frame; points (L, 4) m: x, y, z, radius. quadric, centre or
    points may be None (no such influence); with neither, the mesh comes back unrefined.
    h0 > 0 m, slope >= 0, h_max > 0 m; max_triangles: stop before exceeding it.

    Returns (vertices (V', 3) m, whose first V rows are the input vertices; triangles (T', 3)
    int64, outward; parent (T',) int64, the input triangle each came from; capped: True if
    the cap stopped refinement early). Triangles are sorted by parent, and within a parent
    in storage order (the child that kept the parent's slot first, then the others in the
    order they were made); an input triangle that was not split keeps its row of input
    indices. Same input, same bits."""
    # Copies: the kernel is compiled for writable arrays (a mesh's may be read-only).
    vertices = np.array(vertices, dtype=np.float64, order="C")
    triangles = np.array(triangles, dtype=np.int64, order="C")
    semi = np.array(semi, dtype=np.float64)
    quadric = _influence_array("quadric", quadric, (3, 3))
    centre = _influence_array("centre", centre, (3,))
    points = _influence_array("points", points, (4,))
    if vertices.ndim != 2 or vertices.shape[1] != 3 or not np.all(np.isfinite(vertices)):
        raise ValueError(f"refine: vertices must be (V, 3) and finite, got {vertices.shape}")
    if triangles.ndim != 2 or triangles.shape[1] != 3 or triangles.shape[0] < 4:
        raise ValueError(f"refine: triangles must be (T >= 4, 3), got {triangles.shape}")
    if triangles.min() < 0 or triangles.max() >= vertices.shape[0]:
        raise ValueError("refine: a triangle refers to a vertex that does not exist")
    if semi.shape != (3,) or not np.all(np.isfinite(semi)) or np.any(semi <= 0.0):
        raise ValueError(f"refine: semi must be three positive lengths, got {semi!r}")
    if quadric.shape[0] != centre.shape[0]:
        raise ValueError(f"refine: {quadric.shape[0]} quadrics but {centre.shape[0]} centres")
    for name, value in (("h0", h0), ("h_max", h_max)):
        if not np.isfinite(value) or value <= 0.0:
            raise ValueError(f"refine: {name} must be a positive length, got {value!r}")
    if not np.isfinite(slope) or slope < 0.0:
        raise ValueError(f"refine: slope must be finite and >= 0, got {slope!r}")
    if int(max_triangles) != max_triangles:
        raise ValueError(f"refine: max_triangles must be an integer, got {max_triangles!r}")
    return refine_kernel(
        vertices,
        triangles,
        semi,
        quadric,
        centre,
        points,
        float(h0),
        float(slope),
        float(h_max),
        int(max_triangles),
    )
