"""Delay differential equations M q̈ = f(q, q̇, q(t − τ_1), …) by fixed-step RK4 with a
history buffer (docs/theory.md §17, §18)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ComputationError


def hermite(t, q, dq, t_new):
    """Cubic Hermite interpolation of samples q, q̇ at times t, evaluated at t_new."""
    i = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, t.size - 2)
    h = t[i + 1] - t[i]
    f = (t_new - t[i]) / h
    return ((2 * f**3 - 3 * f**2 + 1) * q[i] + (f**3 - 2 * f**2 + f) * h * dq[i]
            + (-2 * f**3 + 3 * f**2) * q[i + 1] + (f**3 - f**2) * h * dq[i + 1])


def integrate_delayed(acceleration, q0, dq0, h: float, steps: int, delays, history,
                      stop=None):
    """RK4 steps of q̈ = ``acceleration(q, q̇, past)`` with ``past`` the list of q(t − τ_k).

    ``delays`` τ_k [s] are 0 (the stage's own q) or at least ``h``, so every delayed stage
    time lies before the step being taken: q there is the cubic Hermite interpolation of
    the stored q, q̇ (fourth order, like the steps), and ``history(t)`` for t ≤ 0.
    ``stop(t, q, q̇)``, if given, is called before every step and after the last (it
    may raise to end the integration). Returns the stored q, q̇, shape (steps + 1, n).
    """
    for tau in delays:
        if 0 < tau < h * (1 - 1e-12):
            raise ComputationError(f"time step {h:g} s larger than the delay {tau:g} s")
    n = np.size(q0)
    q = np.empty((steps + 1, n))
    dq = np.empty((steps + 1, n))
    q[0], dq[0] = q0, dq0

    def past_at(t, stage_q):
        out = []
        for tau in delays:
            if tau == 0:
                out.append(stage_q)
                continue
            p = (t - tau) / h
            if abs(p - round(p)) < 1e-9 * max(1.0, abs(p)):
                # on a stored step to rounding (τ a multiple of h): take that sample; a
                # fraction of 1e-16 past it would weigh in q[j + 1], not yet computed
                p = float(round(p))
            if p <= 0:
                out.append(history(t - tau))
                continue
            j = min(int(math.floor(p)), steps - 1)
            f = p - j
            if f == 0:
                out.append(q[j])
                continue
            out.append((2 * f**3 - 3 * f**2 + 1) * q[j] + (f**3 - 2 * f**2 + f) * h * dq[j]
                       + (-2 * f**3 + 3 * f**2) * q[j + 1] + (f**3 - f**2) * h * dq[j + 1])
        return out

    for i in range(steps):
        t, qa, va = i * h, q[i], dq[i]
        if stop is not None:
            stop(t, qa, va)
        k1q, k1v = va, acceleration(qa, va, past_at(t, qa))
        q2, v2 = qa + 0.5 * h * k1q, va + 0.5 * h * k1v
        k2q, k2v = v2, acceleration(q2, v2, past_at(t + 0.5 * h, q2))
        q3, v3 = qa + 0.5 * h * k2q, va + 0.5 * h * k2v
        k3q, k3v = v3, acceleration(q3, v3, past_at(t + 0.5 * h, q3))
        q4, v4 = qa + h * k3q, va + h * k3v
        k4q, k4v = v4, acceleration(q4, v4, past_at(t + h, q4))
        q[i + 1] = qa + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        dq[i + 1] = va + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if not np.all(np.isfinite(q[i + 1])):
            raise ComputationError(f"time integration diverged at t = {t:g} s")
    if stop is not None:
        stop(steps * h, q[steps], dq[steps])
    return q, dq
