"""The case's ``[span]`` as a modal model: modes, Gauss strips and the rest profile."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import CubicSpline

from ..case import Case
from ..core import span as core_span
from ..core.span import SpanModes
from ..errors import DataError
from ..io.modes import read_modes


@dataclass(frozen=True)
class SpanModel:
    """The modal description of a span (everything that does not depend on the position).

    Attributes
    ----------
    modes : SpanModes
        Shapes and frequencies of plane 1 (the span's reference modes).
    plane_modes : tuple
        The modes of every plane (plane 2: plane 1's with frequencies × frequency_ratio,
        or the sagged cable's in-plane modes).
    z, weights : ndarray, shape (P,)
        Gauss strips [m] and their weights [m].
    offset_x, offset_y : ndarray, shape (P,)
        Rest position of each strip relative to the spacer-end position [D].
    midspan_offset : (float, float)
        Rest position of the midspan section relative to the spacer ends [D].
    basis : ndarray, shape (P, d, d N)
        Φ at the strips.
    mass_matrix, damping_matrix, stiffness_matrix : ndarray, shape (d N, d N)
        Modal M̃ [kg], C̃ [kg s-1], K̃ [kg s-2].
    n_planes : int
        d: 2 for ``"xy"``, 1 for a single plane.
    planes : ndarray, shape (d, d)
        Plane unit vectors (columns) in the structure's DOF space.
    dofs : str
        ``"xy"``, ``"x"`` or ``"y"``.
    axis_twist : ndarray, shape (P,), optional
        Δγ [rad]: rotation of the principal axes at each strip from those of
        ``axis_angle`` (``[span] axis_angle_profile``); None for untwisted axes.
    """

    modes: SpanModes
    plane_modes: tuple
    z: np.ndarray
    weights: np.ndarray
    offset_x: np.ndarray
    offset_y: np.ndarray
    midspan_offset: tuple
    basis: np.ndarray
    mass_matrix: np.ndarray
    damping_matrix: np.ndarray
    stiffness_matrix: np.ndarray
    n_planes: int
    planes: np.ndarray
    dofs: str = "xy"
    axis_twist: np.ndarray | None = None

    @property
    def natural_frequencies(self) -> np.ndarray:
        """Frequencies [Hz] of every modal coordinate, plane-major, shape (d N,)."""
        return np.concatenate([m.frequencies for m in self.plane_modes])

    @property
    def structural_frequencies(self) -> np.ndarray:
        """Undamped natural frequencies [Hz] of the span as built, ascending, shape (d N,).

        Without twist these are :attr:`natural_frequencies` sorted; with
        ``axis_angle_profile`` the twist couples the planes' modes, and these are the
        frequencies of the coupled modes (the generalised eigenvalues of K̃ and M̃).
        """
        if self.axis_twist is None:
            return np.sort(self.natural_frequencies)
        lam = np.linalg.eigvals(np.linalg.solve(self.mass_matrix, self.stiffness_matrix))
        return np.sort(np.sqrt(np.clip(lam.real, 0.0, None))) / (2 * math.pi)

    @property
    def modal_masses(self) -> np.ndarray:
        """M_kj [kg] of every plane's modes, shape (d, N)."""
        return np.diag(self.mass_matrix).reshape(self.n_planes, -1)

    def basis_at(self, z) -> np.ndarray:
        """Φ at positions z [m]: shape (len(z), d, d N)."""
        z = np.atleast_1d(np.asarray(z, dtype=float))
        return core_span.modal_basis([m.shapes(z) for m in self.plane_modes], self.planes)


def plane_modes_of(case: Case) -> tuple:
    """The modes of each plane of the case's ``[span]``.

    Plane 2 (axis 2: vertical when axis_angle = 0) has plane 1's shapes at
    ``frequency_ratio`` times the frequencies, or, with ``axial_stiffness``, the in-plane
    modes of the sagged cable (Irvine); a single ``y`` plane is the vertical one.
    """
    sp = case["span"]
    dofs = case.conductor["degrees_of_freedom"]
    first = span_modes_of(case)
    if "axial_stiffness" in sp:
        sagged = core_span.sagged_cable_modes(sp["length"], case.conductor["mass"],
                                              sp["tension"], sp["axial_stiffness"],
                                              sp["modes"])
        return (sagged,) if dofs == "y" else (first, sagged)
    if dofs != "xy":
        return (first,)
    return (first, replace(first, frequencies=first.frequencies * sp["frequency_ratio"]))


def span_modes_of(case: Case) -> SpanModes:
    """The plane-1 modes of the case's ``[span]``: analytic, or from ``modes_file``."""
    sp = case["span"]
    if "modes_file" in sp:
        return _file_modes(case)
    return core_span.span_modes(sp["length"], case.conductor["mass"], sp["modes"],
                                tension=sp["tension"], bending_stiffness=sp["bending_stiffness"],
                                boundary=sp["boundary"])


def _file_modes(case: Case) -> core_span.TabulatedModes:
    """The plane-1 modes of ``[span] modes_file`` (e.g. from a finite-element model)."""
    sp = case["span"]
    path = case.resolve(sp["modes_file"])
    data, meta = read_modes(path)
    freqs = np.asarray(sp["mode_frequencies"], dtype=float)
    if freqs.size != data["shapes"].shape[0]:
        raise DataError(f"{path}: {data['shapes'].shape[0]} shape columns "
                        f"({', '.join(meta['names'])}) but [span] mode_frequencies has "
                        f"{freqs.size} values")
    length = sp["length"]
    z = data["z"]
    if abs(z[0]) > 1e-9 * length or abs(z[-1] - length) > 1e-6 * length:
        raise DataError(f"{path}: z runs from {z[0]:g} to {z[-1]:g} m; expected 0 to the "
                        f"span length {length:g} m")
    order = np.argsort(freqs, kind="stable")[: sp["modes"]]
    extra = {}
    for key, attr in (("modal_masses", "masses"), ("mode_damping_ratios", "damping_ratios")):
        if key in sp:
            extra[attr] = np.asarray(sp[key], dtype=float)[order]
    return core_span.TabulatedModes(length=float(length), frequencies=freqs[order],
                                    z_grid=z, shape_grid=data["shapes"][order], **extra)


def profile_offsets(profile: dict | None, fraction: np.ndarray):
    """Offsets (dx, dy) [D] of the rest position at fractions z/L of the span."""
    if not profile:
        return np.zeros(fraction.shape), np.zeros(fraction.shape)
    zp = np.asarray(profile["z"], dtype=float)
    out = []
    for key in ("dx", "dy"):
        vals = np.asarray(profile[key], dtype=float)
        if profile["interpolation"] == "cubic" and zp.size >= 3:
            out.append(CubicSpline(zp, vals, bc_type="not-a-knot")(fraction))
        else:
            out.append(np.interp(fraction, zp, vals))
    return out[0], out[1]


def axis_twist(profile: dict | None, fraction: np.ndarray) -> np.ndarray | None:
    """Δγ [rad] of the principal axes at fractions z/L, or None without a profile (or with
    one that is zero everywhere: the untwisted span, unchanged)."""
    if not profile or not any(profile["angle"]):
        return None
    zp = np.asarray(profile["z"], dtype=float)
    deg = np.asarray(profile["angle"], dtype=float)
    if profile["interpolation"] == "cubic" and zp.size >= 3:
        return np.radians(CubicSpline(zp, deg, bc_type="not-a-knot")(fraction))
    return np.radians(np.interp(fraction, zp, deg))


def twisted_matrices(plane_modes, mass: float, damping_ratios, z, w, twist, damping,
                     stiffness):
    """Modal C̃, K̃ of a span whose principal axes turn by ``twist`` [rad] at the strips.

    Both planes share plane 1's shapes, plane 2 at r times its frequencies (docs/theory.md
    §12, "Principal axes along the span"): K_kj = (M_j ω_1j²) r_k², and C_kj =
    (2 ω_1j M_j)(ζ_k r_k), or (2 ζ_j ω_1j M_j) r_k with per-mode damping ratios.
    """
    first = plane_modes[0]
    ratio = np.array([1.0, float(plane_modes[1].frequencies[0] / first.frequencies[0])])
    masses = first.modal_mass(mass)
    omega = 2 * math.pi * first.frequencies
    phi = first.shapes(z)
    per_mode = getattr(first, "damping_ratios", None)
    if per_mode is None:
        c_modes = 2 * omega * masses
        c_planes = np.asarray(damping_ratios[:2], dtype=float) * ratio
    else:
        c_modes = 2 * np.asarray(per_mode, dtype=float) * omega * masses
        c_planes = ratio
    k_mat = core_span.twisted_structure(phi, w, masses * omega**2, ratio**2, twist, stiffness)
    c_mat = core_span.twisted_structure(phi, w, c_modes, c_planes, twist, damping)
    return c_mat, k_mat


def build_span(case: Case) -> SpanModel:
    """The :class:`SpanModel` of a case with ``[span]``."""
    sp = case["span"]
    c = case.conductor
    plane_modes = plane_modes_of(case)
    z, w = core_span.gauss_points(sp["length"], sp["points"])
    dx, dy = profile_offsets(sp.get("profile"), z / sp["length"])
    mid_x, mid_y = profile_offsets(sp.get("profile"), np.array([0.5]))
    dofs = c["degrees_of_freedom"]
    planes = core_span.plane_vectors(dofs, math.radians(case.option("conductor", "axis_angle")))
    n_planes = planes.shape[0]
    basis = core_span.modal_basis([m_.shapes(z) for m_ in plane_modes], planes)
    m, cc, k = core_span.modal_structure(plane_modes, c["mass"], c.get("damping_ratios"))
    twist = axis_twist(sp.get("axis_angle_profile"), z / sp["length"])
    if twist is not None:
        cc, k = twisted_matrices(plane_modes, c["mass"], c.get("damping_ratios"), z, w, twist,
                                 cc, k)
    return SpanModel(modes=plane_modes[0], plane_modes=plane_modes, z=z, weights=w,
                     offset_x=dx, offset_y=dy,
                     midspan_offset=(float(mid_x[0]), float(mid_y[0])), basis=basis,
                     mass_matrix=m, damping_matrix=cc, stiffness_matrix=k, n_planes=n_planes,
                     planes=planes, dofs=dofs, axis_twist=twist)
