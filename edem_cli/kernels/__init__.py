"""numba kernels: arrays and floats in, arrays out (DESIGN.md).

Thread pool. numba picks the first threading layer it can load from
THREADING_LAYER_PRIORITY. GNU OpenMP goes first here: its threads spin briefly between
parallel regions, and a DEM step is several short regions (~0.1-1 ms each). TBB's workers
sleep between regions, and waking them cost more than the work itself on a 2-core virtual
machine (gather: no speed-up on 2 threads; kicks slower than on 1). The long, uneven loops of
the induced-charge solve go the other way (a cold proxy solve of 159,400 charges: 22.6 s with
OpenMP, 12.7 s with TBB), so NUMBA_THREADING_LAYER=tbb suits electrostatics-dominated runs.
NUMBA_THREADING_LAYER or NUMBA_THREADING_LAYER_PRIORITY in the environment always win.
"""

import os

import numba

if "NUMBA_THREADING_LAYER" not in os.environ and \
        "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]
