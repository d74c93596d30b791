"""The `proxy` backend: two-level sums between nearby bodies, equivalent charges between far ones.

For each meshed body (centre c, bounding radius R = its largest semi-axis):
- upward: K charges on the sphere UP_EQUIV R reproduce, outside the sphere UP_CHECK R, the
  field of the body's patch charges: they are fitted to the potential on that check sphere,
  q_up = R pinv(G_1) phi_check, G_1 the unit-sphere kernel matrix (Laplace is scale-free);
- downward: the potential of all far bodies' upward charges on the sphere DOWN_CHECK R is
  fitted by K charges on the sphere DOWN_EQUIV R, which then give field and potential at the
  body's patches (all inside R).
Bodies b, c are far when D >= DOWN_CHECK R_b + UP_CHECK R_c and D >= DOWN_EQUIV R_b +
UP_EQUIV R_c (D the centre distance). Near pairs are summed two-level (bem/clusters.py:
coarse patches lumped, opened close to the target), and a target at least NEAR_PROXY_FROM R_c
from a near body's centre sees it through that body's upward charges (the coarse ones from
beyond COARSE_CHECK R_c). Costs per product: K M
for the upward and downward steps, K K' per far pair (K' = K or COARSE_POINTS), the two-level
sums over near pairs: linear in M at a fixed number of bodies, and with a B^2 K K' term that
stays small up to a few hundred bodies (measured in perf/electrostatics.py). The pair table
is dense (B, B). Point charges are summed directly. Accuracy is set by K, the radius ratios
and the clusters' opening radius; it is checked against the direct backend in the tests.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from edem_cli.bem.backends import DirectBackend, columns, no_own_patch
from edem_cli.kernels import coulomb, proxy

UP_EQUIV, UP_CHECK = 1.05, 2.4
DOWN_CHECK, DOWN_EQUIV = 1.05, 2.4
PROXY_POINTS = 300
COARSE_POINTS, COARSE_CHECK, COARSE_FROM = 100, 3.0, 6.0
"""Bodies at least COARSE_FROM times the larger bounding radius apart use a coarser upward
representation (COARSE_POINTS charges fitted on the sphere COARSE_CHECK R)."""
NEAR_PROXY_FROM = UP_CHECK
"""In the two-level sums between near bodies, a target at least this many bounding radii
from a body's centre sees it through its upward charges: outside their check sphere the
fit's error is at most that on the sphere (the maximum principle for the exterior)."""


def sphere_points(count: int) -> np.ndarray:
    """(count, 3) near-uniform points on the unit sphere (Fibonacci lattice)."""
    i = np.arange(count) + 0.5
    polar = np.arccos(1.0 - 2.0 * i / count)
    azimuth = np.pi * (1.0 + 5.0**0.5) * i
    return np.column_stack(
        (np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar))
    )


def _fit(unit: np.ndarray, check: float, equivalent: float) -> np.ndarray:
    """pinv of the unit-radius kernel matrix G_ke = 1/(4 pi |check u_k - equivalent u_e|),
    transposed for row-vector products (regularised: the problem is ill-posed)."""
    distance = np.linalg.norm(check * unit[:, None, :] - equivalent * unit[None, :, :], axis=2)
    return np.linalg.pinv(1.0 / (4.0 * np.pi * distance), rcond=1e-13).T.copy()


