"""An independent reference for the quasi-static stability of a spring-supported section.

Written from the conventions (README "Conventions", docs/theory.md §1) and the seed paper's
Eqs. 3–6 and 31–32, not from the package's linearisation or stability engine:

- the nonlinear forces per unit length, W = V0 φ(x0 + u/D, y0 + v/D) − (u̇, v̇),
  β = atan2(Wy, Wx), α = θ0 + θ − β − R θ̇/|W|, k = ½ρb,
  Fx = k|W|(CD Wx − CL Wy), Fy = k|W|(CD Wy + CL Wx), M = k b |W|² CM;
  on the force-field route F = k |W|²/|φ|² R(β − β0) F̂(x, y), F̂ in free-stream axes;
- the analytic fields and polynomial sections written here with complex arithmetic;
- the static equilibrium K q = F(q, 0; V0), twist included, by Newton's method with a
  complex-step Jacobian, continued in V0 from q = 0 (a fold ends the branch: divergence);
- the linearisation about that equilibrium (or the rest position) by complex-step
  derivatives of the nonlinear forces (central differences on the force-field route, whose
  F̂ is interpolated data that only takes real arguments), the state matrix
  [[0, I], [−M⁻¹(K − ∂F/∂q), −M⁻¹(C − ∂F/∂q̇)]] and a fine eigenvalue scan over the speed,
  refined by bisection.

The only package function used is :func:`wakeflutter.open_field`, to read the gridded
force-field data the force-field route is given (that is input data, as a measured table
would be).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

DOF_INDEX = {"x": 0, "y": 1, "t": 2}
H_COMPLEX = 1e-30          # complex step: no subtraction, so any tiny step is exact
H_CENTRAL = 1e-5           # central differences (force-field route), relative step


# --- fields: φ(x, y) with x, y in D; complex-safe ------------------------------------------


@dataclass(frozen=True)
class UniformFlow:
    speed_ratio: float = 1.0
    angle: float = 0.0      # deg

    def __call__(self, x, y):
        a = math.radians(self.angle)
        z = 0.0 * x + 0.0 * y
        return z + self.speed_ratio * math.cos(a), z + self.speed_ratio * math.sin(a)

    def config(self):
        return {"model": "uniform", "speed_ratio": self.speed_ratio, "angle": self.angle}


@dataclass(frozen=True)
class ShearFlow:
    """The paper's Flow A: φx = 1 − y/a, φy = 0."""

    distance: float

    def __call__(self, x, y):
        return 1.0 - y / self.distance + 0.0 * x, 0.0 * x + 0.0 * y

    def config(self):
        return {"model": "shear", "distance": self.distance}


@dataclass(frozen=True)
class SinkFlow:
    """The paper's Flow B: φx = Q(a − x)/r², φy = −Q y / r², r² = (x − a)² + y²."""

    strength: float
    distance: float

    def __call__(self, x, y):
        r2 = (x - self.distance) ** 2 + y**2
        return self.strength * (self.distance - x) / r2, -self.strength * y / r2

    def config(self):
        return {"model": "sink", "strength": self.strength, "distance": self.distance}


@dataclass(frozen=True)
class GaussianWakeFlow:
    """g = k2 √(CD/xs) exp(−k3 y²/b²), b² = k1² CD xs, xs = x − x_v; φ = (1 − g, −y g/(2 xs))."""

    drag_coefficient: float = 1.2
    virtual_origin: float = 0.0
    k1: float = 0.25
    k2: float = 1.0
    k3: float = math.log(2.0)

    def __call__(self, x, y):
        xs = x - self.virtual_origin
        b2 = self.k1**2 * self.drag_coefficient * xs
        g = self.k2 * np.sqrt(self.drag_coefficient / xs) * np.exp(-self.k3 * y * y / b2)
        return 1.0 - g, -0.5 * y * g / xs

    def config(self):
        return {"model": "gaussian-wake", "drag_coefficient": self.drag_coefficient,
                "virtual_origin": self.virtual_origin, "k1": self.k1, "k2": self.k2,
                "k3": self.k3}


