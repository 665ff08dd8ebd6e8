"""Time-domain checks of the linear theory: the full nonlinear quasi-static equations.

Sections: M q̈ + C q̇ + K q = F(q, q̇) with F from Eqs. 3–6 evaluated at the moving
position (``core.aero.quasi_static_forces``), the mean load removed by starting from the
static equilibrium at the speed, integrated by an explicit Runge–Kutta method (DOP853) at
tight tolerances from a small perturbation along the linear critical mode.

Spans, and buffeting of both: the same forces at every Gauss strip, projected on the
modes (a section is one strip with Φ = I), the mean load at the rest profile removed,
integrated by fixed-step RK4 for a batch of members at once (with synthetic turbulence in
the relative velocity for buffeting).
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from ._version import __version__
from .core import delay, stability
from .core.delay_ode import hermite, integrate_delayed
from .core.turbulence import davenport_coherence, synthesize, synthesize_correlated
from .engine import NoData, no_data_name, position_system, screen_flow, windward_position
from .engine.forces import (  # noqa: F401 (static_equilibrium_point: its old place)
    MAX_DISPLACEMENT,
    FixedStepBounds,
    bound_events,
    displaced_position,
    free_stream_forces,
    static_equilibrium_point,
    stopped_error,
)
from .engine.forces import section_forces as _forces
from .engine.linear import least_stable_mode, repeated_system
from .engine.section import section_lag, section_system
from .engine.span import span_system
from .engine.strips import (
    integrate_strips,
    outside_strip,
    strip_displacement,
    strip_model,
    time_step,
)
from .engine.strips import strip_forces as _strip_forces  # noqa: F401 (the old name)
from .errors import CaseError, ComputationError, DataError, UsageError
from .io.cf import cf_globals, write_cf
from .limits import MAX_BUFFETING_VALUES, MAX_TIME_SAMPLES, check_size
from .model import build_model, provenance
from .response import field_spectra, turbulence_spectra

# elapsed time, not a calendar time: no standard_name "time" (that needs "s since <date>")
TIME_ATTRS = {"units": "s", "long_name": "time since the start of the simulation"}
#: evaluations of the forces a period of the reference frequency before the integration is
#: called stalled (DOP853 at rtol 1e-10 takes 250-800: 20-65 steps of 12 evaluations)
MAX_EVALUATIONS_PER_PERIOD = 5000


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
        mode, the growth rate measured from the response, and the final amplitude; the
        provenance (``case_toml``, ``wakeflutter_version``, ``field``, ``section``).
    """
    if not amplitude > 0:
        raise UsageError(f"simulate: --amplitude must be > 0 [D], found {amplitude:g} (at "
                         "zero the growth rate would be fitted to rounding noise)")
    if not amplitude < MAX_DISPLACEMENT:
        raise UsageError(f"simulate: --amplitude must be < {MAX_DISPLACEMENT:g} [D] (where "
                         f"the simulation stops), found {amplitude:g}")
    model = build_model(case)
    ds = _simulate(model, x, y, speed, duration, amplitude, samples_per_period, rtol)
    ds.attrs.update(provenance(model))
    return ds


