"""Time-domain check of the linear theory: the full nonlinear quasi-static equations.

M q̈ + C q̇ + K q = F(q, q̇) with F from Eqs. 3–6 evaluated at the moving position
(``core.aero.quasi_static_forces``), the mean load removed by starting from the static
equilibrium at the speed, integrated by an explicit Runge–Kutta method (DOP853) at
tight tolerances from a small perturbation along the linear critical mode.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from ._version import __version__
from .analysis import build_model, linear_system
from .core import aero, stability
from .errors import ComputationError


def _forces(model, x0, y0, q, dq, speed):
    full_q = np.zeros(3)
    full_dq = np.zeros(3)
    idx = model.structure.index
    full_q[idx] = q
    full_dq[idx] = dq
    if model.route == "force-field":
        f = aero.force_field_forces(
            model.field, model.forces, x0, y0, tuple(full_q), tuple(full_dq), speed,
            density=model.density, chord=model.chord, wake_diameter=model.wake_diameter,
            frame=model.force_frame)
    else:
        f = aero.quasi_static_forces(
            model.field, model.section, x0, y0, tuple(full_q), tuple(full_dq), speed,
            density=model.density, chord=model.chord, wake_diameter=model.wake_diameter,
            orientation=model.orientation, rotation_radius=model.rotation_radius)
    return np.array([float(np.asarray(v)) for v in f])[idx]


def static_equilibrium_point(model, x0, y0, speed, q0=None, tol=1e-12, max_iter=50):
    """Displacement q_s [m, m, rad] where K q_s = F(q_s, 0) at ``speed`` (Newton)."""
    k = model.structure.stiffness_matrix
    n = model.structure.n
    q = np.zeros(n) if q0 is None else np.array(q0, dtype=float)
    dq0 = np.zeros(n)
    for _ in range(max_iter):
        r = k @ q - _forces(model, x0, y0, q, dq0, speed)
        jac = np.zeros((n, n))
        h = 1e-7 * model.wake_diameter
        for j in range(n):
            e = np.zeros(n)
            e[j] = h
            jac[:, j] = (_forces(model, x0, y0, q + e, dq0, speed)
                         - _forces(model, x0, y0, q - e, dq0, speed)) / (2 * h)
        step = np.linalg.solve(k - jac, -r)
        q = q + step
        if np.abs(step).max() <= tol * max(1.0, np.abs(q).max()):
            return q
    raise ComputationError(f"no static equilibrium found at V0 = {speed:g} m/s from "
                           f"x = {x0:g}, y = {y0:g} D (Newton did not converge)")


def simulate(case, x: float, y: float, speed: float, duration: float, *,
             amplitude: float = 1e-3, samples_per_period: int = 40,
             rtol: float = 1e-10) -> xr.Dataset:
    """Integrate the nonlinear quasi-static equations of motion at one position and speed.

    Parameters
    ----------
    case : path, mapping or Case
    x, y : float
        Rest position [D] (without wind).
    speed : float
        V0 [m s-1].
    duration : float
        [s].
    amplitude : float
        Initial perturbation along the least stable linear mode, as a fraction of the
        conductor diameter.
    samples_per_period : int
        Output samples per period of the reference frequency.

    Returns
    -------
    xarray.Dataset
        ``u``, ``v`` (and ``theta``) [m, rad] about the static equilibrium against ``time``
        [s]; attributes: the linear growth rate [s-1] and frequency [Hz] of the least stable
        mode, the growth rate measured from the response, and the final amplitude.
    """
    from scipy.integrate import solve_ivp

    model = build_model(case)
    s = model.structure
    n = s.n
    q_eq = static_equilibrium_point(model, x, y, speed)
    xe = x + (q_eq[s.dofs.index("x")] / model.wake_diameter if "x" in s.dofs else 0.0)
    ye = y + (q_eq[s.dofs.index("y")] / model.wake_diameter if "y" in s.dofs else 0.0)
    # the least stable mode of the linearisation about the equilibrium
    _, lin, system = linear_system(model, np.array([xe]), np.array([ye]))
    c, kk = system.at_speed(np.array([speed]))
    a_state = stability.state_matrix(s.mass_matrix, c[0] if c.ndim == 3 else c,
                                     kk[0] if kk.ndim == 3 else kk)
    a_state = a_state.reshape(2 * n, 2 * n)
    lam, vec = np.linalg.eig(a_state)
    i = int(np.argmax(lam.real + 1e-9 * (lam.imag > 0)))
    mode = vec[:, i]
    mode = np.real(mode / mode[np.argmax(np.abs(mode[:n]))])
    z0 = np.concatenate([q_eq, np.zeros(n)]) + amplitude * model.chord * mode
    minv = np.linalg.inv(s.mass_matrix)

    def rhs(_t, z):
        q, dq = z[:n], z[n:]
        f = _forces(model, x, y, q, dq, speed)
        return np.concatenate([dq, minv @ (f - s.damping_matrix @ dq - s.stiffness_matrix @ q)])

    f_ref = max(s.reference_frequency, abs(lam[i].imag) / (2 * math.pi), 1e-3)
    t_eval = np.arange(0.0, duration, 1.0 / (samples_per_period * f_ref))
    sol = solve_ivp(rhs, (0.0, duration), z0, method="DOP853", t_eval=t_eval, rtol=rtol,
                    atol=1e-14 * model.chord)
    if not sol.success:
        raise ComputationError(f"time integration failed: {sol.message}")
    names = {"x": ("u", "m", "displacement along x about the static equilibrium"),
             "y": ("v", "m", "displacement along y about the static equilibrium"),
             "t": ("theta", "rad", "rotation about the static equilibrium")}
    data = {}
    for j, d in enumerate(s.dofs):
        name, unit, long = names[d]
        data[name] = ("time", sol.y[j] - q_eq[j], {"units": unit, "long_name": long})
    ds = xr.Dataset(data, coords={"time": ("time", sol.t, {"units": "s"})})
    growth = measured_growth_rate(ds, f_ref, small=0.02 * model.chord)
    disp = np.sqrt(sum(ds[nm].values ** 2 for nm in ("u", "v") if nm in ds))
    tail = disp[int(0.8 * disp.size):]
    ds.attrs.update({
        "title": f"time-domain simulation at x = {x:g} D, y = {y:g} D, V0 = {speed:g} m/s",
        "source": f"wakeflutter {__version__}",
        "x": float(x), "y": float(y), "speed": float(speed),
        "equilibrium_x": float(xe), "equilibrium_y": float(ye),
        "linear_growth_rate": float(lam[i].real),
        "linear_frequency": float(abs(lam[i].imag) / (2 * math.pi)),
        "measured_growth_rate": float(growth),
        "final_amplitude": float(tail.max()) if tail.size else float("nan"),
        "final_amplitude_units": "m",
        "diameter": float(model.chord),
    })
    return ds


def measured_growth_rate(ds: xr.Dataset, frequency: float, small: float) -> float:
    """Exponential growth rate [s-1] of the small-amplitude response, from its envelope.

    The envelope is the maximum displacement over each period. A straight line is fitted
    to its logarithm after 20 periods (when the other modes have died out) and while the
    envelope stays below ``small`` [m] (2 % of the diameter: the linear regime).
    """
    t = ds["time"].values
    disp = np.sqrt(sum(ds[n].values ** 2 for n in ("u", "v") if n in ds))
    period = 1.0 / frequency
    edges = np.arange(t[0], t[-1], period)
    idx = np.searchsorted(t, edges)
    env_t, env = [], []
    for a, b in zip(idx[:-1], idx[1:], strict=True):
        if b > a:
            k = a + int(np.argmax(disp[a:b]))
            env_t.append(t[k])
            env.append(disp[k])
    env_t, env = np.array(env_t), np.array(env)
    if env.size == 0:
        return float("nan")
    use = env_t >= 20 * period
    big = np.flatnonzero(env > small)
    if big.size:
        use &= env_t < env_t[big[0]]
    if use.sum() < 5:
        return float("nan")
    slope, _ = np.polyfit(env_t[use], np.log(env[use]), 1)
    return float(slope)
