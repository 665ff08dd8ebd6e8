"""The second-order certificate (core/certified_similar.py, docs/theory.md §14).

References are independent of the bound under test: the eigenvalues of A(V0 + s) by
numpy.linalg.eigvals (at random s, and at 300 speeds over each certified interval).
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from wakeflutter.core import certified, certified_similar

from .test_certified_backward import _dense_max_growth, _random_state


def _strong_state(seed: int, n: int):
    """A(V) of a random n-DOF system with strong aerodynamic coupling (Cv, Kv ten and twenty
    times those of _random_state): the remainder R matters here (without it the inclusion
    fails for ~3 % of draws at s past half the Neumann limit)."""
    rng = np.random.default_rng(seed)
    q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    mass = q @ np.diag(rng.uniform(0.5, 2.0, n)) @ q.T
    k0 = np.diag((2 * np.pi * rng.uniform(0.5, 3.0, n))**2)
    cv = 0.1 * rng.standard_normal((n, n))
    kv = 1.0 * rng.standard_normal((n, n))
    return certified.state_polynomial(np.linalg.inv(mass), 0.05 * np.eye(n), cv[None], k0,
                                      kv[None])


def _in_union(lam, centre, radius):
    """Whether every eigenvalue lies in some disc (a relative slack of 1e-12 of max |λ|
    for the eigenvalues' own rounding)."""
    slack = 1e-12 * np.abs(lam).max()
    d = np.abs(lam[:, None] - centre[None, :]) - radius[None, :]
    return bool((d.min(axis=1) <= slack).all())


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 10**6), v0=st.floats(0.0, 20.0), frac=st.floats(0.0, 1.0),
       n=st.sampled_from([2, 3, 4]), strong=st.booleans(), products=st.booleans())
def test_every_eigenvalue_lies_in_the_transformed_discs(seed, v0, frac, n, strong, products):
    # the inclusion itself, at s up to the largest step with a convergent Neumann series
    # (with the products C2, C3, C4, or with the O(m²) bounds on their moduli)
    state = (_strong_state if strong else _random_state)(seed, n)
    speed = np.array([v0])
    sim = certified_similar.expand_similar(state, speed, np.array([40.0]), products)
    pmax = (sim.p1 + sim.p2).sum(axis=2).max()
    top = min(40.0, 0.99 / max(pmax, 1e-300), 0.99 / max(np.sqrt(pmax), 1e-300))
    s = np.array([frac * top])
    centre, radius = certified_similar.discs(sim, s)
    if not np.isfinite(radius).all():
        return
    lam = np.linalg.eigvals(state.at(speed + s)[0])
    assert _in_union(lam, centre[0], radius[0])


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), v0=st.floats(0.0, 20.0), strong=st.booleans(),
       products=st.booleans())
def test_similar_step_holds_against_dense_eigenvalues(seed, v0, strong, products):
    state = (_strong_state if strong else _random_state)(seed, 3)
    speed = np.array([v0])
    sim = certified_similar.expand_similar(state, speed, np.array([30.0]), products)
    h = certified_similar.similar_step(sim, np.array([30.0]))[0]
    if h > 0:
        assert _dense_max_growth(state, v0, v0 + h) < 0


def test_similar_step_is_not_vacuous_and_stops_before_a_crossing():
    # a random system stable at V0 with a crossing ahead: a step is certified, it ends
    # before the first speed where a dense scan sees growth
    for seed in range(200):
        state = _random_state(seed)
        grid = np.linspace(0.0, 30.0, 3001)
        g = np.linalg.eigvals(state.a0[0] + grid[:, None, None] * (
            state.a1[0] + grid[:, None, None] * state.a2[0])).real.max(axis=1)
        if g[0] < 0 and (g > 0).any():
            break
    crossing = grid[np.argmax(g > 0)]
    sim = certified_similar.expand_similar(state, np.array([0.0]), np.array([30.0]))
    h = certified_similar.similar_step(sim, np.array([30.0]))[0]
    assert 0 < h < crossing
    # and a longer step than 1 % of the way
    assert h > 0.01 * crossing
    ex = certified.expand(state, np.array([0.0]), np.array([30.0]))
    assert certified.certified_step(ex, np.array([30.0]))[0] < crossing
