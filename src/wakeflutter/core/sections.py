"""Cross-section aerodynamic coefficient curves, in wind axes.

A section answers :meth:`Section.evaluate` with the wind-axis coefficients and their
derivatives with respect to the angle of attack α [rad]::

    cd, cl, cm, dcd, dcl, dcm

Drag is along the relative velocity W, lift at +90° from W (counter-clockwise), the moment
about +z; all referenced to ½ρ|W|²b (b² for the moment). α = θ − β (the seed paper's
Eq. 5), β the direction of W.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import CoefficientError

SECTION_KEYS = ("cd", "cl", "cm", "dcd", "dcl", "dcm")


class Section:
    """Base class of section coefficient curves."""

    def evaluate(self, alpha) -> dict[str, np.ndarray]:  # pragma: no cover - interface
        """Wind-axis coefficients and their α-derivatives [per rad] at ``alpha`` [rad]."""
        raise NotImplementedError

    def describe(self) -> str:
        """One-line human description."""
        return type(self).__name__


def body_to_wind(cx, cy, dcx, dcy, alpha):
    """Convert body-axis force coefficients to wind axes.

    With the body rotated by θ and the wind at β, the wind is at −α in body axes, so
    CD = Cx cos α − Cy sin α and CL = Cx sin α + Cy cos α.

    Parameters
    ----------
    cx, cy : array_like
        Body-axis force coefficients [-].
    dcx, dcy : array_like
        Their derivatives with respect to α [per rad].
    alpha : array_like
        Angle of attack [rad].

    Returns
    -------
    cd, cl, dcd, dcl : ndarray
    """
    c, s = np.cos(alpha), np.sin(alpha)
    cd = cx * c - cy * s
    cl = cx * s + cy * c
    dcd = dcx * c - dcy * s - cl
    dcl = dcx * s + dcy * c + cd
    return cd, cl, dcd, dcl


def wind_to_body(cd, cl, alpha):
    """Inverse of :func:`body_to_wind` for the values: body-axis (Cx, Cy) [-]."""
    c, s = np.cos(alpha), np.sin(alpha)
    return cd * c + cl * s, -cd * s + cl * c


@dataclass(frozen=True)
class Circular(Section):
    """Circular cylinder: constant drag, no lift, no moment.

    Parameters
    ----------
    drag_coefficient : float
        CD [-] at the conductor's Reynolds number.
    """

    drag_coefficient: float = 1.0

    def __post_init__(self):
        if not self.drag_coefficient > 0:
            raise CoefficientError(
                f"circular section: drag_coefficient must be > 0, got {self.drag_coefficient}"
            )

    def evaluate(self, alpha):
        z = np.zeros(np.shape(alpha))
        return {"cd": z + self.drag_coefficient, "cl": z.copy(), "cm": z.copy(),
                "dcd": z.copy(), "dcl": z.copy(), "dcm": z.copy()}

    def describe(self):
        return f"circular section, CD = {self.drag_coefficient:g}"


@dataclass(frozen=True)
class ParkinsonSmithSquare(Section):
    """Square prism of Parkinson and Smith (1964), the classical galloping section.

    Across-wind force coefficient, referenced to ½ρU²b with U the along-wind component of
    the relative velocity: CFy(α) = A1 tan α − A3 tan³α + A5 tan⁵α − A7 tan⁷α, with
    α = −β the relative-wind angle (positive for the body moving toward +y). The along-wind
    coefficient CFx = ``drag_coefficient`` (same reference) is not part of their fit; 2.0 is
    the smooth-flow value of a square cylinder. Referenced to ½ρ|W|²b (|W| = U sec α),
    both carry a factor cos²α; then they are turned to wind axes.
    """

    a1: float = 2.69
    a3: float = 168.0
    a5: float = 6270.0
    a7: float = 59900.0
    drag_coefficient: float = 2.0

    def evaluate(self, alpha):
        alpha = np.asarray(alpha, dtype=float)
        t = np.tan(alpha)
        sec2 = 1.0 + t * t
        p = t * (self.a1 - t * t * (self.a3 - t * t * (self.a5 - self.a7 * t * t)))
        dp_dt = self.a1 - t * t * (3 * self.a3 - t * t * (5 * self.a5 - 7 * self.a7 * t * t))
        cos2 = np.cos(alpha) ** 2
        dcos2 = -np.sin(2 * alpha)
        cy = cos2 * p
        dcy = dcos2 * p + cos2 * dp_dt * sec2
        cx = cos2 * self.drag_coefficient
        dcx = dcos2 * self.drag_coefficient
        cd, cl, dcd, dcl = body_to_wind(cx, cy, dcx, dcy, alpha)
        z = np.zeros(alpha.shape)
        return {"cd": cd, "cl": cl, "cm": z, "dcd": dcd, "dcl": dcl, "dcm": z.copy()}

    def describe(self):
        return f"Parkinson-Smith square prism, A1 = {self.a1:g}"


@dataclass(frozen=True, eq=False)
class Tabulated(Section):
    """Coefficient curves interpolated from a table by cubic splines.

    Built by :func:`wakeflutter.read_coefficients`; stores the wind-axis curves.

    Parameters
    ----------
    alpha : ndarray
        Strictly increasing angles [rad].
    cd, cl, cm : ndarray
        Wind-axis coefficients at ``alpha`` [-].
    periodic : bool
        The table covers the full circle; α is wrapped into it.
    extrapolate : bool
        Allow queries outside the table (otherwise an error naming the range).
    source : str
        Where the table came from (for messages).
    smoothing : float or None
        Smoothing factor for :class:`scipy.interpolate.make_smoothing_spline`
        (``lam``); None for the interpolating cubic spline.
    """

    alpha: np.ndarray
    cd: np.ndarray
    cl: np.ndarray
    cm: np.ndarray
    periodic: bool = False
    extrapolate: bool = False
    source: str = "table"
    smoothing: float | None = None

    def __post_init__(self):
        from scipy.interpolate import CubicSpline, make_smoothing_spline

        a = np.asarray(self.alpha, dtype=float)
        splines = {}
        for name in ("cd", "cl", "cm"):
            values = np.asarray(getattr(self, name), dtype=float)
            if self.periodic:
                aa = np.append(a, a[0] + 2 * math.pi)
                vv = np.append(values, values[0])
                splines[name] = CubicSpline(aa, vv, bc_type="periodic")
            elif self.smoothing is not None:
                splines[name] = make_smoothing_spline(a, values, lam=self.smoothing)
            else:
                splines[name] = CubicSpline(a, values, bc_type="not-a-knot")
        object.__setattr__(self, "_splines", splines)
        object.__setattr__(self, "_derivs", {k: s.derivative() for k, s in splines.items()})

    @property
    def range_rad(self) -> tuple[float, float]:
        """Angle range covered by the table [rad]."""
        return float(self.alpha[0]), float(self.alpha[-1])

    def evaluate(self, alpha):
        alpha = np.asarray(alpha, dtype=float)
        if self.periodic:
            a0 = float(self.alpha[0])
            alpha = a0 + np.mod(alpha - a0, 2 * math.pi)
        elif not self.extrapolate:
            lo, hi = self.range_rad
            finite = alpha[np.isfinite(alpha)]
            tol = 1e-12 * max(1.0, abs(lo), abs(hi))
            if finite.size and (finite.min() < lo - tol or finite.max() > hi + tol):
                bad = finite[(finite < lo - tol) | (finite > hi + tol)][0]
                raise CoefficientError(
                    f"{self.source}: angle of attack {math.degrees(bad):.4g} deg is outside "
                    f"the table's range [{math.degrees(lo):.4g}, {math.degrees(hi):.4g}] deg; "
                    "extend the table or set extrapolate = true"
                )
        out = {}
        for name in ("cd", "cl", "cm"):
            out[name] = self._splines[name](alpha)
            out["d" + name] = self._derivs[name](alpha)
        return out

    def describe(self):
        lo, hi = self.range_rad
        return (f"tabulated section from {self.source}, "
                f"{math.degrees(lo):.4g} to {math.degrees(hi):.4g} deg")


SECTION_MODELS = {"circular": Circular, "square": ParkinsonSmithSquare}
