"""When to solve again: the adaptive re-solve rule (docs/physics.md section 5.11).

Between solves the electrostatics stage holds the forces and torques of the last solve. The
rule decides from the motion since that solve. For every body b that takes part,

    m_b = (|x_b - x_b,0| + theta_b R_b) / L_b,     L_b = min(max(g_b, 0) + LENGTH_FLOOR s_b, R_b),

x_b,0 the centre at the last solve, theta_b the angle turned since (zero for a sphere, whose
field does not turn), R_b the bounding radius, s_b the smallest semi-axis and g_b the gap (m)
to the nearest other body that takes part, at the last solve: the force between close
surfaces changes over a length of the order of their gap, and that of distant ones over the
body size. A solve is due when max_b m_b exceeds the motion limit mu.

The limit adapts with error control. Each solve compares the forces held until then with the
new ones,

    e = max_b max(|F_b - F_b,held|, |T_b - T_b,held| / R_b) / max_b max(|F_b|, |T_b| / R_b),

the change relative to the largest electrostatic force of the system (torques as forces at
the bounding radius; the largest of new and held, and at least a floor, so that forces at
round-off level do not count). A held force drifts in proportion to the motion, so the next
limit is mu = m clip(SAFETY tol / e, SHRINK, GROW), at most MAX_LIMIT, m the motion at which
this solve was due and tol the case's force_tolerance: the limit settles where the drift
stays at about half the tolerance and follows changes of pace (approaches, impacts) within a
few solves. A system at rest is solved once.

Contact events. While two bodies touch, the solve sees them at the contact gap g_min
(bem/contact_gap.py) whatever their overlap, so their forces hardly change and the limit
grows; when they part, the forces change at once. So the rule also follows every pair that
can meet before the next solve (bounding spheres grown by L overlap at the last solve): its
gap now is estimated as g_0 + (d - d_0), d the centre distance; when a pair crosses g_min
either way, a solve is due at once and the limit starts again from FIRST_LIMIT, since what
was learnt before the event does not hold after it. Turning is not counted in the estimate:
an ellipsoid that parts from a neighbour by turning alone is caught by the motion limit, and
a solve that finds a pair met or parted since the previous solve (exact gaps at both) counts
as an event too.
"""

from __future__ import annotations

import numpy as np

from edem_cli.kernels.pair_gap import pair_gaps
from edem_cli.kernels.quaternion import rotation_matrices

LENGTH_FLOOR = 0.1
"""L_b of touching bodies, as a fraction of the smallest semi-axis."""
SAFETY = 0.5
SHRINK, GROW = 0.25, 2.0
FIRST_LIMIT = 0.02
"""The motion limit until the first comparison and after a contact event: a cautious start."""
NEIGHBOURS = 12
MAX_LIMIT = 1.0
"""No body moves more than its length L_b between solves."""


def close_pairs(position, quaternion, semi_axes, radius, margin=None):
    """Pairs (P, 2) of bodies whose bounding spheres grown by margin (N,) m (default 0)
    overlap, in lexicographic order, and their exact signed gaps (P,) m
    (kernels/pair_gap.py)."""
    margin = np.zeros(position.shape[0]) if margin is None else margin
    grown = radius + margin
    pairs = np.empty((0, 2), dtype=np.int64)
    if position.shape[0] > 1:
        # scipy.spatial costs most of a second to import: only runs that solve need it.
        from scipy.spatial import cKDTree

        pairs = cKDTree(position).query_pairs(2.0 * grown.max(), output_type="ndarray")
    if pairs.size:
        reach = np.linalg.norm(position[pairs[:, 1]] - position[pairs[:, 0]], axis=1)
        pairs = pairs[reach < grown[pairs[:, 0]] + grown[pairs[:, 1]]]
    if pairs.size == 0:
        return np.empty((0, 2), dtype=np.int64), np.empty(0)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))].astype(np.int64)
    rows = rotation_matrices(quaternion).reshape(-1, 9)
    gap, _ = pair_gaps(pairs, position, rows, semi_axes)
    return pairs, gap


