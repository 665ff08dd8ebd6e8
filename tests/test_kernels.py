"""The compiled stability kernel against the numpy reference path, and against brute force.

The kernel (core/kernels.py) is a second implementation of the same exact algorithm, so
on any batch both must return the same kinds, the same NaN pattern and the same speeds
and frequencies to rounding. The batches are random systems, not only wake positions:
damped and undamped axes, systems unstable from V0 -> 0+, stable ones, 2 and 3 DOFs.
The independent check (an eigenvalue scan + brentq) is in test_stability_engine.py, which
runs through the kernel by default; one case here repeats it directly.
"""

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from wakeflutter.core import kernels, kernels_n2, stability

from .helpers import reference_critical_speed, single

pytestmark = pytest.mark.skipif(not kernels.HAVE_NUMBA, reason="numba not installed")

# Tolerances are the accuracy of the algorithm itself, which both paths share; they
# evaluate the same formulas in a different order, so their coefficients differ by
# rounding and their roots by the root's sensitivity to it. Measured against a brentq on
# the eigenvalues (seed 0, 400 random systems each): two DOFs, both paths within 1.6e-12
# of it, apart by at most 2.0e-12; three DOFs (Newton on p(iω̂, t) = 0 from the a_k(t),
# whose rounding floor is ~1e-12 and, with an undamped axis and strong aerodynamic
# coupling, up to 6e-11 for the reference and 1.8e-11 for the kernel), apart by at most
# 4.3e-11. On wake positions (the maps) the two agree to 1.6e-13 (2 DOFs) and 1e-12
# (3 DOFs); test_kernel_against_brute_force_eigenvalues checks the truth directly.
RTOL = {2: 1e-11, 3: 1e-10}
# the onset frequency is ω̂(t) at the onset: a difference in t is amplified by the slope of
# the locus, measured up to 25× (2.5e-11 for a 1e-12 difference in t) on these batches
FREQ_RTOL = 1e-9


def random_systems(rng, n, size, undamped_axis=False, aero_scale=1.0):
    """Random M, C0, Cv, K0, Kv: a damped (or partly undamped) structure with random
    modal frequencies and axes, and random aerodynamic matrices of a given size."""
    mass = np.diag(rng.uniform(0.5, 2.0, n))
    q, _ = np.linalg.qr(rng.normal(size=(size, n, n)))
    w = 2 * np.pi * rng.uniform(0.5, 3.0, (size, n))
    zeta = rng.uniform(0.001, 0.05, (size, n))
    if undamped_axis:
        zeta[:, 0] = 0.0
    msq = np.sqrt(np.diag(mass))
    k0 = np.einsum("i,nij,nj,nkj,k->nik", msq, q, w**2, q, msq)
    c0 = np.einsum("i,nij,nj,nkj,k->nik", msq, q, 2 * zeta * w, q, msq)
    cv = aero_scale * 0.05 * rng.normal(size=(size, n, n))
    kv = aero_scale * 0.02 * rng.normal(size=(size, n, n))
    return stability.SystemMatrices(mass, c0, cv, k0, kv)


SPEED_MAX, OMEGA = 40.0, 2 * math.pi


def both_paths(system, speed_max=SPEED_MAX, omega=OMEGA, valid=None):
    ref = stability.critical_speed_reference(system, speed_max, omega, valid)
    v, kind, f = kernels.critical_speed(system, speed_max, omega, valid)
    return ref, stability.Onset(v, kind, f)


def onset_condition(system, i, speed):
    """scale / (V |dg/dV|), g = max Re λ of the state matrix, from the eigenvalues: how
    much a rounding-size change of the growth rate moves the onset, relative."""
    sub = single(system.subset([i]))
    h = 1e-6 * speed
    c, k = sub.at_speed(np.array([speed - h, speed + h]))
    lam = np.linalg.eigvals(stability.state_matrix(sub.mass, c, k))
    slope = abs(lam.real.max(axis=-1) @ [-1, 1]) / (2 * h)
    return np.abs(lam).max() / (speed * slope)


