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

import os


def _scipy_blas():
    """threadpoolctl's controller of the BLAS libraries scipy loaded (the LAPACK jax calls on CPU),
    or None where scipy or threadpoolctl is missing."""
    try:  # jaxlib's CPU LAPACK kernels are scipy's (scipy.linalg.cython_lapack)
        import scipy.linalg.cython_lapack  # noqa: F401
        from threadpoolctl import ThreadpoolController
    except ImportError:
        return None
    ctl = ThreadpoolController()
    libs = [lib for lib in ctl.lib_controllers
            if lib.user_api == "blas" and "scipy.libs" in lib.filepath.replace(os.sep, "/")]
    return libs


def blas_threads() -> dict[str, int]:
    """Thread count of each BLAS library scipy loaded, by path (empty where none is found)."""
    return {lib.filepath: lib.num_threads for lib in _scipy_blas() or []}


def limit_blas_threads(n: int | None = None) -> int:
    """Set scipy's OpenBLAS (the LAPACK jax calls on CPU) to ``n`` threads, for the process.

    Through threadpoolctl, on scipy's own library only (numpy's BLAS and the environment of child
    processes are left alone).

    Args:
      n: thread count; default ``JAXMPS_BLAS_THREADS`` or 1. 0 does nothing.

    Returns:
      How many loaded libraries were set (0 where scipy's BLAS is not found).
    """
    if n is None:
        n = int(os.environ.get("JAXMPS_BLAS_THREADS", "1"))
    if n <= 0:
        return 0
    libs = _scipy_blas() or []
    for lib in libs:
        lib.set_num_threads(n)
    return len(libs)
