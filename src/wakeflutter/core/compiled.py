"""The numba decorator of the compiled kernels, whether numba is there, and the switch.

numba is optional (the ``fast`` extra; the numpy reference paths run without it): without
it :func:`jit` returns the function unchanged, and the kernels are not called. Importing
this module does not import numba (it is slow to load): the kernel modules that use
:func:`jit` are imported on first use.
"""

from __future__ import annotations

import importlib.util
import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from ..errors import UsageError

HAVE_NUMBA = importlib.util.find_spec("numba") is not None


def jit(**options):
    """``numba.njit`` with the kernels' common options, cached on disk.

    ``fastmath`` off, so the compiled code keeps the order of every floating-point
    operation (the kernels are checked bit for bit or to rounding against numpy);
    ``error_model="numpy"``: x / 0 gives inf or NaN as in numpy; ``nogil``: a kernel
    called from one of several Python threads (:func:`serial_kernels`) lets the others
    run.
    """
    if HAVE_NUMBA:
        from numba import njit  # optional third-party, imported where used

        return njit(cache=True, fastmath=False, error_model="numpy", nogil=True,
                    **options)
    return lambda function: function


OFF = ("0", "numpy", "off", "false", "no")
ON = ("1", "", "numba", "on", "true", "yes")


def enabled() -> bool:
    """Whether the compiled kernels are used: numba importable and not switched off.

    Set the environment variable ``WAKEFLUTTER_KERNEL=0`` (or ``numpy``) to force the
    numpy reference paths everywhere (read at each call, so tests can switch it). Any
    other value than those of :data:`ON` and :data:`OFF` is an error: a mistyped switch
    kept the kernel on silently.
    """
    flag = os.environ.get("WAKEFLUTTER_KERNEL", "1").strip().lower()
    if flag not in ON + OFF:
        raise UsageError(f"WAKEFLUTTER_KERNEL={flag!r}: expected 1/on/numba to use "
                             "the compiled kernels or 0/off/numpy for the numpy paths")
    return HAVE_NUMBA and flag not in OFF


_LOCAL = threading.local()


@contextmanager
def serial_kernels() -> Iterator[None]:
    """Within this context the calling thread's kernels run on that thread alone.

    For callers that run several batches at once on their own threads
    (:func:`wakeflutter.parallel.threaded`): a kernel's ``prange`` threads inside each
    of them would oversubscribe the cores, and numba's ``workqueue`` threading layer
    aborts when two threads launch parallel kernels at once. Per thread; the results are
    the same bits either way (every position is computed alone).
    """
    before = getattr(_LOCAL, "serial", False)
    _LOCAL.serial = True
    try:
        yield
    finally:
        _LOCAL.serial = before


def parallel_kernels() -> bool:
    """Whether the calling thread's kernels may use their ``prange`` threads."""
    return not getattr(_LOCAL, "serial", False)