# --- sections ------------------------------------------------------------------------------


@dataclass(frozen=True)
class PolynomialSection:
    """CD, CL, CM as polynomials in α [rad] (coefficients lowest order first, degree ≤ 3),
    written out as a table for the package (its cubic spline reproduces a cubic exactly)."""

    cd: tuple = (1.2,)
    cl: tuple = (0.0,)
    cm: tuple = (0.0,)
    half_range: float = 60.0     # deg: the table spans ±half_range
    step: float = 2.0            # deg

    def __call__(self, alpha):
        def p(c):
            out = 0.0 * alpha
            for ck in reversed(c):
                out = out * alpha + ck
            return out
        return p(self.cd), p(self.cl), p(self.cm)

    @property
    def is_circular(self):
        return len(self.cd) == 1 and not any(self.cl) and not any(self.cm)

    def table_angles(self):
        n = int(round(2 * self.half_range / self.step))
        return np.linspace(-self.half_range, self.half_range, n + 1)

    def write_table(self, path):
        a = self.table_angles()
        cd, cl, cm = (np.broadcast_to(c, a.shape) for c in self(np.radians(a)))
        if np.any(cd <= 0):
            raise ValueError("drag must be positive over the table")
        rows = ["alpha [deg],cd,cl,cm"]
        rows += [f"{ai:.17g},{di:.17g},{li:.17g},{mi:.17g}"
                 for ai, di, li, mi in zip(a, cd, cl, cm, strict=True)]
        path.write_text("\n".join(rows) + "\n")
        return path


# --- force-field data ------------------------------------------------------------------------


@dataclass(frozen=True)
class ForceData:
    """F̂(x, y) = F / (½ρ V0² b) in free-stream axes, an analytic function sampled on a grid
    and read back through the package's field reader (the data the route is given)."""

    cd0: float = 1.0
    cd1: float = 0.3
    cl1: float = 0.4
    width: float = 1.2
    decay: float = 15.0
    x_grid: tuple = (2.0, 62.0, 151)
    y_grid: tuple = (-6.0, 6.0, 61)

    def analytic(self, x, y):
        e = np.exp(-(y / self.width) ** 2) * np.exp(-x / self.decay)
        return self.cd0 - self.cd1 * e, -self.cl1 * (y / self.width) * e

    def write(self, path):
        import xarray as xr

        x = np.linspace(*self.x_grid[:2], int(self.x_grid[2]))
        y = np.linspace(*self.y_grid[:2], int(self.y_grid[2]))
        gx, gy = np.meshgrid(x, y)
        fx, fy = self.analytic(gx, gy)
        ds = xr.Dataset(
            {"drag_coefficient": (("y", "x"), fx, {"units": "1"}),
             "lift_coefficient": (("y", "x"), fy, {"units": "1"})},
            coords={"x": ("x", x, {"units": "1", "axis": "X"}),
                    "y": ("y", y, {"units": "1", "axis": "Y"})},
            attrs={"title": "reference force-field data"})
        ds.to_netcdf(path, engine="netcdf4")
        return path


