#!/usr/bin/env python3
"""Benchmark: the map engine against a naive per-position loop, in one process and run.

For each case it prints one JSON line with positions per second of the engine and of
the naive loop, their ratio, the peak resident memory, the largest relative difference
in critical speed where both find the same onset, and how many onsets the loop's coarse
scan misses (narrow windows) that the engine finds.

The naive loop is what a user would write: for each position, take the linearised
matrices, scan V0 over 256 steps with numpy.linalg.eigvals on the state matrix, and
refine the first sign change of the largest growth rate with scipy.optimize.brentq.

Each row also times the same engine with the numpy reference of the exact solver instead
of the compiled kernel (``kernel_gain``) and their largest difference.

    python scripts/bench.py [--positions 1000000] [--naive 300] [--scaling] [--cases wake]
    python scripts/bench.py --sweep-scale 10000 [--sweep-positions 10000]

``--sweep-scale C`` runs only the sweep row: C combinations of damping, detuning and tilt
× the positions of a grid, evaluated in blocks with the flow linearised once per block
(the runner's path for a sweep of structures) and streamed to a classic-netCDF file, with
the time per evaluation, the peak RSS, the same combinations by the per-combination path
(one model each) on a sample, and the naive loop on random (combination, position) pairs.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from wakeflutter import build_model, maps, parallel  # noqa: E402
from wakeflutter.core import aero, compiled, delay, stability  # noqa: E402
from wakeflutter.core.fields import CircularForceField, GaussianWake  # noqa: E402
from wakeflutter.engine import evaluate, linear_system  # noqa: E402
from wakeflutter.engine.section import section_lag  # noqa: E402

BASE = {
    "title": "bench",
    "conductor": {"diameter": 0.0281, "mass": 1.628, "frequencies": [1.0, 1.1],
                  "damping_ratios": [0.005, 0.005], "axis_angle": 10.0,
                  "drag_coefficient": 1.0},
    "field": {"model": "gaussian-wake", "drag_coefficient": 1.0},
    "map": {"speed_max": 60.0},
}


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def naive_critical_speed(mass, c0, cv, k0, kv, speed_max, steps=256):
    """The plain loop for one position: scan, then brentq. NaN if no onset on the scan."""
    minv = np.linalg.inv(mass)
    n = mass.shape[0]

    def growth(v):
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -minv @ (k0 + v * v * kv)
        a[n:, n:] = -minv @ (c0 + v * cv)
        return np.linalg.eigvals(a).real.max()

    speeds = np.linspace(speed_max / steps, speed_max, steps)
    prev_v, prev_g = 0.0, growth(1e-9 * speed_max)
    for v in speeds:
        g = growth(v)
        if g > 0:
            if prev_g > 0:
                return 0.0
            return brentq(growth, prev_v, v, xtol=1e-13, rtol=1e-15)
        prev_v, prev_g = v, g
    return math.nan


def naive_lag(model, x, y, steps=256):
    """The plain loop with flow lag for one position: per speed, the delay roots by Newton
    from the quasi-static ones (delay.principal_roots), scan, then brentq."""
    lin = linear_system(model, np.array([x]), np.array([y]))
    if lin.reason[0] or not lin.lin.valid[0]:
        return math.nan
    one, lag = lin.system.select(0), float(section_lag(model, lin.flow)[0])

    def growth(v):
        return float(np.nanmax(delay.principal_roots(one, lag, [v]).real))

    speeds = np.linspace(model.speed_max / steps, model.speed_max, steps)
    prev = 0.0
    for v in speeds:
        if growth(v) > 0:
            return brentq(growth, prev, v, xtol=1e-12, rtol=1e-12)
        prev = v
    return math.nan


def one_thread_fields(model, x, y, static, vc_e, t_e) -> dict:
    """The row's chunks one after another (only the kernels' prange threads), and on one
    core (the kernels serial too): the gain of running whole chunks on the process's
    threads (parallel.threaded) over each, and whether the bits are the same."""
    vc_1, t_1 = engine(model, x, y, static, threads=1)
    with compiled.serial_kernels():
        vc_c, t_c = engine(model, x, y, static, threads=1)
    return {"chunk_threads": parallel.local_threads(),
            "one_thread_chunks_seconds": round(t_1, 3),
            "chunk_threads_gain": round(t_1 / t_e, 2),
            "chunk_threads_same_bits": bool(np.array_equal(vc_e, vc_1, equal_nan=True)),
            "one_core_seconds": round(t_c, 3), "threads_gain_over_one_core": round(t_c / t_e, 2),
            "one_core_same_bits": bool(np.array_equal(vc_e, vc_c, equal_nan=True))}


def run_lag_case(name, case, n_engine, n_naive, rng):
    """The delay engine (one run) against the naive loop of :func:`naive_lag`."""
    model = build_model(case)
    x, y = positions(n_engine, rng)
    warm = min(x.size, 8 * maps.DEFAULT_CHUNK)
    engine(model, x[:warm], y[:warm])                     # warm-up (see run_case)
    vc_e, t_e = engine(model, x, y)
    static = False
    t0 = time.perf_counter()
    vc_n = np.array([naive_lag(model, float(a), float(b)) for a, b in
                     zip(x[:n_naive], y[:n_naive], strict=True)])
    t_n = time.perf_counter() - t0
    rel, missed, spurious = compare(vc_e[:n_naive], vc_n)
    pps_e, pps_n = n_engine / t_e, n_naive / t_n
    line = {"case": name, "positions": n_engine, "engine_seconds": round(t_e, 3),
            "engine_positions_per_second": round(pps_e, 1),
            "naive_positions": n_naive, "naive_positions_per_second": round(pps_n, 2),
            "speedup": round(pps_e / pps_n, 1), "peak_rss_mib": round(peak_rss_mib(), 1),
            **one_thread_fields(model, x, y, static, vc_e, t_e),
            "max_rel_diff_critical_speed": rel, "onsets_missed_by_naive": missed,
            "onsets_only_naive": spurious}
    print(json.dumps(line), flush=True)
    return line


def naive_static(model, x, y, speed_max, steps=256):
    """Naive loop with static equilibrium: per speed, scalar Newton then eigenvalues."""
    from wakeflutter.simulate import static_equilibrium_point

    d = model.wake_diameter
    state = {"q": None}

    def growth(v):
        try:
            q = static_equilibrium_point(model, x, y, v, q0=state["q"])
        except Exception:
            return 1.0  # no equilibrium: divergence
        state["q"] = q
        s = linear_system(model, np.array([x + q[0] / d]), np.array([y + q[1] / d])).system
        c, k = s.at_speed(np.array([v]))
        a = stability.state_matrix(s.mass, c[0], k[0])
        return np.linalg.eigvals(a).real.max()

    speeds = np.linspace(speed_max / steps, speed_max, steps)
    prev = 0.0
    for v in speeds:
        if growth(v) > 0:
            return brentq(growth, prev, v, xtol=1e-12, rtol=1e-12)
        prev = v
    return math.nan


def _unstable_speeds(model, x, y):
    res = evaluate(model, x, y)
    # unstable kinds by comparisons (np.isin sorts: ~15 % of a 10⁶ row's time)
    kind = res.instability
    unstable = np.zeros(kind.shape, dtype=bool)
    for k in stability.UNSTABLE_KINDS:
        unstable |= kind == k
    return np.where(unstable, res.critical_speed, np.nan)


def engine(model, x, y, static=False, threads=None):
    """Chunks as a serial map runs them (parallel.threaded: each chunk on one of the
    process's threads; ``threads=1``: one chunk after another, the kernels' own prange
    threads inside)."""
    t0 = time.perf_counter()
    step = maps.DEFAULT_CHUNK if not static and model.span is None else maps.STATIC_CHUNK
    starts = range(0, x.size, step)
    vc = np.concatenate(list(parallel.threaded(
        _unstable_speeds, ((model, x[s:s + step], y[s:s + step]) for s in starts),
        threads=threads)))
    return vc, time.perf_counter() - t0


def naive(model, x, y, static=False):
    t0 = time.perf_counter()
    out = np.empty(x.size)
    for i in range(x.size):
        if static:
            out[i] = naive_static(model, float(x[i]), float(y[i]), model.speed_max)
            continue
        if model.span is not None:
            # the plain loop for a span: strips, modal integrals, then the same scan
            system, reason, _, _ = linear_system(model, x[i:i + 1], y[i:i + 1])
            out[i] = math.nan if reason[0] else naive_critical_speed(
                system.mass, system.damping0, system.damping_per_speed[0],
                system.stiffness0, system.stiffness_per_speed2[0], model.speed_max)
            continue
        system, _, lin, _ = linear_system(model, x[i:i + 1], y[i:i + 1])
        if not lin.valid[0]:
            out[i] = math.nan
            continue
        one = lambda a: np.asarray(a)[0] if np.ndim(a) == 3 else np.asarray(a)  # noqa: E731
        out[i] = naive_critical_speed(system.mass, one(system.damping0),
                                      one(system.damping_per_speed), one(system.stiffness0),
                                      one(system.stiffness_per_speed2), model.speed_max)
    return out, time.perf_counter() - t0


def compare(vc_engine, vc_naive):
    both = np.isfinite(vc_engine) & np.isfinite(vc_naive)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel_all = np.abs(vc_engine - vc_naive) / vc_naive
    same = both & (rel_all < 1e-3)    # the same onset (not a different window)
    rel = rel_all[same]
    # the engine's onset is earlier than the loop's (or the loop found none): a window
    # the coarse scan stepped over
    missed = int((np.isfinite(vc_engine) & ~np.isfinite(vc_naive)).sum()
                 + (both & ~same & (vc_engine < vc_naive)).sum())
    spurious = int((~np.isfinite(vc_engine) & np.isfinite(vc_naive)).sum())
    return float(rel.max()) if rel.size else 0.0, missed, spurious


def positions(n, rng):
    return rng.uniform(3.0, 25.0, n), rng.uniform(-3.0, 3.0, n)


def imported_case(tmp):
    """The Gaussian wake sampled on a 0.05 D grid and read back as a gridded file."""
    import wakeflutter as wf
    from wakeflutter.io.fields import canonical_field

    x = np.arange(2.0, 26.0001, 0.05)
    y = np.arange(-4.0, 4.0001, 0.05)
    gx, gy = np.meshgrid(x, y)
    f = GaussianWake(1.0).evaluate(gx, gy)
    ds = canonical_field(x, y, f["phi_x"], f["phi_y"], diameter=0.0281, reference_speed=1.0)
    p = tmp / "wake.nc"
    wf.write_field(ds, p)
    return {**BASE, "field": {"file": str(p)}}


def force_case(tmp):
    import wakeflutter as wf
    from wakeflutter.io.fields import sample_force_field

    x = np.arange(2.0, 26.0001, 0.05)
    y = np.arange(-4.0, 4.0001, 0.05)
    ds = sample_force_field(CircularForceField(GaussianWake(1.0), 1.0), x, y, diameter=0.0281)
    p = tmp / "forces.nc"
    wf.write_field(ds, p)
    # the force data give the forces: no section keys (refused there)
    conductor = {k: v for k, v in BASE["conductor"].items() if k != "drag_coefficient"}
    return {**BASE, "conductor": conductor,
            "map": {**BASE["map"], "route": "force-field", "force_field": str(p)}}


def torsion_case():
    c = {**BASE["conductor"], "inertia": 2e-4, "torsion_frequency": 1.6,
         "torsion_damping_ratio": 0.01, "coefficients": str(ROOT / "data" /
                                                            "circular_cylinder_subcritical.csv")}
    c.pop("drag_coefficient")
    return {**BASE, "conductor": c}


def span_case(straight=False):
    """The subspan example: 3 modes per plane (12 states), 24 strips, a sagging profile
    (its modes couple: the eigenvalue scan); ``straight``: without the profile (uncoupled
    modes: the exact engine per mode)."""
    from wakeflutter.case import load_case

    case = load_case(ROOT / "examples" / "subspan.toml")
    if not straight:
        return case
    data = {k: v for k, v in case.data.items() if k not in ("turbulence", "response")}
    data["span"] = {k: v for k, v in data["span"].items() if k != "profile"}
    return data


def run_case(name, case, n_engine, n_naive, rng, static=False, exact_solver=True):
    """One row; ``exact_solver=False`` for the coupled span (the certified march, not the
    exact solver: no numpy-path comparison, the kernel fields are null)."""
    model = build_model(case)
    x, y = positions(n_engine, rng)
    # warm-up: imports, kernel caches, and several chunks, so that both threads' pools and
    # scratch exist (a 1000-position warm-up left the first timed pass ~20 % slower)
    warm = min(x.size, 8 * maps.DEFAULT_CHUNK)
    engine(model, x[:warm], y[:warm], static)
    vc_e, t_e = engine(model, x, y, static)
    t_r = rel_ref = None
    if exact_solver:
        # the same engine with the numpy references of the exact solver and of the
        # linearisation (no compiled kernel)
        stability.USE_KERNEL = aero.USE_KERNEL = False
        try:
            vc_r, t_r = engine(model, x, y, static)
        finally:
            stability.USE_KERNEL = aero.USE_KERNEL = True
        rel_ref, _, _ = compare(vc_e, vc_r)
    xs, ys = x[:n_naive], y[:n_naive]
    vc_n, t_n = naive(model, xs, ys, static)
    rel, missed, spurious = compare(vc_e[:n_naive], vc_n)
    pps_e, pps_n = n_engine / t_e, n_naive / t_n
    line = {"case": name, "positions": n_engine, "engine_seconds": round(t_e, 3),
            "engine_positions_per_second": round(pps_e, 1),
            "naive_positions": n_naive, "naive_positions_per_second": round(pps_n, 2),
            "speedup": round(pps_e / pps_n, 1), "peak_rss_mib": round(peak_rss_mib(), 1),
            **one_thread_fields(model, x, y, static, vc_e, t_e),
            "numpy_path_seconds": None if t_r is None else round(t_r, 3),
            "kernel_gain": None if t_r is None else round(t_r / t_e, 2),
            "max_rel_diff_kernel_vs_numpy": rel_ref,
            "max_rel_diff_critical_speed": rel, "onsets_missed_by_naive": missed,
            "onsets_only_naive": spurious}
    print(json.dumps(line), flush=True)
    return line


def scaling(rng, sizes):
    model = build_model(BASE)
    for n in sizes:
        x, y = positions(n, rng)
        t0 = time.perf_counter()
        for s in range(0, n, maps.DEFAULT_CHUNK):
            evaluate(model, x[s:s + maps.DEFAULT_CHUNK], y[s:s + maps.DEFAULT_CHUNK])
        dt = time.perf_counter() - t0
        print(json.dumps({"case": "scaling", "positions": n, "seconds": round(dt, 3),
                          "microseconds_per_position": round(1e6 * dt / n, 3),
                          "peak_rss_mib": round(peak_rss_mib(), 1)}), flush=True)


def sweep_combinations(n_combos: int):
    """About ``n_combos`` combinations (damping ratio, f2/f1, tilt [deg]): an outer
    product of 0.25, 0.25 and 0.5 of the decades (e.g. 10 x 10 x 100 for 10^4)."""
    n_z = max(1, round(n_combos ** 0.25))
    n_f = max(1, round(n_combos ** 0.25))
    n_a = max(1, round(n_combos / (n_z * n_f)))
    return {"conductor.damping_ratio": list(np.linspace(0.0025, 0.05, n_z)),
            "conductor.frequency_ratio": list(np.linspace(1.0, 1.3, n_f)),
            "conductor.axis_angle": list(np.linspace(-30.0, 30.0, n_a))}


def sweep_scale(n_combos: int, n_positions: int, n_naive: int, tmp: Path, rng):
    """The sweep row: blocks of (combinations x rows) by maps.Sweep.blocks and
    parallel.compute_block into a part file, as runner._run_sweep streams them."""
    import itertools

    import netCDF4

    from wakeflutter.case import load_case
    from wakeflutter.maps import Sweep
    from wakeflutter.model.build import build_structure
    from wakeflutter.parallel import compute_block

    side = int(round(math.sqrt(n_positions)))
    xs, ys = np.linspace(3.0, 25.0, side), np.linspace(-3.0, 3.0, side)
    case = load_case(BASE)
    sweep = sweep_combinations(n_combos)
    names = list(sweep)
    combos = list(itertools.product(*(sweep[k] for k in names)))
    t0 = time.perf_counter()
    model = build_model(case)
    structures = [build_structure(case.with_updates(dict(zip(names, v, strict=True))))
                  for v in combos]
    t_setup = time.perf_counter() - t0
    sw = Sweep(names, combos, model, structures, case)
    blocks = sw.blocks(ys.size, xs.size, maps.DEFAULT_CHUNK)
    compute_block(model, structures[:2], xs, ys, 0, 1)            # warm-up (kernel load)
    path = tmp / "sweep.part.nc"
    shape = (len(combos), ys.size, xs.size)
    t0, cpu0 = time.perf_counter(), time.process_time()
    with netCDF4.Dataset(path, "w", format="NETCDF3_64BIT_OFFSET") as nc:
        for dim, size in zip(("combination", "y", "x"), shape, strict=True):
            nc.createDimension(dim, size)
        variables = {k: nc.createVariable(k, dtype, ("combination", "y", "x"))
                     for k, dtype in (("critical_speed", "f8"), ("instability", "i1"),
                                      ("onset_frequency", "f8"), ("no_data_reason", "i1"))}
        for c0, c1, j0, j1 in blocks:
            res = compute_block(model, structures[c0:c1], xs, ys, j0, j1)
            for k, var in variables.items():
                var[c0:c1, j0:j1, :] = res[k]
            nc.sync()
    t_run, cpu_run = time.perf_counter() - t0, time.process_time() - cpu0
    evaluations = int(np.prod(shape))
    # the per-combination path (one model per combination, the flow linearised for each)
    # on a sample of combinations: bit for bit, and its time per evaluation
    sample = rng.choice(len(combos), size=min(len(combos), 20), replace=False)
    gx, gy = np.meshgrid(xs, ys)
    identical = True
    t_per = 0.0
    with netCDF4.Dataset(path) as nc:
        nc.set_auto_mask(False)
        for c in sample:
            t1 = time.perf_counter()
            one = evaluate(build_model(sw.sub_case(int(c))), gx.ravel(), gy.ravel())
            t_per += time.perf_counter() - t1
            for k in ("critical_speed", "instability", "onset_frequency", "no_data_reason"):
                identical &= np.array_equal(np.asarray(nc.variables[k][c]).ravel(),
                                            getattr(one, k), equal_nan=True)
        # the naive loop on random (combination, position) pairs
        pairs = [(int(rng.integers(len(combos))), int(rng.integers(ys.size)),
                  int(rng.integers(xs.size))) for _ in range(n_naive)]
        engine_vc = np.array([nc.variables["critical_speed"][c, j, i] for c, j, i in pairs])
        engine_kind = np.array([nc.variables["instability"][c, j, i] for c, j, i in pairs])
    engine_vc = np.where(np.isin(engine_kind, stability.UNSTABLE_KINDS), engine_vc, np.nan)
    t1 = time.perf_counter()
    naive_vc = np.empty(len(pairs))
    for p, (c, j, i) in enumerate(pairs):
        one_model = sw.model(c, case)
        naive_vc[p] = naive(one_model, xs[i:i + 1], ys[j:j + 1])[0][0]
    t_naive = time.perf_counter() - t1
    rel, missed, spurious = compare(engine_vc, naive_vc)
    per_eval = t_run / evaluations
    per_combination = t_per / (len(sample) * xs.size * ys.size)
    line = {"case": "sweep of structures: damping x detuning x tilt, streamed",
            "combinations": len(combos), "positions": int(xs.size * ys.size),
            "evaluations": evaluations, "seconds": round(t_run, 2),
            "setup_seconds": round(t_setup, 2),
            "microseconds_per_evaluation": round(1e6 * per_eval, 3),
            "cpu_seconds": round(cpu_run, 2),
            "cpu_microseconds_per_evaluation": round(1e6 * cpu_run / evaluations, 3),
            "per_combination_path_microseconds_per_evaluation":
                round(1e6 * per_combination, 3),
            "shared_flow_gain": round(per_combination / per_eval, 2),
            "identical_to_per_combination_path": bool(identical),
            "naive_evaluations_per_second": round(len(pairs) / t_naive, 2),
            "speedup": round(t_naive / len(pairs) / per_eval, 1),
            "max_rel_diff_critical_speed": rel, "onsets_missed_by_naive": missed,
            "onsets_only_naive": spurious, "peak_rss_mib": round(peak_rss_mib(), 1),
            "file_mib": round(path.stat().st_size / 2**20, 1),
            "projected_hours_1e9_here": round(1e9 * per_eval / 3600, 2)}
    print(json.dumps(line), flush=True)
    return line


def main():
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--positions", type=int, default=1_000_000)
    ap.add_argument("--naive", type=int, default=300)
    ap.add_argument("--scaling", action="store_true", help="also 1e4 .. 1e7 positions")
    ap.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    ap.add_argument("--cases", default="all",
                    help="comma-separated subset: wake, grid, force, static, torsion, sag, "
                         "straight, lag")
    ap.add_argument("--sweep-scale", type=int, default=0, metavar="C",
                    help="only the sweep row: C combinations x --sweep-positions")
    ap.add_argument("--sweep-positions", type=int, default=10_000)
    args = ap.parse_args()
    if args.sweep_scale:
        import tempfile

        with tempfile.TemporaryDirectory() as tmpd:
            sweep_scale(args.sweep_scale, args.sweep_positions, args.naive, Path(tmpd),
                        np.random.default_rng(2026))
        return
    wanted = set(args.cases.split(",")) if args.cases != "all" else None

    def run(key, *a, **k):
        if wanted is None or key in wanted:
            run_case(*a, **k)

    rng = np.random.default_rng(2026)
    n, m = (20_000, 30) if args.quick else (args.positions, args.naive)
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        run("wake", "gaussian-wake 2-DOF velocity-field", BASE, n, m, rng)
        run("grid", "imported grid 2-DOF velocity-field", imported_case(tmp), n, m, rng)
        run("force", "imported grid 2-DOF force-field", force_case(tmp), n, m, rng)
        static = {**BASE, "map": {**BASE["map"], "static_equilibrium": True}}
        run("static", "gaussian-wake 2-DOF static equilibrium", static, max(n // 100, 2000),
                 max(m // 10, 10), rng, static=True)
        run("torsion", "gaussian-wake 3-DOF torsion", torsion_case(), max(n // 10, 2000), m, rng)
        run("sag", "subspan 3 modes x 2 planes, 24 strips, sagging profile (coupled)",
                 span_case(), max(n // 100, 2000), max(m // 3, 10), rng, exact_solver=False)
        run("straight", "subspan 3 modes x 2 planes, 24 strips, straight (uncoupled)",
                 span_case(straight=True), max(n // 10, 2000), max(m // 3, 10), rng)
    if wanted is None or "lag" in wanted:
        lag = {**BASE, "aerodynamics": {"time_lag": 1.0}}
        run_lag_case("gaussian-wake 2-DOF flow lag mu = 1", lag, max(n // 10, 2000),
                     max(m // 10, 10), rng)
    if args.scaling:
        scaling(rng, [10_000, 100_000, 1_000_000, 10_000_000])


if __name__ == "__main__":
    main()
