"""Process-level runtime settings that the compiled steps depend on for speed.

On a CPU, XLA runs the compiled step on its own thread pool, one thread per core. The LAPACK
routines that jax calls from inside it (Cholesky and triangular solves of the two-level
preconditioner's coarse problem) come from scipy's OpenBLAS, which starts threads of its own: the
two pools then compete for the same cores. Measured on the 2-core machine (dam break dx = 0.01,
IP1, two-level preconditioner): the coarse factorisation and solves cost ~15 ms per step with a
threaded OpenBLAS and ~1 ms with one thread. jaxmps therefore sets that OpenBLAS to one thread
when it is imported (XLA's own pool still uses every core). Set ``JAXMPS_BLAS_THREADS=n`` before
importing jaxmps to choose another count, or ``JAXMPS_BLAS_THREADS=0`` to leave it alone.
"""
from __future__ import annotations

import ctypes
import os

_SYMBOLS = ("scipy_openblas_set_num_threads", "openblas_set_num_threads")


def _loaded_openblas() -> list[str]:
    """Paths of the OpenBLAS libraries mapped into this process that scipy/jaxlib use (Linux)."""
    try:
        with open("/proc/self/maps") as f:
            paths = {line.split()[-1] for line in f if "openblas" in line.lower() and "/" in line}
    except OSError:
        return []
    return sorted(p for p in paths if "scipy" in p)


def limit_blas_threads(n: int | None = None) -> int:
    """Set scipy's OpenBLAS (the LAPACK jax calls on CPU) to ``n`` threads.

    Only the loaded libraries are set, through OpenBLAS's own call (after importing scipy's
    LAPACK bindings, which loads it); the environment of child processes is left alone.

    Args:
      n: thread count; default ``JAXMPS_BLAS_THREADS`` or 1. 0 does nothing.

    Returns:
      How many loaded libraries were set (0 where scipy or its OpenBLAS is not found).
    """
    if n is None:
        n = int(os.environ.get("JAXMPS_BLAS_THREADS", "1"))
    if n <= 0:
        return 0
    try:  # jaxlib's CPU LAPACK kernels are scipy's (scipy.linalg.cython_lapack)
        import scipy.linalg.cython_lapack  # noqa: F401
    except ImportError:
        return 0
    done = 0
    for path in _loaded_openblas():
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for sym in _SYMBOLS:
            fn = getattr(lib, sym, None)
            if fn is not None:
                fn(ctypes.c_int(n))
                done += 1
                break
    return done
