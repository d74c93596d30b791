"""The minimum-image convention of periodic boxes: the one definition of it in edem.

Along a periodic axis of length L, a separation d is folded to d - L floor(d/L + 1/2), the
image in [-L/2, L/2). Two forms give the same bits: minimum_image_component skips the floor
for the common pair that no face splits (the contact and particle kernels), and
folded_component never branches and leaves d alone when given 1/L = 0 for a non-periodic
axis (the cell scan, where a branch per candidate costs more than the floor).
"""

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def minimum_image_component(d, length, inverse_length):
    """d - L floor(d/L + 1/2) along a periodic axis (m); returns d itself when no face is
    crossed (floor 0)."""
    t = d * inverse_length + 0.5
    if 0.0 <= t < 1.0:
        return d
    return d - length * np.floor(t)


@njit(cache=True, inline="always")
def folded_component(d, length, inverse_length):
    """d - L floor(d/L + 1/2) without a branch (m); inverse_length 0 gives d."""
    return d - length * np.floor(d * inverse_length + 0.5)


@njit(cache=True)
def minimum_image(separation, box_length, periodic):
    """Separation vectors (P, 3) or (3,) m folded along the periodic axes (a copy)."""
    out = separation.copy()
    flat = out.reshape(-1, 3)
    for p in range(flat.shape[0]):
        for k in range(3):
            if periodic[k]:
                flat[p, k] = minimum_image_component(flat[p, k], box_length[k], 1.0 / box_length[k])
    return out