class ProxyBackend(DirectBackend):
    def __init__(self, points: int = PROXY_POINTS):
        self.unit = sphere_points(points)
        self.up = _fit(self.unit, UP_CHECK, UP_EQUIV)
        self.coarse_unit = sphere_points(COARSE_POINTS)
        self.coarse_up = _fit(self.coarse_unit, COARSE_CHECK, UP_EQUIV)
        self.down = _fit(self.unit, DOWN_CHECK, DOWN_EQUIV)
        self.prepare(np.zeros((0, 3)), np.zeros(0))

    clustered = True
    """Near bodies are summed two-level (bem/clusters.py), and so are refined bodies' own
    patches (bem/solve.py)."""

    def prepare(self, centre: np.ndarray, radius: np.ndarray, clusters=None) -> None:
        """Set the meshed bodies' centres (B, 3) m and bounding radii (B,) m for the next sums,
        and sort body pairs into near and far; `clusters` (bem/clusters.py) for the near
        sums (None: direct)."""
        self.clusters = clusters
        self.centre, self.radius = np.ascontiguousarray(centre), np.ascontiguousarray(radius)
        n = radius.size
        self.level = np.full((n, n), 2, dtype=np.int8)  # 2 coarse, 1 fine, 0 near or self
        np.fill_diagonal(self.level, 0)
        if n > 1:
            reach = max(DOWN_EQUIV + UP_CHECK, COARSE_FROM) * radius.max()
            pairs = cKDTree(centre).query_pairs(reach, output_type="ndarray")
            d = np.linalg.norm(centre[pairs[:, 0]] - centre[pairs[:, 1]], axis=1)
            b, c = pairs[:, 0], pairs[:, 1]
            fine = d < COARSE_FROM * np.maximum(radius[b], radius[c])
            self.level[b[fine], c[fine]] = self.level[c[fine], b[fine]] = 1
            close = (
                (d < DOWN_CHECK * radius[b] + UP_CHECK * radius[c])
                | (d < DOWN_EQUIV * radius[b] + UP_EQUIV * radius[c])
                | (d < DOWN_CHECK * radius[c] + UP_CHECK * radius[b])
                | (d < DOWN_EQUIV * radius[c] + UP_EQUIV * radius[b])
            )
            self.level[b[close], c[close]] = self.level[c[close], b[close]] = 0
        near = self.level == 0
        np.fill_diagonal(near, False)
        rows, cols = np.nonzero(near)
        self.near_start = np.searchsorted(rows, np.arange(n + 1))
        self.near_body = cols.astype(np.int64)

    def _downward(self, equivalents: list) -> np.ndarray:
        """(B, K) downward equivalent charges from the far bodies' upward ones (_upward)."""
        check = np.empty((self.radius.size, self.unit.shape[0]))
        proxy.far_check_potential(
            self.centre, self.radius, self.unit, DOWN_CHECK, self.level, *equivalents, check
        )
        return (check @ self.down) * self.radius[:, None]

    def _upward(self, sources, charge, start) -> list:
        """Each body's upward equivalent charges, fine and coarse: [x, y, z] (B K,) and q
        (B, K) for each set in turn."""
        n = self.radius.size
        equivalents = []
        for unit, fit, check_ratio in (
            (self.unit, self.up, UP_CHECK),
            (self.coarse_unit, self.coarse_up, COARSE_CHECK),
        ):
            check = np.empty((n, unit.shape[0]))
            proxy.sphere_potential_from_own(
                *columns(sources),
                charge,
                start,
                self.centre,
                self.radius,
                unit,
                check_ratio,
                check,
            )
            where = (
                self.centre[:, None, :] + UP_EQUIV * self.radius[:, None, None] * unit[None, :, :]
            ).reshape(-1, 3)
            equivalents += [*columns(where), (check @ fit) * self.radius[:, None]]
        return equivalents

    def normal_field(self, targets, normal, target_body, sources, charge, start) -> np.ndarray:
        """Targets: the patches of the B meshed bodies; sources: their 3-point sources."""
        out = np.empty(targets.shape[0])
        charge = np.ascontiguousarray(charge)
        upward = self._upward(sources, charge, start)
        if self.clusters is not None:
            self.clusters.normal_field(
                targets, normal, target_body, no_own_patch(targets.shape[0]),
                sources, charge, self.near_start, self.near_body, out, self.check,
                self._body_proxies(upward),
            )  # fmt: skip
        else:
            proxy.near_normal_field(
                *columns(targets),
                *columns(normal),
                target_body,
                *columns(sources),
                charge,
                start,
                self.near_start,
                self.near_body,
                out,
            )
        proxy.local_normal_field(
            *columns(targets),
            *columns(normal),
            target_body,
            self.centre,
            self.radius,
            self._downward(upward),
            self.unit,
            DOWN_EQUIV,
            out,
        )
        return out

    def _body_proxies(self, upward: list) -> tuple:
        """What the two-level sums need to see a near body through its upward charges: from
        targets beyond NEAR_PROXY_FROM R the fine ones, beyond COARSE_CHECK R the coarse
        ones (outside its own check sphere a set is as accurate as on it, and the coarse set
        is a third of the cost). Centres (B, 3), (NEAR_PROXY_FROM R)^2 (B,), the fine
        charges' x, y, z, q (B K,) and K, then (COARSE_CHECK R)^2 and the same for the
        coarse set."""
        fine = np.ascontiguousarray(upward[3].ravel())
        coarse = np.ascontiguousarray(upward[7].ravel())
        return (
            *columns(self.centre), (NEAR_PROXY_FROM * self.radius) ** 2, *upward[:3], fine,
            self.unit.shape[0], (COARSE_CHECK * self.radius) ** 2, *upward[4:7], coarse,
            self.coarse_unit.shape[0],
        )  # fmt: skip

    def field_potential_others(self, targets, target_body, sources, charge, start):
        """Targets: the M patches of the B meshed bodies, then point charges; sources: the
        patches' 3-point sources (bodies 0..B-1), then the point charges (one body each)."""
        n = self.radius.size
        m, s = int(np.count_nonzero(target_body < n)), int(start[n])
        charge = np.ascontiguousarray(charge, dtype=float)
        patches, patch_sources = (
            np.ascontiguousarray(targets[:m]),
            np.ascontiguousarray(sources[:s]),
        )
        field, potential = np.zeros((targets.shape[0], 3)), np.zeros(targets.shape[0])
        near_field, near_potential = np.empty((m, 3)), np.empty(m)
        upward = self._upward(patch_sources, charge[:s], start[: n + 1])
        if self.clusters is not None:
            self.clusters.field_potential(
                patches, target_body[:m], patch_sources, charge[:s],
                self.near_start, self.near_body, near_field, near_potential, self.check,
                self._body_proxies(upward),
            )  # fmt: skip
        else:
            proxy.near_field_potential(
                *columns(patches),
                target_body[:m],
                *columns(patch_sources),
                charge[:s],
                start[: n + 1],
                self.near_start,
                self.near_body,
                near_field,
                near_potential,
            )
        proxy.local_field_potential(
            *columns(patches),
            target_body[:m],
            self.centre,
            self.radius,
            self._downward(upward),
            self.unit,
            DOWN_EQUIV,
            near_field,
            near_potential,
        )
        field[:m], potential[:m] = near_field, near_potential
        if sources.shape[0] > s:  # point charges: summed directly, both ways
            coulomb.field_and_potential_at(
                *columns(targets), *columns(sources[s:]), charge[s:], field, potential
            )
            coulomb.field_and_potential_at(
                *columns(targets[m:]), *columns(patch_sources), charge[:s], field[m:], potential[m:]
            )
        return field, potential
