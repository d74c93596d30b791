"""Coarse patches as clusters of their children: the two-level sums over refined bodies.

Local refinement (bem/layout.py) splits a coarse patch P into up to hundreds of children near
a contact, and a direct sum over them costs in proportion. Seen from afar, the children of P
act like three charges at P's own 3-point points p_1..3 (kernels/near_field.py) that carry the
same total charge Q and the same dipole in the plane of the three points:

    sum_k w_k = Q = sum_s q_s,    sum_k w_k (p_k - c) . e_a = sum_s q_s (x_s - c) . e_a,

a = 1, 2, c the centroid of the p_k and e_1, e_2 an orthonormal basis of their plane; x_s, q_s
the children's 3-point sources. The error of the lumped field is of quadrupole order,
(rho/r)^2 relative, rho the largest distance of a child source from c. A target farther than

    reach_P = OPEN rho_P + NEAR_FACTOR h_P      (h_P the largest child size)

from c uses the lumps; a closer one sums the children (stored in child order: one range of
sources per coarse patch, one loop), so every operator pair that
bem/near.py corrects (closer than NEAR_FACTOR sizes of the source patch) sees the children's
own sources. A force pair admitted by the size of a much larger target patch (bodies whose
smallest semi-axes differ by more than about 5:1) may see the lump instead: its correction is
then off by the lump's error there. A coarse patch that is not split is its own only
child: its lumps are its sources, with their charges, and it is never opened.

Above the coarse patches, each body's tree (bem/cluster_tree.py) groups them: a node whose
reach the target is beyond acts through its octupole moments (kernels/multipole.py), so a
target visits a number of nodes that grows with the logarithm of the patch count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from edem_cli.bem.backends import chunks, columns
from edem_cli.bem.cluster_tree import BodyTrees, body_trees, shape_tree
from edem_cli.bem.layout import Bodies, Patches
from edem_cli.bem.near import NEAR_FACTOR
from edem_cli.kernels import clusters as kernels
from edem_cli.kernels.multipole import MOMENTS, node_moments, node_reach
from edem_cli.kernels.near_field import gauss_points
from edem_cli.stop import never

OPEN = 3.0
"""Opening radius in units of a cluster's radius rho (module docstring)."""
NODE_OPEN = 5.0
"""A tree node's moments serve targets beyond this many times its radius (kernels/multipole.py:
hexadecapole-order error, (1/NODE_OPEN)^4 of the node's absolute charge). Measured on the
8-body pile: 5 makes a product 1.25 times faster than a quadrupole at 8, and more accurate."""


