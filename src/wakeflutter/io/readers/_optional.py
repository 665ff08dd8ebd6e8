"""Optional libraries of the readers, and the one-line error naming the extra."""

from __future__ import annotations

from ...errors import FieldError


def require_pyvista(what: str):
    """pyvista (and VTK), or a FieldError naming the ``cfd`` extra."""
    try:
        import pyvista
    except ImportError:
        raise FieldError(f"reading {what} needs VTK through pyvista: install the 'cfd' extra "
                         "(pip install 'wakeflutter[cfd]')") from None
    return pyvista