def _simulate(model, x, y, speed, duration, amplitude, samples_per_period, rtol):
    from scipy.integrate import solve_ivp

    if model.span is not None and model.static_equilibrium:
        raise CaseError(f"{model.case.source}: simulate of a span starts from the rest "
                        "profile; set [map] static_equilibrium = false")
    _check_rest(model, x, y)        # before any start: no --amplitude can help there
    if model.span is not None:
        return _simulate_span(model, x, y, speed, duration, amplitude)
    if model.windward is not None:
        return _simulate_windward(model, x, y, speed, duration, amplitude, samples_per_period)
    s, n = model.structure, model.structure.n
    q_eq = static_equilibrium_point(model, x, y, speed)
    xe = x + (q_eq[s.dofs.index("x")] / model.wake_diameter if "x" in s.dofs else 0.0)
    ye = y + (q_eq[s.dofs.index("y")] / model.wake_diameter if "y" in s.dofs else 0.0)
    twist = q_eq[s.dofs.index("t")] if "t" in s.dofs else 0.0
    # the least stable mode of the linearisation about the equilibrium, twist included
    linearised = section_system(model, np.array([xe]), np.array([ye]), np.array([twist]))
    system = linearised.system
    lam, mode = least_stable_mode(system, speed)
    z0 = np.concatenate([q_eq, np.zeros(n)]) + amplitude * model.conductor_diameter * mode
    _check_start(model, x, y, speed, z0[:n], z0[n:], amplitude)
    minv = np.linalg.inv(s.mass_matrix)
    if model.time_lag > 0:
        return _simulate_lagged(model, x, y, speed, duration, samples_per_period, q_eq,
                                z0, system, section_lag(model, linearised.flow)[0], lam,
                                (xe, ye))

    f_ref = max(s.reference_frequency, abs(lam.imag) / (2 * math.pi), 1e-3)
    budget = [MAX_EVALUATIONS_PER_PERIOD * (duration * f_ref + 2)]

    def rhs(t, z):
        budget[0] -= 1
        if budget[0] < 0:
            raise ComputationError(f"simulate: the time integration stalled at t = {t:.6g} s "
                                   f"(over {MAX_EVALUATIONS_PER_PERIOD} force evaluations a "
                                   "period); a smaller --amplitude or a shorter --duration")
        q, dq = z[:n], z[n:]
        f = _forces(model, x, y, q, dq, speed)
        if not np.all(np.isfinite(f)):   # outside the field: a stand-in that lets the step
            f = np.zeros(n)                # reach the event (NaN was rejected for ever)
        return np.concatenate([dq, minv @ (f - s.damping_matrix @ dq - s.stiffness_matrix @ q)])

    _check_samples(duration * samples_per_period * f_ref, duration)
    t_eval = np.arange(0.0, duration, 1.0 / (samples_per_period * f_ref))
    events = bound_events(model, x, y, speed, q_eq)
    sol = solve_ivp(rhs, (0.0, duration), z0, method="DOP853", t_eval=t_eval, rtol=rtol,
                    atol=1e-14 * model.conductor_diameter, events=events)
    if sol.status == 1:
        _stopped(model, x, y, sol)
    if not sol.success:
        raise ComputationError(f"time integration failed: {sol.message}")
    names = {"x": ("u", "m", "displacement along x about the static equilibrium"),
             "y": ("v", "m", "displacement along y about the static equilibrium"),
             "t": ("theta", "rad", "rotation about the static equilibrium")}
    data = {}
    for j, d in enumerate(s.dofs):
        name, unit, long = names[d]
        data[name] = ("time", sol.y[j] - q_eq[j], {"units": unit, "long_name": long})
    ds = xr.Dataset(data, coords={"time": ("time", sol.t, TIME_ATTRS)})
    ds.attrs.update({
        "title": f"time-domain simulation at x = {x:g} D, y = {y:g} D, V0 = {speed:g} m/s",
        "source": f"wakeflutter {__version__}",
        "x": float(x), "y": float(y), "speed": float(speed),
        "equilibrium_x": float(xe), "equilibrium_y": float(ye),
        **_growth_attrs(ds, lam, f_ref, model.conductor_diameter),
    })
    return ds