def nearest_gaps(position, quaternion, semi_axes, radius) -> np.ndarray:
    """(N,) gap (m) from each body to the nearest other one: the exact signed gap for pairs
    whose bounding spheres overlap (kernels/pair_gap.py), else the smallest bounding-sphere
    gap (a lower bound) among the NEIGHBOURS nearest centres; inf for a lone body."""
    count = position.shape[0]
    if count < 2:
        return np.full(count, np.inf)
    from scipy.spatial import cKDTree

    distance, neighbour = cKDTree(position).query(position, k=min(count, NEIGHBOURS + 1))
    sphere_gap = distance[:, 1:] - radius[:, None] - radius[neighbour[:, 1:]]
    # pairs whose bounding spheres overlap take their exact gap instead
    gap = np.where(sphere_gap < 0.0, np.inf, sphere_gap).min(axis=1)
    pairs, exact = close_pairs(position, quaternion, semi_axes, radius)
    if pairs.size:
        np.minimum.at(gap, pairs[:, 0], exact)
        np.minimum.at(gap, pairs[:, 1], exact)
    return gap


def turned_angle(quaternion: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(N,) rotation angle (rad) between unit quaternions (N, 4) and their references."""
    dot = np.abs(np.einsum("ij,ij->i", quaternion, reference))
    return 2.0 * np.arccos(np.minimum(dot, 1.0))


class ResolveRule:
    """The adaptive rule for the bodies `taking_part` (indices) of a run (module docstring).
    Its state (arrays/restore) goes into the checkpoint, so that a resumed run decides the
    same."""

    def __init__(
        self,
        tolerance: float,
        taking_part: np.ndarray,
        semi_axes: np.ndarray,
        contact_gap: float,
        force_floor: float = 0.0,
    ):
        self.tolerance = tolerance
        self.contact_gap = contact_gap
        self.force_floor = force_floor
        """N: e is measured against at least this force, so that forces at round-off level
        (a lone neutral sphere in a uniform field) do not make every change look large."""
        self.taking_part = np.asarray(taking_part, dtype=np.int64)
        semi = semi_axes[self.taking_part]
        self.radius = semi.max(axis=1)
        self.smallest = semi.min(axis=1)
        self.semi_axes = semi
        self.turn_arm = np.where(self.radius > self.smallest, self.radius, 0.0)
        """A sphere's field does not change when it turns."""
        count = self.taking_part.size
        self.position = np.full((count, 3), np.nan)
        self.quaternion = np.full((count, 4), np.nan)
        self.length = np.full(count, np.inf)
        self.limit = FIRST_LIMIT
        self.last_change = np.nan
        """e of the last comparison (nan before the first)."""
        self.pairs = np.empty((0, 2), dtype=np.int64)
        self.pair_gap = np.empty(0)
        self.pair_distance = np.empty(0)
        """The close pairs of the last solve (indices into taking_part), their gaps and centre
        distances (m) then."""
        self.event = False

    def motion(self, position: np.ndarray, quaternion: np.ndarray) -> float:
        """max_b m_b since the last solve (inf before the first)."""
        if self.taking_part.size == 0:
            return 0.0
        if np.isnan(self.position[0, 0]):
            return np.inf
        part = self.taking_part
        shift = np.linalg.norm(position[part] - self.position, axis=1)
        turn = turned_angle(quaternion[part], self.quaternion) * self.turn_arm
        return float(np.max((shift + turn) / self.length))

    def contact_event(self, position: np.ndarray) -> bool:
        """Whether a close pair of the last solve has crossed g_min since (module docstring)."""
        if self.pairs.size == 0:
            return False
        centre = position[self.taking_part]
        distance = np.linalg.norm(centre[self.pairs[:, 1]] - centre[self.pairs[:, 0]], axis=1)
        smallest = np.minimum(self.smallest[self.pairs[:, 0]], self.smallest[self.pairs[:, 1]])
        minimum = self.contact_gap * smallest
        then = self.pair_gap < minimum
        now = self.pair_gap + (distance - self.pair_distance) < minimum
        return bool(np.any(then != now))

    def due(self, position: np.ndarray, quaternion: np.ndarray) -> bool:
        self.event = self.contact_event(position)
        return self.event or self.motion(position, quaternion) > self.limit

    def solved(self, position, quaternion, held: tuple, new: tuple) -> float:
        """Record a solve at these positions (N, 3) and quaternions (N, 4); held and new are
        (force (N, 3) N, torque (N, 3) N m) before and after it. Adapts the limit; returns e
        (nan at the first solve)."""
        part = self.taking_part
        moved = self.motion(position, quaternion)
        change = np.nan
        if np.isfinite(moved):
            change = self.relative_change(held, new)
            factor = GROW if change == 0.0 else SAFETY * self.tolerance / change
            self.limit = min(moved * float(np.clip(factor, SHRINK, GROW)), MAX_LIMIT)
        touching = self._touching()
        self.last_change = change
        self.position = position[part].copy()
        self.quaternion = quaternion[part].copy()
        gap = nearest_gaps(self.position, self.quaternion, self.semi_axes, self.radius)
        self.length = np.minimum(np.maximum(gap, 0.0) + LENGTH_FLOOR * self.smallest, self.radius)
        # every pair that can meet before the next solve (each body moves at most L_b)
        self.pairs, self.pair_gap = close_pairs(
            self.position, self.quaternion, self.semi_axes, self.radius, self.length
        )
        self.pair_distance = np.linalg.norm(
            self.position[self.pairs[:, 1]] - self.position[self.pairs[:, 0]], axis=1
        )
        # A pair that met or parted since the last solve is an event even when the estimate
        # of contact_event missed it (a solve due to the motion limit just after a crossing,
        # or an ellipsoid turning out of contact).
        self.event = self.event or (np.isfinite(moved) and touching != self._touching())
        if self.event or not np.isfinite(self.limit):
            self.limit, self.event = FIRST_LIMIT, False
        return change

    def _touching(self) -> set:
        """The close pairs of the last solve closer than g_min then."""
        if self.pairs.size == 0:
            return set()
        smallest = np.minimum(self.smallest[self.pairs[:, 0]], self.smallest[self.pairs[:, 1]])
        closer = self.pair_gap < self.contact_gap * smallest
        return {tuple(pair) for pair in self.pairs[closer].tolist()}

    def relative_change(self, held: tuple, new: tuple) -> float:
        """e of the module docstring for held and new (force, torque) of all particles."""
        part = self.taking_part
        lever = self.radius[:, None]
        held_f, held_t = held[0][part], held[1][part] / lever
        new_f, new_t = new[0][part], new[1][part] / lever
        scale = max(
            np.linalg.norm(new_f, axis=1).max(initial=0.0),
            np.linalg.norm(new_t, axis=1).max(initial=0.0),
            np.linalg.norm(held_f, axis=1).max(initial=0.0),
            np.linalg.norm(held_t, axis=1).max(initial=0.0),
            self.force_floor,
        )
        if scale == 0.0:
            return 0.0
        drift = max(
            np.linalg.norm(new_f - held_f, axis=1).max(initial=0.0),
            np.linalg.norm(new_t - held_t, axis=1).max(initial=0.0),
        )
        return drift / scale

    def arrays(self) -> dict[str, np.ndarray]:
        """The rule's state for a checkpoint."""
        return {
            "resolve_position": self.position.copy(),
            "resolve_quaternion": self.quaternion.copy(),
            "resolve_length": self.length.copy(),
            "resolve_limit": np.array([self.limit, self.last_change]),
            "resolve_pairs": self.pairs.copy(),
            "resolve_pair_gap": self.pair_gap.copy(),
            "resolve_pair_distance": self.pair_distance.copy(),
        }

    def restore(self, arrays: dict[str, np.ndarray]) -> None:
        """Take the state back from a checkpoint; a checkpoint without it (a run with a
        fixed cadence, or an older edem) leaves the rule solving at the next step."""
        if "resolve_limit" not in arrays:
            return
        self.position = np.array(arrays["resolve_position"], dtype=float)
        self.quaternion = np.array(arrays["resolve_quaternion"], dtype=float)
        self.length = np.array(arrays["resolve_length"], dtype=float)
        self.limit, self.last_change = (float(v) for v in arrays["resolve_limit"])
        self.pairs = np.array(arrays["resolve_pairs"], dtype=np.int64).reshape(-1, 2)
        self.pair_gap = np.array(arrays["resolve_pair_gap"], dtype=float)
        self.pair_distance = np.array(arrays["resolve_pair_distance"], dtype=float)