def root_sensitivity(system, i, t, kind):
    """Relative forward error of the onset as a root of its polynomial (a0 for
    divergence, the last Hurwitz determinant for flutter) when every coefficient is
    known only to its rounding scale (64 ε times the sum of the absolute values of its
    terms, docs/theory.md §5): Σ_j δc_j t^j / (t |p'(t)|). With an undamped axis the
    coefficients come from cancellation and carry relative errors up to ~1e-8."""
    sub = system.subset([i])
    a = stability.characteristic_polynomial(sub, SPEED_MAX, OMEGA)
    ab = stability.characteristic_polynomial(sub, SPEED_MAX, OMEGA, bound=True)
    last, others = stability.hurwitz_conditions(a)
    last_b, others_b = stability.hurwitz_conditions(ab, bound=True)
    c, cb = (others[0], others_b[0]) if kind == stability.DIVERGENCE else (last, last_b)
    c, cb = c[:, 0], 64 * np.finfo(float).eps * cb[:, 0]
    powers = t ** np.arange(c.size)
    slope = abs(np.polynomial.polynomial.polyval(t, np.polynomial.polynomial.polyder(c)))
    return float(cb @ powers / (t * slope))


def locus_difference(system, i, ref, ker):
    """|ω̂(t_ker) − ω̂(t_ref)| / ω̂(t_ref) of the reference's polynomial of row i, and the
    relative rounding of ω̂ itself (twice the coefficients' rounding scale over each
    a_k(t) of the odd part, at both points): a frequency difference that the onsets'
    difference explains."""
    sub = system.subset([i])
    a = stability.characteristic_polynomial(sub, SPEED_MAX, OMEGA)
    ab = stability.characteristic_polynomial(sub, SPEED_MAX, OMEGA, bound=True)
    t = np.array([ref.critical_speed[i], ker.critical_speed[i]]) / SPEED_MAX
    kind = np.full(2, ref.instability[i])
    w = stability.onset_frequency(np.repeat(a, 2, axis=-1), t, kind)
    eps = 64 * np.finfo(float).eps
    rounding = 0.0
    for k in range(1, a.shape[0], 2):            # the odd part's coefficients
        val = np.abs(np.polynomial.polynomial.polyval(t, a[k, :, 0]))
        bnd = eps * np.polynomial.polynomial.polyval(t, ab[k, :, 0])
        with np.errstate(invalid="ignore", divide="ignore"):
            rounding += float(np.nanmax(np.where(val > 0, bnd / val, 0.0)))
    return abs(w[1] - w[0]) / w[0], 2 * rounding


def assert_same(ref, ker, n=2, system=None):
    np.testing.assert_array_equal(ker.instability, ref.instability)
    np.testing.assert_array_equal(np.isnan(ker.critical_speed), np.isnan(ref.critical_speed))
    np.testing.assert_array_equal(np.isnan(ker.frequency), np.isnan(ref.frequency))
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(ker.critical_speed - ref.critical_speed) / ref.critical_speed
    slow = np.flatnonzero(rel > RTOL[n])
    for i in slow:
        # a slow crossing (weak aerodynamics on an undamped axis): both paths are only as
        # accurate as the onset is conditioned; 1e3 ε times its condition number (measured:
        # the reference 1.4e-10 and the kernel 1.6e-11 from a brentq on the eigenvalues at
        # a condition number of 1.5e4)
        assert system is not None, f"row {i}: {rel[i]:.3g} relative"
        cond = onset_condition(system, i, ref.critical_speed[i])
        tol = max(1e3 * np.finfo(float).eps * cond,
                  2 * root_sensitivity(system, i, ref.critical_speed[i] / SPEED_MAX,
                                       ref.instability[i]))
        assert rel[i] <= tol, (i, rel[i], cond, tol)
    keep = np.setdiff1d(np.arange(rel.size), slow)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel_f = np.abs(ker.frequency - ref.frequency) / ref.frequency
    for i in keep[rel_f[keep] > FREQ_RTOL]:
        # a steep locus: ω̂(t) = sqrt(a1/a3) (2 DOFs) can amplify the onsets' 1e-12
        # difference in t by ~500 (seed 699 of the CI run: 4.3e-12 in t, 2.1e-9 in f, while
        # the eigenvalues' frequency moves by 1.2e-13 between the two onsets). The
        # difference must then be that of ω̂ of one polynomial at the two onsets, to the
        # rounding of evaluating it (the coefficients' rounding scales, root_sensitivity's)
        assert system is not None, f"row {i}: frequency {rel_f[i]:.3g} relative"
        explained, rounding = locus_difference(system, i, ref, ker)
        assert abs(rel_f[i] - explained) <= rounding, (i, rel_f[i], explained, rounding)