def open_force_data(path):
    """The interpolated F̂ of a force-field file (read as the package reads its input)."""
    import wakeflutter

    interp = wakeflutter.open_field(path, u_variable="drag_coefficient",
                                    v_variable="lift_coefficient", length_unit="D",
                                    check=False)

    def evaluate(x, y, gradient=False):
        f = interp.evaluate(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        if gradient:
            return (np.array([f["phi_x"], f["phi_y"]]),
                    np.array([[f["dphi_x_dx"], f["dphi_x_dy"]], [f["dphi_y_dx"], f["dphi_y_dy"]]]))
        return f["phi_x"], f["phi_y"]

    return evaluate


# --- the model -------------------------------------------------------------------------------


@dataclass
class Model:
    """One section at rest position (x0, y0) [D]."""

    x0: float
    y0: float
    field: object
    section: PolynomialSection = field(default_factory=PolynomialSection)
    dofs: str = "xy"
    density: float = 1.225
    diameter: float = 0.03       # b [m], also D for the analytic fields
    mass: float = 2.0
    frequencies: tuple = (1.0, 1.2)
    damping_ratios: tuple = (0.01, 0.01)
    axis_angle: float = 0.0      # deg
    inertia: float = 5e-4
    torsion_frequency: float = 2.0
    torsion_damping_ratio: float = 0.01
    orientation: float = 0.0     # deg
    rotation_radius: float = 0.0
    speed_max: float = 100.0
    static_equilibrium: bool = False
    route: str = "velocity-field"
    force_data: object = None    # ForceData on the force-field route
    force_evaluate: object = None

    # -- structure (Eqs. 31–32, principal axes) --
    @property
    def index(self):
        return [DOF_INDEX[d] for d in self.dofs]

    def matrices(self):
        n = len(self.dofs)
        m, c, k = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
        trans = [i for i, d in enumerate(self.dofs) if d in "xy"]
        if len(trans) == 2:
            g = math.radians(self.axis_angle)
            e = [np.array([math.cos(g), math.sin(g)]), np.array([-math.sin(g), math.cos(g)])]
            for f, z, ei in zip(self.frequencies, self.damping_ratios, e, strict=False):
                w = 2 * math.pi * f
                k[np.ix_(trans, trans)] += self.mass * w * w * np.outer(ei, ei)
                c[np.ix_(trans, trans)] += 2 * self.mass * z * w * np.outer(ei, ei)
            m[np.ix_(trans, trans)] = self.mass * np.eye(2)
        elif len(trans) == 1:
            w = 2 * math.pi * self.frequencies[0]
            i = trans[0]
            m[i, i], c[i, i], k[i, i] = (self.mass, 2 * self.mass * self.damping_ratios[0] * w,
                                         self.mass * w * w)
        if "t" in self.dofs:
            i = self.dofs.index("t")
            w = 2 * math.pi * self.torsion_frequency
            m[i, i] = self.inertia
            c[i, i] = 2 * self.inertia * self.torsion_damping_ratio * w
            k[i, i] = self.inertia * w * w
        return m, c, k

    # -- nonlinear forces --
    def forces_full(self, q, qd, speed):
        """(Fx, Fy, M) [N m-1, N m m-1] for full states q = (u, v, θ), q̇ of shape (..., 3)
        and speeds V0 of shape (...); complex-safe on the velocity-field route."""
        d = self.diameter
        speed = np.asarray(speed)
        x = self.x0 + q[..., 0] / d
        y = self.y0 + q[..., 1] / d
        px, py = self.field(x, y)
        wx = speed * px - qd[..., 0]
        wy = speed * py - qd[..., 1]
        w2 = wx * wx + wy * wy
        w = np.sqrt(w2)
        beta = np.arctan(wy / wx)         # Wx > 0 wherever the flow is not reversed
        kq = 0.5 * self.density * d
        if self.route == "force-field":
            fhx, fhy = self.force_evaluate(x, y)
            delta = beta - np.arctan(py / px)
            scale = kq * w2 / (px * px + py * py)
            c, s = np.cos(delta), np.sin(delta)
            fx = scale * (c * fhx - s * fhy)
            fy = scale * (s * fhx + c * fhy)
            return np.stack([fx, fy, 0.0 * fx], axis=-1)
        alpha = (math.radians(self.orientation) + q[..., 2] - beta
                 - self.rotation_radius * qd[..., 2] / w)
        cd, cl, cm = self.section(alpha)
        fx = kq * w * (cd * wx - cl * wy)
        fy = kq * w * (cd * wy + cl * wx)
        mz = kq * d * w2 * cm + 0.0 * fx
        return np.stack([fx, fy, mz], axis=-1)

    def angle_of_attack(self, q, speed):
        """α [rad] at rest (q̇ = 0) in the displaced state q (full, shape (..., 3))."""
        x = self.x0 + q[..., 0] / self.diameter
        y = self.y0 + q[..., 1] / self.diameter
        px, py = self.field(x, y)
        return math.radians(self.orientation) + q[..., 2] - np.arctan(py / px)

    def _full(self, qs):
        out = np.zeros(qs.shape[:-1] + (3,), dtype=qs.dtype)
        out[..., self.index] = qs
        return out

    def forces(self, qs, qds, speed):
        """Forces on the model's DOFs for DOF-vectors qs, q̇s of shape (..., n)."""
        return self.forces_full(self._full(qs), self._full(qds), speed)[..., self.index]

    def scales(self, qs, speed):
        """Step scales per DOF: D (translations) or 1 rad, and V0 D (rates)."""
        n = len(self.dofs)
        sq = np.array([self.diameter if dd in "xy" else 1.0 for dd in self.dofs])
        return np.broadcast_to(sq, qs.shape[:-1] + (n,)), \
            np.asarray(speed)[..., None] * np.ones(n) * np.where(
                np.array([dd in "xy" for dd in self.dofs]), 1.0, 1.0 / self.diameter)

    def jacobians(self, qs, speed, rates=True):
        """∂F/∂q and ∂F/∂q̇ (None unless ``rates``) at (qs, 0) for speeds of shape (N,) and
        qs of shape (N, n)."""
        n = len(self.dofs)
        qs = np.asarray(qs, dtype=float)
        speed = np.asarray(speed, dtype=float)
        sq, sr = self.scales(qs, speed)
        zero = np.zeros_like(qs)
        eye = np.eye(n)
        if self.route == "force-field":
            jq = np.empty(qs.shape + (n,))
            jr = np.empty(qs.shape + (n,)) if rates else None
            for j in range(n):
                hq = H_CENTRAL * sq[..., j:j + 1] * eye[j]
                jq[..., j] = ((self.forces(qs + hq, zero, speed)
                               - self.forces(qs - hq, zero, speed))
                              / (2 * H_CENTRAL * sq[..., j:j + 1]))
                if rates:
                    hr = H_CENTRAL * sr[..., j:j + 1] * eye[j]
                    jr[..., j] = ((self.forces(qs, zero + hr, speed)
                                   - self.forces(qs, zero - hr, speed))
                                  / (2 * H_CENTRAL * sr[..., j:j + 1]))
            return jq, jr
        # all perturbations in one batched call: shape (n or 2n, N, n)
        dq = 1j * H_COMPLEX * sq[None] * eye[:, None, :]
        dr = np.zeros((n,) + qs.shape)
        if rates:
            dq = np.concatenate([dq, np.zeros((n,) + qs.shape)], axis=0)
            dr = np.concatenate([dr, 1j * H_COMPLEX * sr[None] * eye[:, None, :]], axis=0)
        f = self.forces(qs[None] + dq, zero[None] + dr, speed[None])
        jq = np.moveaxis(f[:n].imag / (H_COMPLEX * np.moveaxis(sq, -1, 0)[:, :, None]), 0, -1)
        if not rates:
            return jq, None
        jr = np.moveaxis(f[n:].imag / (H_COMPLEX * np.moveaxis(sr, -1, 0)[:, :, None]), 0, -1)
        return jq, jr

    # -- static equilibrium --
    def newton(self, speed, q_start, max_iter=80):
        """Solve K q = F(q, 0; V0) from q_start; None when it does not converge near it."""
        _, _, k = self.matrices()
        q = np.array(q_start, dtype=float)
        v = np.array([speed])
        scale = np.array([self.diameter if d in "xy" else 1.0 for d in self.dofs])
        for _ in range(max_iter):
            if self.route == "force-field":
                # at rest (8.1) is F = ½ρb V0² F̂(x0 + u/D, y0 + v/D) exactly (|W| = V0|φ|,
                # β = β0): one data evaluation gives the load and Newton's Jacobian
                full = self._full(q)
                val, grad = self.force_evaluate(self.x0 + full[0] / self.diameter,
                                                self.y0 + full[1] / self.diameter,
                                                gradient=True)
                kv2 = 0.5 * self.density * self.diameter * speed**2
                ffull = np.zeros(3)
                ffull[:2] = kv2 * val
                jfull = np.zeros((3, 3))
                jfull[:2, :2] = kv2 * grad / self.diameter
                f = ffull[self.index]
                jq = jfull[np.ix_(self.index, self.index)][None]
            else:
                f = self.forces(q[None], np.zeros((1, q.size)), v)[0]
                jq, _ = self.jacobians(q[None], v, rates=False)
            g = k @ q - f
            try:
                step = np.linalg.solve(k - jq[0], -g)
            except np.linalg.LinAlgError:
                return None
            if not np.all(np.isfinite(step)):
                return None
            q = q + step
            tol = 1e-12 * np.maximum(scale, np.abs(q))
            if np.all(np.abs(step) <= tol):
                # a converged point that is far from the start belongs to another branch
                far = np.abs(q - q_start) > 0.5 * np.maximum(scale, np.abs(q_start))
                return None if np.any(far) else q
        return None

    def alpha_range(self, qs, speeds):
        """Angles of attack [deg] along a branch (velocity route)."""
        return np.degrees(self.angle_of_attack(self._full(qs), speeds))

    # -- stability --
    def eigenvalues(self, qs, speeds):
        m, c, k = self.matrices()
        n = len(self.dofs)
        jq, jr = self.jacobians(qs, speeds)
        minv = np.linalg.inv(m)
        a = np.zeros(qs.shape[:-1] + (2 * n, 2 * n))
        a[..., :n, n:] = np.eye(n)
        a[..., n:, :n] = -minv @ (k - jq)
        a[..., n:, n:] = -minv @ (c - jr)
        if not np.all(np.isfinite(a)):
            raise NoData("the flow or force data are undefined along the branch")
        return np.linalg.eigvals(a)


class NoData(Exception):
    """The reference met a position without flow or force data."""


@dataclass
class Onset:
    critical_speed: float | None   # None: stable up to speed_max
    kind: str                      # flutter | galloping | divergence | stable
    frequency: float | None        # Hz at onset (0 for divergence)
    state: np.ndarray | None = None       # equilibrium at the last stable speed
    branch: tuple = ()                    # (speeds, states) of the scan up to the onset


def _state_at(model: Model, speed, q_guess):
    if not model.static_equilibrium:
        return np.zeros(len(model.dofs))
    return model.newton(speed, q_guess)


def _unstable(model, speed, q_guess):
    """(unstable?, equilibrium or None, eigenvalues or None) at one speed."""
    q = _state_at(model, speed, q_guess)
    if q is None:
        return True, None, None
    lam = model.eigenvalues(q[None], np.array([speed]))[0]
    return bool(lam.real.max() > 0), q, lam


def onset(model: Model, num: int = 600, rtol: float = 1e-10) -> Onset:
    """First speed in (0, speed_max] with a growing eigenvalue or no equilibrium.

    A scan of ``num`` speeds (the static branch continued from q = 0 with a secant
    predictor), then bisection to ``rtol`` relative between the last stable and the first
    unstable speed.
    """
    n = len(model.dofs)
    speeds = model.speed_max * np.arange(1, num + 1) / num
    if model.static_equilibrium:
        states = np.full((num, n), np.nan)
        prev = [np.zeros(n), np.zeros(n)]
        prev_v = [0.0, 0.0]
        for i, v in enumerate(speeds):
            if i >= 1:
                guess = prev[1] + (prev[1] - prev[0]) * (v - prev_v[1]) / (prev_v[1] - prev_v[0])
            else:
                guess = np.zeros(n)
            q = model.newton(v, guess)
            if q is None and i >= 1:
                q = model.newton(v, prev[1])
            if q is None:
                break
            states[i] = q
            prev, prev_v = [prev[1], q], [prev_v[1], v]
    else:
        states = np.zeros((num, n))
    ok = np.all(np.isfinite(states), axis=-1)
    growth = np.full(num, np.inf)
    if ok.any():
        lam = model.eigenvalues(states[ok], speeds[ok])
        growth[ok] = lam.real.max(axis=-1)
    bad = np.flatnonzero(growth > 0)
    if bad.size == 0:
        return Onset(None, "stable", None, states[-1], (speeds, states))
    i = int(bad[0])
    lo, q_lo = (0.0, np.zeros(n)) if i == 0 else (speeds[i - 1], states[i - 1])
    hi = speeds[i]
    hi_q, hi_lam = (states[i], None) if ok[i] else (None, None)
    if ok[i]:
        hi_lam = model.eigenvalues(states[i][None], np.array([hi]))[0]
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        unstable, q, lam = _unstable(model, mid, q_lo)
        if unstable:
            hi, hi_q, hi_lam = mid, q, lam
        else:
            lo, q_lo = mid, q
    if hi_q is None:
        kind, freq = "divergence", 0.0
    else:
        j = int(np.argmax(hi_lam.real))
        wi = abs(hi_lam[j].imag)
        if wi <= 1e-9 * max(abs(hi_lam[j]), 1.0):
            kind, freq = "divergence", 0.0
        else:
            kind = "galloping" if model.dofs in ("x", "y") else "flutter"
            freq = wi / (2 * math.pi)
    return Onset(0.5 * (lo + hi), kind, freq, q_lo,
                 (speeds[:i], states[:i]))


# --- the same case for the package -------------------------------------------------------------


def case_mapping(model: Model, folder) -> dict:
    """The package's case (a mapping, files written to ``folder``) for this model."""
    from pathlib import Path

    folder = Path(folder)
    cond = {
        "diameter": model.diameter, "mass": model.mass,
        "frequencies": list(model.frequencies), "damping_ratios": list(model.damping_ratios),
        "axis_angle": model.axis_angle, "degrees_of_freedom": model.dofs,
        "orientation": model.orientation,
    }
    # only the keys in effect (the package refuses the others; the reference reads them
    # neither: one translation takes frequencies[0], damping_ratios[0] along its own axis,
    # and a circle of constant drag is the same at every orientation)
    ntrans = sum(d in "xy" for d in model.dofs)
    if ntrans < 2:
        del cond["axis_angle"]
        cond["frequencies"] = cond["frequencies"][:1]
        cond["damping_ratios"] = cond["damping_ratios"][:1]
    if ntrans == 0:
        del cond["damping_ratios"]
    if model.section.is_circular or model.route == "force-field":
        del cond["orientation"]
    if "t" in model.dofs:
        cond.update(inertia=model.inertia, torsion_frequency=model.torsion_frequency,
                    torsion_damping_ratio=model.torsion_damping_ratio,
                    rotation_radius=model.rotation_radius)
    if model.route == "force-field":
        pass        # the force data give the forces: the case gives no section
    elif model.section.is_circular:
        cond["drag_coefficient"] = float(model.section.cd[0])
    else:
        path = folder / f"table_{id(model)}.csv"
        model.section.write_table(path)
        cond["coefficients"] = str(path.resolve())
    out = {"fluid": {"density": model.density}, "conductor": cond,
           "field": model.field.config(),
           "map": {"speed_max": model.speed_max,
                   "static_equilibrium": model.static_equilibrium}}
    if model.route == "force-field":
        path = folder / f"forces_{id(model)}.nc"
        if not path.exists():
            model.force_data.write(path)
        out["map"].update(route="force-field", force_field=str(path.resolve()),
                          force_frame="free-stream")
    return out


def attach_forces(model: Model, folder) -> Model:
    """Write the model's force data and read it back as the route's F̂ (input data)."""
    from pathlib import Path

    path = Path(folder) / f"forces_{id(model)}.nc"
    model.force_data.write(path)
    model.force_evaluate = open_force_data(path)
    return model
