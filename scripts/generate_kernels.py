"""Write src/wakeflutter/core/kernels_n2.py: the straight-line two-DOF formation stage.

The compiled kernel (core/kernels.py) forms, for each position, the characteristic
polynomial det(μ²M̂ + μĈ(t) + K̂(t)) as coefficients a_k(t) and the Hurwitz determinant
Δ3 = a1a2a3 − a4a1² − a0a3² with loops over index tables that serve 2 and 3 DOFs alike.
For two DOFs this script traces those loops once, symbolically, and writes every
floating-point operation they perform on a non-zero operand as one line of straight-line
code, in the same order. Terms that the loops add but that are structurally zero (an
entry of μ²M̂ + μĈ + K̂ that is never set, the odd powers of t in a0) are left out:
adding an exact zero changes nothing, so the generated code gives the loops' results bit
for bit (tests/test_kernels.py checks that, and that this file is up to date).

Run: python scripts/generate_kernels.py  (rewrites the module; commit it with this file)
"""

from __future__ import annotations

import sys
from math import comb
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET = ROOT / "src" / "wakeflutter" / "core" / "kernels_n2.py"

# Where an entry of μ²M̂ + μĈ(t) + K̂(t) can be non-zero: (power of μ, power of t) → name
ENTRY_TERMS = {(0, 0): "k", (0, 2): "q", (1, 0): "c", (1, 1): "d", (2, 0): "m"}

# The Hurwitz determinant Δ3 of a quartic, as kernels._H4 (weight, factors a_k)
H4 = [(1, (1, 2, 3)), (-1, (4, 1, 1)), (-1, (0, 3, 3))]
DEGREE = 4          # 2n for n = 2


def entry(r: int, c: int) -> dict[tuple[int, int], str]:
    return {ij: f"{name}{r}{c}" for ij, name in ENTRY_TERMS.items()}


def characteristic_polynomial() -> dict[tuple[int, int], list[tuple[str, str]]]:
    """Per coefficient (i, j) of μ^i t^j, the ordered terms (sign, product) of the det.

    Traces kernels._char_poly for n = 2: ``_mul_add(e00, e11, +1)`` then
    ``_mul_add(e01, e10, −1)``; each visits b's entries row-major (i, j < 3), and for a
    fixed output coefficient each b entry meets exactly one entry of a.
    """
    terms: dict[tuple[int, int], list[tuple[str, str]]] = {}
    for (ra, ca), (rb, cb), sign in (((0, 0), (1, 1), "+"), ((0, 1), (1, 0), "-")):
        a, b = entry(ra, ca), entry(rb, cb)
        for bi in range(3):
            for bj in range(3):
                if (bi, bj) not in b:
                    continue
                for ai in range(3):
                    for aj in range(3):
                        if (ai, aj) in a:
                            terms.setdefault((ai + bi, aj + bj), []).append(
                                (sign, f"{a[ai, aj]} * {b[bi, bj]}"))
    return terms


def sum_line(name: str, terms: list[tuple[str, str]], indent: int = 4) -> str:
    """``name = t1 + t2 - t3 ...`` evaluated left to right, as the loops accumulate."""
    first_sign, first = terms[0]
    parts = [first if first_sign == "+" else f"-({first})"]
    parts += [f"{sign} {term}" for sign, term in terms[1:]]
    pad = " " * indent
    line = f"{pad}{name} = " + " ".join(parts)
    if len(line) <= 100:
        return line
    # wrapped in parentheses: the same left-to-right evaluation
    follow = " " * (len(name) + 4 + indent)
    lines, current = [], f"{pad}{name} = (" + parts[0]
    for part in parts[1:]:
        if len(current) + 1 + len(part) > 99:
            lines.append(current)
            current = follow + part
        else:
            current += " " + part
    return "\n".join(lines + [current + ")"])


def hurwitz(nonzero: set[tuple[int, int]]) -> tuple[list[str], int]:
    """Lines computing Δ3's coefficients h0.. as kernels._hurwitz does, and their number.

    ``nonzero``: the (k, j) of a_k's structurally non-zero coefficients t^j.
    """
    lines: list[str] = []
    out: dict[int, list[tuple[str, str]]] = {}
    length = 0
    for number, (weight, factors) in enumerate(H4):
        k = factors[0]
        buf = {j: f"a{k}_{j}" if (k, j) in nonzero else None
               for j in range(DEGREE - k + 1)}
        for step, k in enumerate(factors[1:]):
            lk = DEGREE - k + 1
            acc: dict[int, list[tuple[str, str]]] = {}
            for i in sorted(buf):
                for j in range(lk):
                    if buf[i] is None or (k, j) not in nonzero:
                        continue
                    acc.setdefault(i + j, []).append(("+", f"{buf[i]} * a{k}_{j}"))
            new = {}
            for s in range(len(buf) + lk - 1):
                if s in acc:
                    name = f"p{number}_{step}_{s}"
                    lines.append(sum_line(name, acc[s]))
                    new[s] = name
                else:
                    new[s] = None
            buf = new
        length = max(length, len(buf))
        for j, value in buf.items():
            if value is not None:
                out.setdefault(j, []).append(("+" if weight > 0 else "-", value))
    for j in range(length):
        lines.append(sum_line(f"h{j}", out[j]) if j in out else f"    h{j} = 0.0")
    return lines, length