@given(seed=st.integers(0, 2**32 - 1), n=st.sampled_from([2, 3]),
       undamped=st.booleans(), aero_scale=st.sampled_from([0.01, 0.3, 1.0, 3.0]))
@example(seed=699, n=2, undamped=False, aero_scale=0.3)     # the steep locus (CI run)
def test_kernel_matches_reference_on_random_batches(seed, n, undamped, aero_scale):
    rng = np.random.default_rng(seed)
    system = random_systems(rng, n, 64, undamped_axis=undamped, aero_scale=aero_scale)
    ref, ker = both_paths(system)
    assert_same(ref, ker, n, system)


def test_batches_cover_every_outcome():
    # the strategies above do produce stable rows, both kinds, and unstable-from-0+ rows
    rng = np.random.default_rng(0)
    kinds, from_zero = set(), 0
    for n in (2, 3):
        for undamped in (False, True):
            system = random_systems(rng, n, 400, undamped, 1.0)
            ref, ker = both_paths(system)
            assert_same(ref, ker, n, system)
            kinds |= set(ker.instability.tolist())
            from_zero += int(np.sum(ker.critical_speed == 0.0))
    assert {stability.STABLE, stability.FLUTTER, stability.DIVERGENCE} <= kinds
    assert from_zero > 10


def test_invalid_and_non_finite_rows_are_no_data():
    rng = np.random.default_rng(1)
    system = random_systems(rng, 2, 10)
    k0 = system.stiffness0.copy()
    k0[3, 0, 1] = np.nan
    system = stability.SystemMatrices(system.mass, system.damping0,
                                      system.damping_per_speed, k0,
                                      system.stiffness_per_speed2)
    valid = np.ones(10, dtype=bool)
    valid[7] = False
    ref, ker = both_paths(system, valid=valid)
    assert_same(ref, ker)
    assert ker.instability[3] == stability.NO_DATA == ker.instability[7]


def test_shared_matrices_broadcast():
    # structure matrices (n, n) shared by the batch, aerodynamic ones per position
    rng = np.random.default_rng(2)
    s = random_systems(rng, 2, 30)
    shared = stability.SystemMatrices(s.mass, s.damping0[0], s.damping_per_speed,
                                      s.stiffness0[0], s.stiffness_per_speed2)
    ref, ker = both_paths(shared)
    assert_same(ref, ker)


def test_kernel_against_brute_force_eigenvalues():
    # independent reference: eigenvalues of the state matrix on a fine scan + brentq
    rng = np.random.default_rng(3)
    for n in (2, 3):
        system = random_systems(rng, n, 12)
        v, kind, _ = kernels.critical_speed(system, 40.0, 2 * math.pi)
        for i in range(12):
            if v[i] == 0.0:
                continue
            ref = reference_critical_speed(single(system.subset([i])), 40.0, num=3001)
            if np.isnan(ref):
                assert kind[i] == stability.STABLE or v[i] > 0
                continue
            assert v[i] == pytest.approx(ref, rel=1e-8)