@dataclass(frozen=True)
class Clusters:
    """centre (C, 3) m, reach2 (C,) m^2 (-1: never opened), lump (3 C, 3) m; child_start
    (C + 1,), child (M,): the patches of each coarse patch; and what
    fits the lumped charges: parent3 (3 M,) the coarse patch of each source, offset (3 M, 2) m
    its in-plane offsets (x_s - c) . e_a, fit (C, 3, 3), single (C,) unsplit coarse patches
    and their patch, single_patch (C,); for the sums, child_source (3 M,) the 3-point
    sources in child order (those of child[m] at 3 m..3 m + 2), rank (M,) each patch's
    place m in it, parent (M,) its coarse patch and child_position (3 M, 3) m the sources so
    ordered. Above them the bodies' trees (bem/cluster_tree.py),
    with node_centre (N, 3) m and node_reach2 (N,) m^2 (kernels/multipole.py, node_reach)."""

    centre: np.ndarray
    reach2: np.ndarray
    lump: np.ndarray
    child_start: np.ndarray
    child: np.ndarray
    parent3: np.ndarray
    offset: np.ndarray
    fit: np.ndarray
    single: np.ndarray
    single_patch: np.ndarray
    child_source: np.ndarray
    rank: np.ndarray
    parent: np.ndarray
    child_position: np.ndarray
    trees: BodyTrees
    node_centre: np.ndarray
    node_reach2: np.ndarray

    def lump_charges(self, source_charge: np.ndarray) -> np.ndarray:
        """(3 C,) the lumped charges of every coarse patch for the 3-point source charges
        (3 M,) (module docstring)."""
        count = self.centre.shape[0]
        moments = np.column_stack(
            (
                np.bincount(self.parent3, weights=source_charge, minlength=count),
                np.bincount(
                    self.parent3, weights=source_charge * self.offset[:, 0], minlength=count
                ),
                np.bincount(
                    self.parent3, weights=source_charge * self.offset[:, 1], minlength=count
                ),
            )
        )
        lumped = np.einsum("cij,cj->ci", self.fit, moments)
        own = self.single_patch[self.single]
        lumped[self.single] = source_charge.reshape(-1, 3)[own]
        return lumped.ravel()

    def moments(self, sources, charge) -> np.ndarray:
        """(N, MOMENTS) every tree node's moments (to the octupole) for source charges (3 M,)."""
        out = np.empty((self.node_reach2.size, MOMENTS))
        trees = self.trees
        node_moments(
            trees.lo, trees.hi, trees.order, self.child_start, self.child,
            *columns(self.node_centre), *columns(sources), charge, out,
        )  # fmt: skip
        return out

    def _geometry(self, sources, charge):
        """The kernels' source arguments; sources (3 M, 3) must be the patches' own (their
        child order is fixed at build_clusters)."""
        charge = np.ascontiguousarray(charge)
        t = self.trees
        return (
            *columns(self.child_position), charge[self.child_source], *columns(self.lump),
            self.lump_charges(charge), *columns(self.centre), self.reach2,
            self.child_start, self.child, self.parent, self.rank,
            (t.root, t.first, t.second, t.lo, t.hi, t.order),
            self.node_centre, self.node_reach2, self.moments(sources, charge),
        )  # fmt: skip

    def normal_field(
        self, targets, normal, target_body, target_patch, sources, charge, list_start, body_list,
        out, check=never, proxies=None,
    ) -> None:  # fmt: skip
        """out (T,) = n . field at the targets of the bodies in each target body's list
        (list_start (B + 1,), body_list), leaving out patch target_patch[i] (or -1); in
        chunks of targets, calling check() before each. proxies (bem/proxy.py): a listed
        body seen from beyond its check sphere acts through its upward charges."""
        field, potential = np.empty((targets.shape[0], 3)), np.empty(targets.shape[0])
        self.field_potential(
            targets, target_body, sources, charge, list_start, body_list, field, potential,
            check, proxies, target_patch,
        )  # fmt: skip
        out[:] = np.einsum("ij,ij->i", normal, field)

    def field_potential(
        self, targets, target_body, sources, charge, list_start, body_list, field, potential,
        check=never, proxies=None, target_patch=None,
    ) -> None:  # fmt: skip
        """field (T, 3) and potential (T,) at the targets of the bodies in their lists (and
        proxies as for normal_field), leaving out patch target_patch[i] (default none)."""
        geometry = self._geometry(sources, charge) + (proxies or no_proxies())
        if target_patch is None:
            target_patch = np.full(targets.shape[0], -1, dtype=np.int64)
        for part in chunks(targets.shape[0], check):
            kernels.cluster_field_potential(
                *columns(targets[part]), target_body[part], target_patch[part], *geometry,
                list_start, body_list, field[part], potential[part],
            )  # fmt: skip


def no_proxies() -> tuple:
    """The proxies argument of the kernels when no body is seen through upward charges."""
    none = np.zeros(1)
    return (none, none, none, -np.ones(1), none, none, none, none, 0,
            -np.ones(1), none, none, none, none, 0)  # fmt: skip


def _trees(bodies: Bodies, memo: dict) -> BodyTrees:
    """The bodies' coarse-patch trees (bem/cluster_tree.py), built once for the run (the
    bodies and their coarse meshes do not change)."""
    if "trees" not in memo:
        shapes = [shape_tree(np.asarray(mesh.centre)) for mesh in bodies.meshes]
        memo["trees"] = body_trees(bodies.shape, bodies.coarse_start, shapes)
    return memo["trees"]


