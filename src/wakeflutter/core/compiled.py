"""The numba decorator of the compiled kernels, and whether numba is there.

numba is optional (the ``fast`` extra; the numpy reference paths run without it): without
it :func:`jit` returns the function unchanged, and the kernels are not called.
"""

from __future__ import annotations

try:
    from numba import njit
    HAVE_NUMBA = True
except ImportError:     # pragma: no cover - numba is optional ([fast]); numpy path used
    HAVE_NUMBA = False


def jit(**options):
    """``numba.njit`` with the kernels' common options, cached on disk.

    ``fastmath`` off, so the compiled code keeps the order of every floating-point
    operation (the kernels are checked bit for bit or to rounding against numpy);
    ``error_model="numpy"``: x / 0 gives inf or NaN as in numpy.
    """
    if HAVE_NUMBA:
        return njit(cache=True, fastmath=False, error_model="numpy", **options)
    return lambda function: function