def _simulate_lagged(model, x, y, speed, duration, samples_per_period, q_eq, z0, system,
                     lag, lam_qs, equilibrium):
    """:func:`simulate` with flow lag: M q̈ + C q̇ + K q = F(q(t − τ), q̇(t)).

    The nonlinear force sees the displacement τ = s / V0 ago (its position in the field
    and its rotation) and the current velocity (docs/theory.md §17). Fixed-step RK4 with
    h = τ / m (m ≥ 1, at least 80 steps per period), so the delayed stage times fall on
    stored steps and their midpoints, taken from a cubic Hermite interpolation of the
    stored q, q̇ (fourth order, like the steps); the history before t = 0 is the initial
    displacement. The linear reference is the rightmost root of the delay system's
    characteristic function, from Newton's method started at every quasi-static root.
    """
    s = model.structure
    n = s.n
    minv = np.linalg.inv(s.mass_matrix)
    tau = lag / speed
    lam_all = stability.eigenvalues(system.select(0), np.array([float(speed)]))[0]
    roots, conv = delay.roots_near(
        repeated_system(system, lam_all.size), np.full(lam_all.size, lag),
        np.full(lam_all.size, float(speed)), lam_all)
    roots = roots[conv] if conv.any() else np.array([lam_qs])
    pick = np.argmax(roots.real + 1e-9 * (roots.imag > 0))
    lam = roots[pick]
    f_ref = max(s.reference_frequency, abs(lam.imag) / (2 * math.pi), 1e-3)
    _check_samples(duration * samples_per_period * f_ref, duration)
    w_top = float(np.sqrt(np.max(np.linalg.eigvals(minv @ s.stiffness_matrix).real)))
    h0 = 2 * math.pi / w_top / 80
    m = max(1, math.ceil(tau / h0))
    h = tau / m
    steps = int(math.ceil(duration / h))
    _check_samples(steps, duration)
    q_hist, damp, stiff = z0[:n].copy(), s.damping_matrix, s.stiffness_matrix
    bounds = FixedStepBounds(model, x, y, q_eq)

    def acc(qq, vv, past):
        f = _forces(model, x, y, past[0], vv, speed)
        if not np.all(np.isfinite(f)):
            raise bounds.left(past[0])
        return minv @ (f - damp @ vv - stiff @ qq)

    q, dq = integrate_delayed(acc, z0[:n], z0[n:], h, steps, [tau], lambda _t: q_hist,
                              stop=bounds.check)
    t_eval = np.arange(0.0, duration, 1.0 / (samples_per_period * f_ref))
    t_steps = h * np.arange(steps + 1)
    names = {"x": ("u", "m", "displacement along x about the static equilibrium"),
             "y": ("v", "m", "displacement along y about the static equilibrium"),
             "t": ("theta", "rad", "rotation about the static equilibrium")}
    data = {}
    for j, d in enumerate(s.dofs):
        name, unit, long = names[d]
        vals = hermite(t_steps, q[:, j], dq[:, j], t_eval)
        data[name] = ("time", vals - q_eq[j], {"units": unit, "long_name": long})
    ds = xr.Dataset(data, coords={"time": ("time", t_eval, TIME_ATTRS)})
    ds.attrs.update({
        "title": f"time-domain simulation at x = {x:g} D, y = {y:g} D, V0 = {speed:g} m/s "
                 f"with flow lag",
        "source": f"wakeflutter {__version__}",
        "x": float(x), "y": float(y), "speed": float(speed),
        "equilibrium_x": float(equilibrium[0]), "equilibrium_y": float(equilibrium[1]),
        "time_lag": float(model.time_lag), "delay": float(tau), "time_step": float(h),
        **_growth_attrs(ds, lam, f_ref, model.conductor_diameter),
    })
    return ds


