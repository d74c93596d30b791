"""Near corrections between patches of the same body, reused from solve to solve.

Two patches of one body keep their places in its particle frame, so the correction of their
pair (bem/near.py: accurate minus 3-point normal field at the target's collocation point, per
unit density of the source) depends on nothing but their shapes there. It is computed in the
body's normalised frame (smallest semi-axis 1; the field of a unit density is scale-free),
where it is a function of the two patches' frame geometry alone: the same bits whatever the
body's position and orientation. So a pair of patches that were both in the last solve, with
the same corners and area, takes its value from there; only the pairs of new patches (where
the refinement pattern changed) are integrated again. A resumed run, whose first solve
recomputes everything, gets the same bits as a run that kept the values.

A patch is known by its body and its frame corners and area (a child's area is its share of
its parent's, so it changes with its siblings); rows are matched through a 64-bit hash of
these eleven numbers and then compared in full, so a hash collision only costs a
recomputation.
"""

from __future__ import annotations

import numpy as np

from edem_cli.bem.layout import Patches
from edem_cli.bem.near import frame_differences
from edem_cli.stop import never

MEMORY_CHUNK = 1_000_000
"""Pairs per pass of frame_normal_corrections: its work arrays take about 250 bytes a pair."""


def patch_keys(patches: Patches) -> np.ndarray:
    """(M, 11) body, frame corners (9) and frame area of every patch: what makes it the same
    patch in a later solve."""
    frame = patches.frame
    return np.column_stack((patches.body.astype(float), frame.corners.reshape(-1, 9), frame.area))


def key_hashes(keys: np.ndarray) -> np.ndarray:
    """(M,) uint64 hash of each row of keys (M, 11) (FNV-style multiply and xor of the bits)."""
    bits = np.ascontiguousarray(keys).view(np.uint64)
    out = np.full(keys.shape[0], 0xCBF29CE484222325, dtype=np.uint64)
    prime = np.uint64(0x100000001B3)
    for k in range(bits.shape[1]):
        out = (out ^ bits[:, k]) * prime
        out ^= out >> np.uint64(29)
    return out


def frame_normal_corrections(
    patches: Patches, inverse_square_semi: np.ndarray, pairs: np.ndarray, check=never
) -> np.ndarray:
    """(K,) n_t . (accurate - 3-point) field at patch t's collocation point of patch j's unit
    density, for pairs (K, 2) (t, j) on one body, in the body's normalised frame;
    inverse_square_semi (B, 3) of the bodies' normalised shapes."""
    out = np.empty(pairs.shape[0])
    for lo in range(0, pairs.shape[0], MEMORY_CHUNK):  # a first solve has tens of millions
        t, j = pairs[lo : lo + MEMORY_CHUNK, 0], pairs[lo : lo + MEMORY_CHUNK, 1]
        field, _ = frame_differences(
            patches, inverse_square_semi, patches.frame.centre[t], j, check
        )
        out[lo : lo + MEMORY_CHUNK] = np.einsum("ki,ki->k", patches.frame.normal[t], field)
    return out


class OwnPairCache:
    """The own-body pair corrections of the last solve (module docstring)."""

    def __init__(self):
        self.keys = np.zeros((0, 11))
        self.hash_order = np.zeros(0, dtype=np.int64)
        self.sorted_hashes = np.zeros(0, dtype=np.uint64)
        self.codes = np.zeros(0, dtype=np.int64)
        """Sorted t * M_old + j of the last solve's own pairs (old patch indices) ..."""
        self.values = np.zeros(0)
        """... and their corrections."""
        self.reused = 0
        """Pairs of the latest call whose values were kept."""

    def _old_patch(self, keys: np.ndarray, hashes: np.ndarray) -> np.ndarray:
        """(M,) the index in the last solve of each patch with these keys, or -1."""
        if not self.sorted_hashes.size:
            return np.full(keys.shape[0], -1, dtype=np.int64)
        where = np.minimum(np.searchsorted(self.sorted_hashes, hashes), self.hash_order.size - 1)
        candidate = self.hash_order[where]
        same = (self.sorted_hashes[where] == hashes) & np.all(self.keys[candidate] == keys, axis=1)
        return np.where(same, candidate, -1)

    def normal_corrections(
        self, patches: Patches, inverse_square_semi: np.ndarray, pairs: np.ndarray, check=never
    ) -> np.ndarray:
        """(K,) the corrections of own-body pairs (K, 2) (frame_normal_corrections): kept
        values where both patches were in the last solve, the rest computed; then the cache
        holds this solve's."""
        keys = patch_keys(patches)
        hashes = key_hashes(keys)
        self.reused = 0
        if self.codes.size:
            values = np.empty(pairs.shape[0])
            found = np.zeros(pairs.shape[0], dtype=bool)
            old = self._old_patch(keys, hashes)
            old_t, old_j = old[pairs[:, 0]], old[pairs[:, 1]]
            both = (old_t >= 0) & (old_j >= 0)
            if both.any():
                code = old_t[both] * self.keys.shape[0] + old_j[both]
                where = np.minimum(np.searchsorted(self.codes, code), self.codes.size - 1)
                hit = self.codes[where] == code
                rows = np.flatnonzero(both)[hit]
                values[rows] = self.values[where[hit]]
                found[rows] = True
            del old_t, old_j, both
            missing = ~found
            self.reused = int(found.sum())
            values[missing] = frame_normal_corrections(
                patches, inverse_square_semi, pairs[missing], check
            )
        else:  # a first solve: everything is new (and tens of millions of pairs not copied)
            values = frame_normal_corrections(patches, inverse_square_semi, pairs, check)
        code = pairs[:, 0].astype(np.int64) * patches.count + pairs[:, 1]
        order = np.argsort(code, kind="stable")
        self.keys, self.codes, self.values = keys, code[order], values[order]
        self.hash_order = np.argsort(hashes, kind="stable")
        self.sorted_hashes = hashes[self.hash_order]
        return values