def test_switch_forces_the_reference(monkeypatch):
    rng = np.random.default_rng(4)
    system = random_systems(rng, 2, 5)
    called = []
    monkeypatch.setattr(kernels, "critical_speed",
                        lambda *a, **k: called.append(1) or (_ for _ in ()).throw(
                            AssertionError("kernel used")))
    monkeypatch.setenv("WAKEFLUTTER_KERNEL", "0")
    stability.critical_speed(system, 40.0, 2 * math.pi)
    monkeypatch.setenv("WAKEFLUTTER_KERNEL", "1")
    monkeypatch.setattr(stability, "USE_KERNEL", False)
    stability.critical_speed(system, 40.0, 2 * math.pi)
    assert not called


def _unrolled_and_general(system, valid=None):
    fast = kernels.critical_speed(system, SPEED_MAX, OMEGA, valid, unrolled=True)
    loops = kernels.critical_speed(system, SPEED_MAX, OMEGA, valid, unrolled=False)
    return fast, loops


@given(seed=st.integers(0, 2**32 - 1), undamped=st.booleans(),
       aero_scale=st.sampled_from([0.01, 0.3, 1.0, 3.0]), coupled_mass=st.booleans())
def test_unrolled_two_dof_pass_gives_the_general_loops_bits(seed, undamped, aero_scale,
                                                             coupled_mass):
    """The 2-DOF pass (kernels_n2.py, written by scripts/generate_kernels.py from a trace
    of the general loops) performs the same floating-point operations in the same order,
    so speeds, kinds and frequencies are equal bit for bit — also on undamped axes (the
    rows that go back to the general code for their noise drop), with a non-diagonal mass
    matrix (the unrolled entries read every element) and on non-finite rows."""
    rng = np.random.default_rng(seed)
    system = random_systems(rng, 2, 64, undamped_axis=undamped, aero_scale=aero_scale)
    if coupled_mass:
        m = system.mass.copy()
        m[0, 1] = m[1, 0] = 0.3 * np.sqrt(m[0, 0] * m[1, 1])
        system = stability.SystemMatrices(m, system.damping0, system.damping_per_speed,
                                          system.stiffness0, system.stiffness_per_speed2)
    kv = system.stiffness_per_speed2.copy()
    kv[3, 0, 1] = np.inf
    kv[5, 1, 1] = np.nan
    system = stability.SystemMatrices(system.mass, system.damping0,
                                      system.damping_per_speed, system.stiffness0, kv)
    valid = np.ones(64, dtype=bool)
    valid[7] = False
    fast, loops = _unrolled_and_general(system, valid)
    for a, b in zip(fast, loops, strict=True):
        np.testing.assert_array_equal(a, b)
    assert fast[1][3] == fast[1][5] == fast[1][7] == stability.NO_DATA