def bernstein(d: int) -> list[str]:
    """Lines of the power-to-Bernstein change of basis on [0, 1] for degree d, as the loop
    ``s = 0; for j <= i: s += BERN[d, i, j] * c[j]`` (BERN[d, i, 0] = 1: exact)."""
    lines = []
    for i in range(d + 1):
        terms = [("+", f"{comb(i, j) / comb(d, j)!r} * c[{j}]") for j in range(i + 1)]
        lines.append(sum_line(f"b[{i}]", terms, indent=8))
    return lines


def module() -> str:
    coefficient = characteristic_polynomial()
    nonzero = set(coefficient)
    head = [
        '"""GENERATED by scripts/generate_kernels.py: do not edit (edit the script, run it).',
        "",
        "The two-DOF formation stage of the compiled kernel (core/kernels.py) as straight-line",
        "code: the entries of μ²M̂ + μĈ(t) + K̂(t), the characteristic polynomial's",
        "coefficients a_k(t) and the Hurwitz determinant Δ3(t), with the operations of the",
        "kernel's general loops in their order (bit-identical results; see the script).",
        '"""',
        "",
        "from __future__ import annotations",
        "",
        "from .compiled import jit",
        "",
        "#: length of Δ3's coefficient array (degree 6 in t)",
    ]
    lines, length = hurwitz(nonzero)
    head.append(f"HURWITZ_LENGTH = {length}")
    body = [
        "",
        "",
        "@jit(inline=\"always\")",
        "def form(mass_s, row_s, c0, cv, k0, kv, p, a, last):",
        '    """a[k, j] (k, j ≤ 4) and Δ3 into last[:HURWITZ_LENGTH] for position p.',
        "",
        "    Returns False when an input entry is not finite (the position has no data).",
        "    A matrix batch of one row (1, 2, 2) is shared by every position.",
        '    """',
        "    pk0 = p if k0.shape[0] > 1 else 0",
        "    pkv = p if kv.shape[0] > 1 else 0",
        "    pc0 = p if c0.shape[0] > 1 else 0",
        "    pcv = p if cv.shape[0] > 1 else 0",
    ]
    for r in range(2):
        for c in range(2):
            body += [
                f"    k{r}{c} = k0[pk0, {r}, {c}] * row_s[{r}, 0]",
                f"    q{r}{c} = kv[pkv, {r}, {c}] * row_s[{r}, 1]",
                f"    c{r}{c} = c0[pc0, {r}, {c}] * row_s[{r}, 2]",
                f"    d{r}{c} = cv[pcv, {r}, {c}] * row_s[{r}, 3]",
                f"    m{r}{c} = mass_s[{r}, {c}]",
            ]
    body += [sum_line("check", [("+", f"{x}{r}{c} * 0.0") for r in range(2)
                                for c in range(2) for x in "kqcdm"]),
             "    if check != 0.0:       # x * 0 is NaN for an inf or NaN x, and never overflows",
             "        return False"]
    for i in range(DEGREE + 1):
        for j in range(DEGREE + 1):
            name = f"a{i}_{j}"
            body.append(sum_line(name, coefficient[i, j]) if (i, j) in coefficient
                        else f"    {name} = 0.0")
            body.append(f"    a[{i}, {j}] = {name}")
    body += lines
    body += [f"    last[{j}] = h{j}" for j in range(length)]
    body.append("    return True")
    bern = [
        "",
        "",
        "@jit(inline=\"always\")",
        "def to_bernstein(c, m, b):",
        '    """Bernstein coefficients on [0, 1] of c[:m] (m = 5 or 7) into b[:m]."""',
        "    if m == 5:",
        *bernstein(4),
        "    else:",
        *bernstein(6),
    ]
    return "\n".join(head + body + bern) + "\n"


def main() -> int:
    check = "--check" in sys.argv[1:]
    text = module()
    if check:
        same = TARGET.exists() and TARGET.read_text(encoding="utf-8") == text
        print("up to date" if same else f"{TARGET} is out of date: run this script")
        return 0 if same else 1
    TARGET.write_text(text, encoding="utf-8")
    print(f"wrote {TARGET}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
