"""The numba decorator of the compiled kernels, whether numba is there, and the switch.

numba is optional (the ``fast`` extra; the numpy reference paths run without it): without
it :func:`jit` returns the function unchanged, and the kernels are not called. Importing
this module does not import numba (it is slow to load): the kernel modules that use
:func:`jit` are imported on first use.
"""

from __future__ import annotations

import importlib.util
import os

HAVE_NUMBA = importlib.util.find_spec("numba") is not None


def jit(**options):
    """``numba.njit`` with the kernels' common options, cached on disk.

    ``fastmath`` off, so the compiled code keeps the order of every floating-point
    operation (the kernels are checked bit for bit or to rounding against numpy);
    ``error_model="numpy"``: x / 0 gives inf or NaN as in numpy.
    """
    if HAVE_NUMBA:
        from numba import njit  # optional third-party, imported where used

        return njit(cache=True, fastmath=False, error_model="numpy", **options)
    return lambda function: function


def enabled() -> bool:
    """Whether the compiled kernels are used: numba importable and not switched off.

    Set the environment variable ``WAKEFLUTTER_KERNEL=0`` (or ``numpy``) to force the
    numpy reference paths everywhere (read at each call, so tests can switch it).
    """
    flag = os.environ.get("WAKEFLUTTER_KERNEL", "1").strip().lower()
    return HAVE_NUMBA and flag not in ("0", "numpy", "off", "false", "no")