def coarse_points(bodies: Bodies, memo: dict) -> list[np.ndarray]:
    """Per shape, the 3-point points (P, 3, 3) of its coarse mesh in the normalised frame."""
    out = []
    for k, mesh in enumerate(bodies.meshes):
        key = ("coarse_points", k)
        if key not in memo:
            corners = np.ascontiguousarray(mesh.vertices[mesh.triangles])
            memo[key] = gauss_points(corners, 1.0 / mesh.semi_axes**2)
        out.append(memo[key])
    return out


def build_clusters(
    bodies: Bodies, patches: Patches, centre: np.ndarray, rotation: np.ndarray, memo: dict
) -> Clusters:
    """The clusters of a patch set; centre (B, 3) m and rotation (B, 3, 3) of the meshed
    bodies (passive, inertial to particle), as for the patches."""
    count = bodies.coarse_count
    shape_points = coarse_points(bodies, memo)
    body = bodies.coarse_body()
    unit = np.concatenate([shape_points[bodies.shape[b]] for b in range(bodies.meshed.size)])
    unit = unit.reshape(count, 3, 3)
    rot_t = np.transpose(rotation, (0, 2, 1))
    lump = centre[body][:, None, :] + bodies.scale[body][:, None, None] * np.einsum(
        "cij,ckj->cki", rot_t[body], unit
    )
    middle = lump.mean(axis=1)
    e1 = lump[:, 1] - lump[:, 0]
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    e2 = lump[:, 2] - lump[:, 0]
    e2 -= np.einsum("ci,ci->c", e2, e1)[:, None] * e1
    e2 /= np.linalg.norm(e2, axis=1)[:, None]
    rel = lump - middle[:, None, :]
    system = np.stack(
        (np.ones((count, 3)), np.einsum("cki,ci->ck", rel, e1), np.einsum("cki,ci->ck", rel, e2)),
        axis=1,
    )
    fit = np.linalg.inv(system)
    parent3 = np.repeat(patches.parent, 3)
    offset_vec = patches.source - middle[parent3]
    offset = np.column_stack(
        (
            np.einsum("si,si->s", offset_vec, e1[parent3]),
            np.einsum("si,si->s", offset_vec, e2[parent3]),
        )
    )
    children = np.bincount(patches.parent, minlength=count)
    order = np.argsort(patches.parent, kind="stable")
    child_start = np.concatenate(([0], np.cumsum(children)))
    rho = np.zeros(count)
    np.maximum.at(rho, parent3, np.linalg.norm(offset_vec, axis=1))
    largest = np.zeros(count)
    np.maximum.at(largest, patches.parent, patches.size)
    reach = OPEN * rho + NEAR_FACTOR * largest
    single = children == 1
    single_patch = order[child_start[:-1]]
    lump[single] = patches.source.reshape(-1, 3, 3)[single_patch[single]]  # its own sources
    child_source = (3 * order[:, None] + np.arange(3)).ravel()
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    trees = _trees(bodies, memo)
    ranked = np.concatenate((np.zeros((1, 3)), np.cumsum(middle[trees.order], axis=0)))
    node_centre = (ranked[trees.hi] - ranked[trees.lo]) / (trees.hi - trees.lo)[:, None]
    node_reach2 = node_reach(
        trees.lo, trees.hi, trees.order, *columns(node_centre), middle, rho, reach, NODE_OPEN
    )
    return Clusters(
        centre=middle,
        reach2=np.where(single, -1.0, reach**2),
        lump=lump.reshape(-1, 3),
        child_start=child_start.astype(np.int64),
        child=order.astype(np.int64),
        parent3=parent3,
        offset=offset,
        fit=fit,
        single=single,
        single_patch=single_patch,
        child_source=child_source,
        rank=rank,
        parent=patches.parent.astype(np.int64),
        child_position=patches.source[child_source],
        trees=trees,
        node_centre=node_centre,
        node_reach2=node_reach2,
    )
