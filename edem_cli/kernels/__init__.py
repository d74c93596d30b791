"""numba kernels: arrays and floats in, arrays out (docs/architecture.md, rule 1).

Thread pool. numba picks the first threading layer it can load from
THREADING_LAYER_PRIORITY. GNU OpenMP goes first here: its threads spin briefly between
parallel regions, and a DEM step is several short regions (~0.1-1 ms each). TBB's workers
sleep between regions, and waking them cost more than the work itself on a 2-core virtual
machine (gather: no speed-up on 2 threads; kicks slower than on 1). The long, uneven loops of
the induced-charge solve go the other way (a cold proxy solve of 159,400 charges: 22.6 s with
OpenMP, 12.7 s with TBB), so NUMBA_THREADING_LAYER=tbb suits electrostatics-dominated runs.
NUMBA_THREADING_LAYER or NUMBA_THREADING_LAYER_PRIORITY in the environment always win.

Fused multiply-add. The per-step contact and particle kernels compile with FUSED_MULTIPLY_ADD,
which lets LLVM contract a * b + c into one FMA instruction (one rounding instead of two). It
changes no order of operations, so the same machine and thread count still give the same bits
(docs/architecture.md, rule 8); on this 2-core machine it makes those kernels 9% faster. No
other fast-math flag is used: nnan/ninf would drop the non-finite checks, and reassociation
would change sums.
"""

import os

import numba

FUSED_MULTIPLY_ADD = {"contract"}
"""numba fastmath flags of the per-step kernels: FMA contraction only."""

if "NUMBA_THREADING_LAYER" not in os.environ and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]


def argument_tuple(kernel, name: str, skip: int = 0):
    """A namedtuple class whose fields are `kernel`'s parameters (after the first `skip`), in
    order. Call sites fill it by keyword and pass it as *arguments, so the long positional
    signatures of the per-step kernels are written once, in their def, and two arguments of
    the same type cannot be swapped by position. (numba's parallel loops take no tuples, so
    the kernels themselves keep flat signatures.)"""
    import inspect
    from collections import namedtuple

    fields = list(inspect.signature(kernel.py_func).parameters)[skip:]
    return namedtuple(name, fields)