def _simulate_windward(model, x, y, speed, duration, amplitude, samples_per_period):
    """:func:`simulate` with ``[windward]``: both conductors (leeward DOFs, then u_w, v_w).

    The leeward conductor feels the field at its position relative to the windward one,
    F_L(q_L(t − τ) − q_W(t − τ − τc), q̇_L(t)) (τ the flow lag, τc = x D / (c V0)); the
    windward one the free-stream forces F_W(q̇_W(t)) (docs/theory.md §18). From the
    coupled static equilibrium plus ``amplitude`` D along the rightmost root's mode (its
    exact solution as the history before t = 0), by the RK4 of :func:`integrate_delayed`.
    """
    from scipy.optimize import fsolve

    s, n_l = model.structure, model.structure.n
    n, d = n_l + 2, model.wake_diameter
    uv = [s.dofs.index("x"), s.dofs.index("y")]
    system, delays, *_ = windward_position(model, x, y)
    mass, damp, stiff = system.mass, system.damping0, system.stiffness0
    minv = np.linalg.inv(mass)
    lags = [float(np.asarray(a)[0]) / speed for a in delays.lags]
    taus = lags if model.time_lag > 0 else [0.0, lags[0]]

    def relative(q_lee, q_wind):        # the leeward displacement the field sees
        rel = np.array(q_lee, dtype=float)
        rel[uv] -= q_wind
        return rel

    def forces(q_lee, q_wind, v, moving=True):
        rel = relative(q_lee, q_wind)
        f = _forces(model, x, y, rel, v[:n_l], speed)
        if moving and not np.all(np.isfinite(f)):     # (the equilibrium's search: NaN)
            raise bounds.left(rel)
        return np.concatenate([f, free_stream_forces(model, v[n_l:], speed)])

    bounds = FixedStepBounds(model, x, y, np.zeros(n),
                             relative=lambda q: relative(q[:n_l], q[n_l:]))

    q_eq = fsolve(lambda q: stiff @ q - forces(q[:n_l], q[n_l:], np.zeros(n), False),
                  np.zeros(n), xtol=1e-13)
    bounds.q_eq = relative(q_eq[:n_l], q_eq[n_l:])
    rel = q_eq[uv] - q_eq[n_l:]
    xe, ye = x + rel[0] / d, y + rel[1] / d
    system, delays, *_ = windward_position(model, xe, ye)
    roots = delay.principal_roots(system.select(0), delays.select(0), [speed])[0]
    lam = roots[np.nanargmax(roots.real + 1e-9 * (roots.imag > 0))]
    shape = delay.mode_shape(system.select(0), delays.select(0), speed,
                             abs(lam.imag) / (2 * math.pi), range(n))
    vec = np.array([a * np.exp(1j * np.radians(ph)) for a, ph in shape.values()])
    vec = amplitude * d * (vec if lam.imag >= 0 else vec.conj())
    f_ref = max(s.reference_frequency, abs(lam.imag) / (2 * math.pi), 1e-3)
    _check_samples(duration * samples_per_period * f_ref, duration)
    w_top = float(np.sqrt(np.max(np.linalg.eigvals(minv @ stiff).real)))
    h = min([2 * math.pi / w_top / 80] + [t for t in taus if t > 0])
    steps = int(math.ceil(duration / h))
    _check_samples(steps, duration)

    def acc(qq, vv, past):
        return minv @ (forces(past[0][:n_l], past[1][n_l:], vv) - damp @ vv - stiff @ qq)

    def history(t):
        return q_eq + (vec * np.exp(lam * t)).real

    # the start and the history the first step's delayed stages see
    for t0 in (0.0, -max(taus)):
        q0 = history(t0)
        _check_start(model, x, y, speed, relative(q0[:n_l], q0[n_l:]),
                     (lam * vec).real[:n_l], amplitude)
    q, dq = integrate_delayed(acc, q_eq + vec.real, (lam * vec).real, h, steps, taus,
                              history, stop=bounds.check)
    t_eval = np.arange(0.0, duration, 1.0 / (samples_per_period * f_ref))
    t_steps = h * np.arange(steps + 1)
    names = [{"x": "u", "y": "v", "t": "theta"}[c] for c in s.dofs] + ["u_windward",
                                                                       "v_windward"]
    data = {nm: ("time", hermite(t_steps, q[:, j], dq[:, j], t_eval) - q_eq[j],
                 {"units": "rad" if nm == "theta" else "m",
                  "long_name": f"{nm} about the static equilibrium"})
            for j, nm in enumerate(names)}
    ds = xr.Dataset(data, coords={"time": ("time", t_eval, TIME_ATTRS)})
    ds.attrs.update({
        "title": f"time-domain simulation at x = {x:g} D, y = {y:g} D, V0 = {speed:g} m/s "
                 "with a moving windward conductor",
        "source": f"wakeflutter {__version__}", "x": float(x), "y": float(y),
        "speed": float(speed), "equilibrium_x": float(xe), "equilibrium_y": float(ye),
        "time_lag": float(model.time_lag), "wake_convection": model.windward.convection,
        "delay": float(taus[0]), "convection_delay": float(taus[1] - taus[0]),
        "time_step": float(h), **_growth_attrs(ds, lam, f_ref, model.conductor_diameter),
    })
    return ds


