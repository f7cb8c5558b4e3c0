"""Under pytest-xdist (``make test``: two workers on two cores) every test process, and every
process it starts, runs numerical libraries on one thread: two workers whose BLAS and OpenMP
pools each take both cores oversubscribe them (a Gaussian-process fit took twice as long)."""

from __future__ import annotations

import os

from threadpoolctl import threadpool_limits

#: Thread-count variables read by OpenBLAS, OpenMP and MKL when they are loaded.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

if "PYTEST_XDIST_WORKER" in os.environ:
    for variable in THREAD_VARIABLES:
        os.environ.setdefault(variable, "1")  # libraries loaded later, child processes
    threadpool_limits(limits=1)  # libraries loaded already
