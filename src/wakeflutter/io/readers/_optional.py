"""Optional libraries of the readers, and the one-line error naming the extra."""

from __future__ import annotations

import contextlib
import warnings

from ...errors import FieldError


def require_pyvista(what: str):
    """pyvista (and VTK), or a FieldError naming the ``cfd`` extra."""
    try:
        import pyvista
    except ImportError:
        raise FieldError(f"reading {what} needs VTK through pyvista: install the 'cfd' extra "
                         "(pip install 'wakeflutter[cfd]')") from None
    return pyvista


@contextlib.contextmanager
def quiet_vtk():
    """VTK's own error and warning printing off (its failures surface as missing output,
    which the readers name); Python warnings from pyvista silenced."""
    from vtkmodules.vtkCommonCore import vtkLogger, vtkObject

    old = vtkLogger.GetCurrentVerbosityCutoff()
    display = vtkObject.GetGlobalWarningDisplay()
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    vtkObject.GlobalWarningDisplayOff()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        vtkObject.SetGlobalWarningDisplay(display)
        vtkLogger.SetStderrVerbosity(old)