def _check_rest(model, x, y) -> None:
    """Refuse a rest position (x, y) [D] without flow data (a span's: at any strip)."""
    xs, ys = np.array([float(x)]), np.array([float(y)])
    reason = (span_system(model, xs, ys).reason if model.span is not None
              else screen_flow(model, model.field.evaluate(xs, ys))[0])
    if reason[0] != NoData.NONE:
        raise DataError(f"no simulation at x = {x:g}, y = {y:g} D: "
                        f"{no_data_name(reason[0]).replace('_', ' ')}")


def _check_start(model, x, y, speed, q, dq, amplitude) -> None:
    """Refuse an initial perturbation (displacement q, rate q̇ of the section's DOFs)
    that puts the conductor outside the field."""
    if not np.all(np.isfinite(_forces(model, x, y, q, dq, speed))):
        _outside_start(amplitude, *displaced_position(model, x, y, q))


def _outside_start(amplitude, xs, ys):
    raise UsageError(f"simulate: --amplitude {amplitude:g} D starts the conductor at "
                     f"x = {xs:.4g}, y = {ys:.4g} D, outside the field (no flow data "
                     "there); a smaller --amplitude")


def _stopped(model, x, y, sol) -> None:
    """Raise the error of an integration stopped by one of :func:`bound_events`."""
    k = 0 if sol.t_events[0].size else 1
    t, z = float(sol.t_events[k][0]), sol.y_events[k][0]
    raise stopped_error("field" if k == 0 else "far", t, *displaced_position(model, x, y, z))


def _growth_attrs(ds, lam, f_ref: float, diameter: float) -> dict:
    """Linear and measured growth rates and the final amplitude of a flutter simulation."""
    growth = measured_growth_rate(ds, f_ref, small=0.02 * diameter, diameter=diameter)
    disp = displacement_magnitude(ds, diameter)
    tail = disp[int(0.8 * disp.size):]
    return {"linear_growth_rate": float(lam.real),
            "linear_frequency": float(abs(lam.imag) / (2 * math.pi)),
            "measured_growth_rate": float(growth),
            "final_amplitude": float(tail.max()) if tail.size else float("nan"),
            "final_amplitude_units": "m", "diameter": float(diameter)}


def displacement_magnitude(ds: xr.Dataset, diameter: float) -> np.ndarray:
    """|(u, v)| [m] of a simulation; for a rotation-only section the arc b|θ| [m]."""
    parts = [ds[nm].values for nm in ("u", "v") if nm in ds]
    if not parts:
        parts = [diameter * ds["theta"].values]
    return np.sqrt(sum(p**2 for p in parts))


def measured_growth_rate(ds: xr.Dataset, frequency: float, small: float,
                         diameter: float = 1.0) -> float:
    """Exponential growth rate [s-1] of the small-amplitude response, from its envelope.

    The envelope is the maximum displacement over each period. A straight line is fitted
    to its logarithm after 20 periods (when the other modes have died out) and while the
    envelope stays below ``small`` [m] (2 % of the diameter: the linear regime). A
    rotation-only section is measured by the arc ``diameter`` × θ [m].
    """
    t = ds["time"].values
    disp = displacement_magnitude(ds, diameter)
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


# --- buffeting in the time domain: the Monte-Carlo check of the spectral method ---------

