"""Independent references for the tests: brute-force eigenvalue scans and smooth sections."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st
from scipy.optimize import brentq

from wakeflutter.core import stability
from wakeflutter.core.sections import Section
from wakeflutter.engine import linear_system


@dataclass(frozen=True)
class PolySection(Section):
    """A smooth analytic section for tests: quadratic CD, CL, CM in α around α1."""

    cd0: float = 1.0
    cd1: float = 0.1
    cd2: float = 0.5
    cl0: float = 0.2
    cl1: float = -1.5
    cl2: float = 0.3
    cm0: float = 0.05
    cm1: float = 0.2
    cm2: float = -0.1

    def evaluate(self, alpha):
        a = np.asarray(alpha, dtype=float)
        return {
            "cd": self.cd0 + self.cd1 * a + self.cd2 * a * a,
            "cl": self.cl0 + self.cl1 * a + self.cl2 * a * a,
            "cm": self.cm0 + self.cm1 * a + self.cm2 * a * a,
            "dcd": self.cd1 + 2 * self.cd2 * a,
            "dcl": self.cl1 + 2 * self.cl2 * a,
            "dcm": self.cm1 + 2 * self.cm2 * a,
        }


def max_growth(system, speeds):
    """Largest real part of the state-matrix eigenvalues at each speed (one position)."""
    c, k = system.at_speed(np.asarray(speeds, dtype=float))
    lam = np.linalg.eigvals(stability.state_matrix(system.mass, c, k))
    return lam.real.max(axis=-1)


def reference_critical_speed(system, speed_max, num=4001):
    """Brute force: fine scan of the largest growth rate, then brentq on it.

    Independent of the polynomial engine (plain eigenvalues of the state matrix).
    Returns NaN when no positive growth is found on the scan.
    """
    speeds = np.linspace(0.0, speed_max, num)[1:]
    g = max_growth(system, speeds)
    scale = np.abs(g).max()
    unstable = np.flatnonzero(g > 1e-12 * scale)
    if unstable.size == 0:
        return np.nan
    i = unstable[0]
    if i == 0:
        return 0.0

    def f(v):
        return max_growth(system, [v])[0]

    return brentq(f, speeds[i - 1], speeds[i], xtol=1e-14, rtol=1e-15, maxiter=200)


def single(system, i=0):
    return system.select(i)


# Damping ratios: exactly 0 (an undamped axis, a real edge case) or physically meaningful;
# subnormal values like 5e-324 underflow every rounding bound and are not inputs anyone has.
ZETA_0_03 = st.one_of(st.just(0.0), st.floats(1e-6, 0.3))
ZETA_0_005 = st.one_of(st.just(0.0), st.floats(1e-6, 0.05))


# The Drake ACSR conductor of the default case (D = 28.1 mm, 1.628 kg/m, f = 1.0 and
# 1.1 Hz, 0.5 % damping, axes tilted 10 deg, CD = 1.0) as a TOML [conductor] table, for
# the case files the CLI tests write (no braces: it can join a str.format template)
DRAKE_CONDUCTOR_TOML = """[conductor]
diameter = 0.0281
mass = 1.628
frequencies = [1.0, 1.1]
damping_ratios = [0.005, 0.005]
axis_angle = 10.0
drag_coefficient = 1.0
"""

# A small valid case (Drake conductor in the Gaussian wake), shared by the input tests.
CASE_TOML = """title = "t"
[conductor]
diameter = 0.0281
mass = 1.628
frequencies = [1.0, 1.1]
damping_ratios = [0.005, 0.005]
drag_coefficient = 1.0
[field]
model = "gaussian-wake"
[map]
speed_max = 60.0
x = { start = 5, stop = 10, num = 3 }
y = { start = -1, stop = 1, num = 3 }
"""


def drake_case(title="Gaussian wake, Drake-like conductor", f2=1.05, nx=21, ny=25,
               x=(5, 25), y=(-3, 3), f1=0.95):
    """The Drake conductor in the Gaussian wake as a case mapping (maps and scale tests)."""
    return {
        "title": title,
        "conductor": {"diameter": 0.0281, "mass": 1.628, "frequencies": [f1, f2],
                      "damping_ratios": [0.005, 0.005], "axis_angle": 10.0,
                      "drag_coefficient": 1.0},
        "field": {"model": "gaussian-wake", "drag_coefficient": 1.0},
        "map": {"speed_max": 60.0, "x": {"start": x[0], "stop": x[1], "num": nx},
                "y": {"start": y[0], "stop": y[1], "num": ny}},
    }


def assert_matches_reference(ref: dict, got: dict, name: str, rtol: float) -> None:
    """Every array of a stored regression reference ``ref`` against ``got``: the same
    shapes and NaN pattern, values to ``rtol``; spectra (key ``psd``) below 1e-12 of their
    largest value are compared absolutely at that level (rounding of a sum of terms of
    that size)."""
    for key in ref:
        want = np.array(ref[key], dtype=float)
        have = np.array(got[key], dtype=float)
        assert have.shape == want.shape, key
        np.testing.assert_array_equal(np.isnan(have), np.isnan(want), err_msg=key)
        ok = ~np.isnan(want)
        assert ok.any()
        scale = 1e-12 * np.abs(want[ok]).max() if key == "psd" else 0.0
        np.testing.assert_allclose(have[ok], want[ok], rtol=rtol, atol=scale,
                                   err_msg=f"{name}: {key}")


def section_matrices(model, x: float, y: float, speed: float):
    """The linear system of one section position at V0 = ``speed`` [m s-1], as the
    harmonic and spectral references of the response tests solve it: M, C(V0), K(V0)
    [SI], q = ½ ρ D V0 [kg m-2 s-1] and the force gain B[:, :2] of the structure's
    degrees of freedom (the load is −q B w′ for a fluctuation w′ = (u′, v′))."""
    system, _, lin, _ = linear_system(model, np.array([x]), np.array([y]))

    def first(a):                        # the one position of the batch (or shared)
        a = np.asarray(a)
        return a[0] if a.ndim == 3 else a

    m = system.mass
    c = first(system.damping0) + speed * first(system.damping_per_speed)
    k = first(system.stiffness0) + speed**2 * first(system.stiffness_per_speed2)
    q = 0.5 * model.density * model.conductor_diameter * speed
    b = lin.B[0][np.asarray(model.structure.index)][:, :2]
    return m, c, k, q, b