@given(seed=st.integers(0, 2**32 - 1), undamped=st.booleans(), coupled_mass=st.booleans())
def test_unrolled_coefficients_are_the_general_loops_bits(seed, undamped, coupled_mass):
    """Coefficient level (sensitive to one ulp, unlike the onsets, which Newton often
    brings back to the same double): a_k(t) and Δ3(t) of kernels_n2.form against the
    general _entries/_char_poly/_hurwitz, element by element."""
    rng = np.random.default_rng(seed)
    s = random_systems(rng, 2, 8, undamped_axis=undamped, aero_scale=1.0)
    m = s.mass.copy()
    if coupled_mass:
        m[0, 1] = m[1, 0] = 0.3 * np.sqrt(m[0, 0] * m[1, 1])
    row = 1.0 / (np.diag(m) * OMEGA**2)
    row_s = np.ascontiguousarray(np.stack([row, row * SPEED_MAX**2, row * OMEGA,
                                           row * OMEGA * SPEED_MAX], axis=1))
    mass_s = np.ascontiguousarray(m * row[:, None] * OMEGA**2)
    c0, cv, k0, kv = (np.ascontiguousarray(x) for x in (
        s.damping0, s.damping_per_speed, s.stiffness0, s.stiffness_per_speed2))
    h_w, h_idx = kernels.H_LAST[2]
    for p in range(8):
        e, minor = np.zeros((3, 3, 3, 3)), np.zeros((5, 5))
        a_loops, last_loops, buf = np.zeros((7, 7)), np.zeros(16), np.zeros((2, 16))
        kernels._entries(e, 2, mass_s, row_s, c0, cv, k0, kv, p, False)
        kernels._char_poly(e, 2, -1.0, minor, a_loops)
        length = kernels._hurwitz(a_loops, 4, h_w, h_idx, False, last_loops, buf)
        a_fast, last_fast = np.zeros((7, 7)), np.zeros(16)
        assert kernels_n2.form(mass_s, row_s, c0, cv, k0, kv, p, a_fast, last_fast)
        assert length == kernels_n2.HURWITZ_LENGTH
        np.testing.assert_array_equal(a_fast[:5, :5], a_loops[:5, :5])
        np.testing.assert_array_equal(last_fast[:length], last_loops[:length])


def test_unrolled_pass_is_generated_from_the_current_script():
    """kernels_n2.py is the output of scripts/generate_kernels.py as it stands."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "generate_kernels.py"
    spec = importlib.util.spec_from_file_location("generate_kernels", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.TARGET.read_text(encoding="utf-8") == module.module()


@given(c0=st.floats(-2, 2), c2=st.floats(-4, 4), c4=st.floats(-3, 3),
       near=st.sampled_from([0.0, 1e-12, 1e-8, 1e-6]))
def test_even_quartic_shortcut_only_skips_positive_polynomials(c0, c2, c4, near):
    """_quadratic_in_t2_positive(c0, c2, c4) true ⇒ c0 + c2 t² + c4 t⁴ > 0 on [0, 1]
    (checked on 20 001 points, an independent brute force) and the Bernstein search it
    replaces finds no root. ``near`` lifts the polynomial to just above a double root at
    the vertex, where the margin must decline."""
    from wakeflutter.core.kernel_roots import BERN, MAX_DEPTH, _first_root

    if c4 > 0 and 0 < -c2 < 2 * c4:
        c0 = c2 * c2 / (4 * c4) + near          # minimum `near` at the vertex
    if not kernels._quadratic_in_t2_positive(c0, c2, c4):
        return
    t = np.linspace(0.0, 1.0, 20_001)
    assert np.min(c0 + c2 * t**2 + c4 * t**4) > 0
    c = np.array([c0, 0.0, c2, 0.0, c4])
    assert np.isnan(_first_root(c, 5, BERN, np.zeros((2 * MAX_DEPTH + 4, 19)),
                                np.zeros((3, 16))))


def test_a_mistyped_kernel_switch_is_an_error(monkeypatch):
    """WAKEFLUTTER_KERNEL=2 (or "of") kept the kernel on silently; now it is a usage error
    naming the accepted values. The documented values still switch."""
    from wakeflutter.core import compiled
    from wakeflutter.errors import UsageError

    for bad in ("2", "of", "numbaa"):
        monkeypatch.setenv("WAKEFLUTTER_KERNEL", bad)
        with pytest.raises(UsageError, match="expected 1/on/numba"):
            compiled.enabled()
    for off in ("0", "numpy", "OFF"):
        monkeypatch.setenv("WAKEFLUTTER_KERNEL", off)
        assert compiled.enabled() is False
    monkeypatch.setenv("WAKEFLUTTER_KERNEL", "on")
    assert compiled.enabled() is compiled.HAVE_NUMBA