def simulate_buffeting(case, x: float, y: float, speed: float, duration: float, *,
                       members: int = 16, seed: int = 0, transient: float | None = None,
                       steps_per_period: int = 40, frequency_cut: float | None = None
                       ) -> xr.Dataset:
    """Nonlinear quasi-static response to synthetic turbulence, for ``members`` seeds.

    The turbulence of the case's ``[turbulence]`` is synthesised by the spectral
    representation (:func:`~wakeflutter.core.turbulence.synthesize`; with Davenport
    coherence between the strips of a span) and added to the relative velocity,
    W = V0 φ + w′ − q̇, in the full nonlinear forces (Eqs. 3–6) at every strip. The mean
    load at the rest position is removed (the position given is the mean position at this
    speed, as the spectral method assumes). Fixed-step RK4 with ``steps_per_period`` steps
    per period of the highest natural frequency (its numerical damping, ~(ωh)⁶/144 per
    step, is below 1e-6 of critical); the turbulence is sampled at half steps.

    ``spectrum = "field"``: the wake's own u′, v′ at the section or the span's strips, with
    the stored auto- and cross-spectra (:func:`~wakeflutter.core.turbulence.
    synthesize_correlated`, docs/theory.md §13.1).

    Parameters
    ----------
    case : path, mapping or Case
        With ``[turbulence]`` (and optionally ``[span]``).
    x, y : float
        Mean position [D].
    speed : float
        V0 [m s-1].
    duration : float
        Recorded time after the transient [s].
    members : int
        Independent realisations (integrated together, vectorised).
    seed : int
        Seed of the random phases (numpy PCG64).
    transient : float, optional
        Discarded start [s]; default 5 / (ζ_min ω) of the least damped mode.
    frequency_cut : float, optional
        Highest synthesised frequency [Hz]; default 5 × the highest natural frequency
        (``spectrum = "field"``: ≥ 2 × St V0/D, the step resolving St V0/D too).

    Returns
    -------
    xarray.Dataset
        ``u``, ``v`` (member, time) [m] at the section (the response point of a span), and
        attributes: ``variance_u``, ``variance_v`` (ensemble means of each member's
        variance) with their standard errors, the time step and frequency band.
    """
    if isinstance(members, bool) or not isinstance(members, int | np.integer) or members < 2:
        raise UsageError(f"simulate --buffeting: --members must be an integer of at least 2 "
                         f"(a standard error needs two), found {members!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise UsageError(f"simulate --buffeting: --seed must be an integer >= 0 (numpy's "
                         f"seed), found {seed!r}")
    model = build_model(case)
    case = model.case
    if not case["turbulence"]:
        raise CaseError(f"{case.source}: a buffeting simulation needs a [turbulence] table")
    if model.time_lag > 0:
        raise CaseError(f"{case.source}: the buffeting simulation with [aerodynamics] "
                        "time_lag > 0 is not implemented; expected time_lag = 0")
    if model.windward is not None:
        raise CaseError(f"{case.source}: the buffeting simulation with a [windward] table "
                        "is not implemented; expected no [windward] table")
    _check_rest(model, x, y)        # (the linearisation would be NaN there)
    strips = strip_model(model, x, y, model.case.option("response", "z"))
    h, f_top = time_step(strips, steps_per_period)
    field, f_band = case["turbulence"]["spectrum"] == "field", 5 * f_top
    if field:   # the shedding peak St V0/D may lie above the modes: resolved, in the band
        local = field_spectra(model, x, y)
        f_peak = local.peak_frequency(speed)
        h = min(h, 1.0 / (steps_per_period * max(f_top, f_peak)))
        f_band = max(f_band, 2 * f_peak)
    if transient is None:
        lam = _coupled_eigenvalues(model, x, y, speed)
        decay = np.min(-lam.real)
        if decay <= 0:
            raise ComputationError(f"V0 = {speed:g} m/s is not below the critical speed at "
                                   f"x = {x:g}, y = {y:g} D: the response is unbounded")
        transient = 5.0 / decay
    f_cut = f_band if frequency_cut is None else frequency_cut
    _check_buffeting_size(duration, transient, h, members, strips, f_cut, field)
    steps = int(math.ceil((duration + transient) / h))
    first = int(math.ceil(transient / h))
    if steps - first < 2:
        raise UsageError(f"simulate --buffeting: --duration {duration:g} s records "
                         f"{steps - first} time step(s) of {h:.3g} s; a variance needs at "
                         f"least two: expected --duration >= {2 * h:.3g} s")
    n_t = 2 * steps + 2
    dt_s = 0.5 * h
    df = 1.0 / (n_t * dt_s)
    k_count = min(int(f_cut / df), n_t // 2 - 1)
    fk = df * np.arange(1, k_count + 1)
    rng = np.random.default_rng(seed)
    t = case["turbulence"]
    z = strips["z"]
    coh = [None, None] if z is None else [
        davenport_coherence(fk, z[:, None] - z[None, :], speed, t[f"coherence_decay_{c}"])
        for c in ("u", "v")]
    if field:
        # each line carries the variance of its cell [f_k - Δf/2, f_k + Δf/2] exactly (a
        # narrow band of the statistics is kept whole), u′ and v′ correlated as stored
        cells = local.cell_covariance(df * (np.arange(k_count + 1) + 0.5), speed)
        turb_u, turb_v = np.moveaxis(synthesize_correlated(
            cells, df, n_t, dt_s, rng, coherence=coh, members=members), 1, 0)
    else:
        s_u, s_v = turbulence_spectra(case)(fk, speed)
        turb_u = synthesize(s_u, df, n_t, dt_s, rng, coherence=coh[0], members=members)
        turb_v = synthesize(s_v, df, n_t, dt_s, rng, coherence=coh[1], members=members)
    nd = strips["mass"].shape[0]
    record = integrate_strips(model, strips, speed, h, steps, np.zeros((members, nd)),
                              np.zeros((members, nd)), turb_u, turb_v, first,
                              advice="the buffeting reached it (a position farther "
                              "inside the field, or a lower --speed)")
    dofs = strips["dofs"]
    names = {"x": "u", "y": "v", "t": "theta"}
    time = h * np.arange(first + 1, steps + 1)
    ds = xr.Dataset(coords={"member": np.arange(members),
                            "time": ("time", time, TIME_ATTRS)})
    for j, d in enumerate(dofs):
        rec = record[:, :, j].T
        var = rec.var(axis=1)
        name = names[d]
        ds[name] = (("member", "time"), rec, {"units": "rad" if d == "t" else "m",
                                              "long_name": f"buffeting displacement {name}"})
        ds.attrs[f"variance_{name}"] = float(var.mean())
        ds.attrs[f"variance_{name}_standard_error"] = float(var.std(ddof=1) /
                                                            math.sqrt(members))
    ds.attrs.update({"title": f"buffeting simulation at x = {x:g} D, y = {y:g} D, "
                              f"V0 = {speed:g} m/s", "source": f"wakeflutter {__version__}",
                     "time_step": h, "transient": float(transient),
                     "frequency_band": [float(fk[0]), float(fk[-1])], "seed": int(seed),
                     "frequency_step": float(df), "frequency_step_units": "Hz",
                     "turbulence_spectrum": t["spectrum"],
                     "synthesis": "spectral representation (Shinozuka-Deodatis), random "
                                  "phases"})
    if field:
        ds.attrs["turbulence_field"] = local.source
    ds.attrs.update(provenance(model))
    return ds


def _check_buffeting_size(duration, transient, h, members, strips, f_cut, field) -> None:
    """Refuse a buffeting simulation too long or too large, before any array is made: its
    RK4 steps (one Python-level step each) and the floats allocated at the peak — while
    the last component is synthesised, the histories made, its complex half spectrum, the
    FFT's output and its scaled copy on the half-step grid (u′ and v′ together from a
    wake's statistics), with the random phases and their complex exponentials; the
    coherence matrices and their Cholesky factors (a span); the record and its variance."""
    where = f"simulate --buffeting --duration {duration:g} s, --members {members}"
    steps = (duration + transient) / h               # a float: no overflow before the check
    n_t = 2 * steps + 2
    points = strips["xs"].size
    k_count = min(f_cut * n_t * 0.5 * h, n_t / 2)
    values = ((6 if field else 4) * members * points * n_t
              + (10 if field else 5) * members * points * k_count
              + (4 * k_count * points ** 2 if points > 1 else 0)
              + 2 * members * steps * strips["out_map"].shape[0])
    check_size(where, values, MAX_BUFFETING_VALUES, "values",
               "simulate a shorter time or fewer members", error=UsageError)
    check_size(f"{where} (time step {h:.3g} s, transient {transient:.3g} s)", steps,
               MAX_TIME_SAMPLES, "samples", "simulate a shorter time", error=UsageError)


def _coupled_eigenvalues(model, x, y, speed):
    """Eigenvalues of the linearised system (section or span) at rest position, speed."""
    system = position_system(model, float(x), float(y))
    return stability.eigenvalues(system.select(0), np.array([float(speed)]))[0]


def _check_samples(n: float, duration: float) -> None:
    check_size(f"simulate --duration {duration:g} s", n, MAX_TIME_SAMPLES, "samples",
               "simulate a shorter time (the growth rate needs a few dozen periods)",
               error=UsageError)


def _simulate_span(model, x, y, speed, duration, amplitude, steps_per_period=40):
    """Flutter check of a span: the nonlinear strip forces from a small perturbation."""
    strips = strip_model(model, x, y, model.case.option("response", "z"))
    h, _ = time_step(strips, steps_per_period)
    system = span_system(model, np.array([float(x)]), np.array([float(y)])).system
    n = system.mass.shape[0]
    lam, mode = least_stable_mode(system, speed)
    # amplitude as a fraction of D at the largest modal coordinate (shapes peak at ~1)
    a0 = (amplitude * model.conductor_diameter * mode[:n])[None]
    da0 = (amplitude * model.conductor_diameter * mode[n:])[None]
    _check_samples(duration / h, duration)
    disp = strip_displacement(strips, a0)
    start = outside_strip(model, strips, disp, _strip_forces(
        model, strips["xs"], strips["ys"], tuple(disp),
        tuple(strip_displacement(strips, da0)), speed))
    if start is not None:
        _outside_start(amplitude, *start)
    steps = int(math.ceil(duration / h))
    record = integrate_strips(model, strips, speed, h, steps, a0, da0, None, None, 0)
    names = {"x": ("u", "displacement along x at the response point"),
             "y": ("v", "displacement along y at the response point")}
    ds = xr.Dataset(coords={"time": ("time", h * np.arange(1, steps + 1), TIME_ATTRS)})
    for j, d in enumerate(strips["dofs"]):
        name, long = names[d]
        ds[name] = ("time", record[:, 0, j], {"units": "m", "long_name": long})
    f_lin = abs(lam.imag) / (2 * math.pi)
    ds.attrs.update({
        "title": f"span time-domain simulation, spacer ends at x = {x:g} D, y = {y:g} D, "
                 f"V0 = {speed:g} m/s",
        "source": f"wakeflutter {__version__}", "x": float(x), "y": float(y),
        "speed": float(speed), **_growth_attrs(ds, lam, max(f_lin, 1e-3), model.conductor_diameter),
        "time_step": h,
        "response_z": float(model.case.option("response", "z") * model.span.modes.length)})
    return ds


def write_simulation(ds: xr.Dataset, path) -> None:
    """Write a simulation to CF netCDF-4, atomically."""
    write_cf(cf_globals(ds.copy(), title="wakeflutter time-domain simulation"), path)
