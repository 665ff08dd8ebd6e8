"""Screening and linearising the flow at positions: what every evaluator shares."""

from __future__ import annotations

import functools
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ..core import aero, stability
from ..core.sections import Section, Tabulated
from ..model import Model
from .reasons import REVERSED_FLOW_LIMIT, NoData


class Linearised(NamedTuple):
    """A batch linearised: the assembled system, the no-data reason of each position,
    the linearised aerodynamics and the flow it was linearised in (of a span: per strip,
    flattened)."""

    system: stability.SystemMatrices
    reason: np.ndarray
    lin: aero.LinearAero
    flow: dict


def screen_flow(model: Model, flow: dict, twist=0.0):
    """No-data reasons of evaluated flows, and the flows with those entries made harmless.

    ``twist`` [rad] is the static rotation added to the section's orientation θ0 (the
    angle of attack checked against a coefficient table is θ0 + twist − β). Returns
    ``reason`` (int8, :class:`NoData`) and a copy of ``flow`` with a uniform stream wherever
    the reason is not ``NoData.NONE`` (so that linearising never warns).
    """
    shape = np.shape(flow["phi_x"])
    reason = np.zeros(shape, dtype=np.int8)
    finite = np.ones(shape, dtype=bool)
    for k in flow:
        finite &= np.isfinite(flow[k])
    reason[~finite] = NoData.OUTSIDE
    with np.errstate(invalid="ignore"):
        reversed_ = finite & (np.asarray(flow["phi_x"]) <= REVERSED_FLOW_LIMIT)
    reason[reversed_] = NoData.REVERSED
    ok = reason == NoData.NONE
    if isinstance(model.section, Tabulated) and not model.section.periodic \
            and not model.section.extrapolate and model.route != "force-field":
        lo, hi = model.section.range_rad
        with np.errstate(invalid="ignore"):
            alpha = model.orientation + twist - np.arctan2(flow["phi_y"], flow["phi_x"])
        out_of_table = ok & ((alpha < lo) | (alpha > hi))
        reason[out_of_table] = NoData.TABLE
        ok &= ~out_of_table
    safe = {k: np.where(ok, v, 1.0 if k == "phi_x" else 0.0) for k, v in flow.items()}
    return reason, safe


def linearise_model(model: Model, flow, x, y, twist=0.0, extrapolate: bool = False):
    """The linearised aerodynamics of the model's route at positions (x, y) [D].

    ``twist`` [rad] (scalar or per position) is a static rotation added to the section's
    orientation θ0: the linearisation about a twisted equilibrium. ``extrapolate`` lets a
    coefficient table be evaluated beyond its range (Newton trial iterates only).
    """
    if model.route == "force-field":
        return aero.linearise_force_field(flow, model.forces.evaluate(x, y),
                                          wake_diameter=model.wake_diameter,
                                          frame=model.force_frame)
    section = extrapolating(model.section) if extrapolate else model.section
    lin = aero.linearise(flow, section, diameter=model.conductor_diameter,
                         wake_diameter=model.wake_diameter,
                         orientation=model.orientation + np.asarray(twist, dtype=float),
                         rotation_radius=model.rotation_radius)
    if model.wake_lift is None:
        return lin
    # the wake lift moves and turns with the relative velocity like force-field data
    lift = aero.linearise_force_field(flow, model.wake_lift.evaluate(x, y),
                                      wake_diameter=model.wake_diameter, frame="free-stream")
    return aero.add_linear(lin, lift)


@functools.lru_cache(maxsize=16)
def extrapolating(section: Section) -> Section:
    """The section with its table extrapolated beyond its range (itself if not a table)."""
    if isinstance(section, Tabulated) and not section.periodic and not section.extrapolate:
        return replace(section, extrapolate=True)
    return section


def repeated_system(system, count: int) -> stability.SystemMatrices:
    """One position's system repeated ``count`` times (one Newton start per row)."""
    def rep(a):
        a = np.asarray(a)
        return np.repeat(a[:1], count, axis=0) if a.ndim == 3 else a

    return stability.SystemMatrices(system.mass, rep(system.damping0),
                                    rep(system.damping_per_speed), rep(system.stiffness0),
                                    rep(system.stiffness_per_speed2))


def least_stable_mode(system, speed):
    """The least stable root of one position's system at ``speed`` (of a pair, +ω) and its
    real state vector [q, q̇], scaled so that its largest displacement entry is 1."""
    n = system.mass.shape[0]
    c, k = system.at_speed(np.array([float(speed)]))
    lam, vec = np.linalg.eig(stability.state_matrix(system.mass, c.reshape(n, n),
                                                    k.reshape(n, n)))
    i = int(np.argmax(lam.real + 1e-9 * (lam.imag > 0)))
    mode = vec[:, i]
    return lam[i], np.real(mode / mode[np.argmax(np.abs(mode[:n]))])
