"""Size limits: every large allocation is estimated from the request and refused before it
is made, with the estimate and the limit in the message (docs/reliability.md).

The limits are far above any study in the documentation (the largest documented map has
about 10⁶ positions) and well below what would exhaust a workstation's memory.
"""

from __future__ import annotations

from .errors import UsageError

# positions of one map, all [sweep] combinations together: the finished map is assembled
# in memory (about 60 bytes per position with static equilibrium)
MAX_MAP_POSITIONS = 20_000_000
# combinations of a [sweep] (each is a map of its own in memory while stacking)
MAX_SWEEP_COMBINATIONS = 10_000
# [response] frequencies: the response spectra hold speeds x frequencies x components
MAX_RESPONSE_FREQUENCIES = 200_000
# samples of a time-domain simulation (one float per degree of freedom and sample)
MAX_TIME_SAMPLES = 10_000_000
# positions of one response map: each is a buffeting computation of its own (measured
# 28 positions/s for a section, 5.6/s for a 24-strip span, README), so 500 000 are at
# least 5 h, a span's a day; beyond that a map is split into several resumable runs
MAX_RESPONSE_MAP_POSITIONS = 500_000
#: the least time one response-map position takes [s]: the fastest measured, a section
RESPONSE_MAP_SECONDS_PER_POSITION = 1 / 28

# floats allocated at once by a buffeting simulation (members x strips x samples of the
# turbulence, its spectra and FFTs, the coherence, the record): 4 GB; the documented
# 60 m subspan, 300 s and 32 members, needs about 2.9 GB
MAX_BUFFETING_VALUES = 500_000_000

_BYTES_PER = {"positions": 60, "combinations": 60, "frequencies": 8 * 3 * 60,
              "spectral points": 8 * 3 * 4, "samples": 8 * 6, "values": 8}


def _human(nbytes: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if nbytes < 1024 or unit == "PiB":
            return f"{nbytes:.3g} {unit}"
        nbytes /= 1024
    return f"{nbytes:.3g} PiB"


def check_size(where: str, count: float, limit: int, unit: str, hint: str,
               error=UsageError) -> None:
    """Refuse ``count`` items beyond ``limit``, naming the estimate in items and memory."""
    if count > limit:
        est = _human(count * _BYTES_PER.get(unit, 8))
        raise error(f"{where}: {count:.4g} {unit} (about {est} of memory) exceeds the limit "
                    f"of {limit:,} {unit}; {hint}")


def human_duration(seconds: float) -> str:
    """``seconds`` as the largest fitting unit (s, min, h, days), three digits."""
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def check_duration(where: str, count: float, limit: int, unit: str, seconds_each: float,
                   hint: str, error=UsageError) -> None:
    """Refuse ``count`` items beyond ``limit`` where each takes at least ``seconds_each``
    [s] of computation, naming the estimate of the time."""
    if count > limit:
        raise error(f"{where}: {count:.4g} {unit} would take at least "
                    f"{human_duration(count * seconds_each)} of computation (about "
                    f"{seconds_each:.2g} s each), which exceeds the limit of {limit:,} "
                    f"{unit} (about {human_duration(limit * seconds_each)}); {hint}")
