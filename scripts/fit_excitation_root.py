"""Coefficients of `SMALLEST_COSINE_ROOT` in fmu-src/servo-models/src/excitation.rs.

The smallest eigenvalue of a symmetric 3x3 matrix is q + 2 p c, with c the smallest root of
4 c^3 - 3 c = r, that is cos((acos r + 2 pi) / 3). As a function of s = sqrt(1 - r) that root
is smooth on the whole range [0, sqrt 2] (the double root at r = 1 unfolds in s), so a
polynomial in x = sqrt(2) s - 1 in [-1, 1] replaces `acos` and `cos`. This script interpolates
it at the Chebyshev nodes (reference roots polished by Newton in extended precision), converts
the series to monomials, and prints them with the largest error of their float64 evaluation.

Run with any Python that has numpy: python3 scripts/fit_excitation_root.py
"""
import numpy as np
from numpy.polynomial import chebyshev

DEGREE = 13
L = np.longdouble


def smallest_cosine_root(s):
    """Smallest root of 4c^3 - 3c = 1 - s^2, in extended precision."""
    s = np.asarray(s, dtype=L)
    r = 1 - s * s
    c = np.cos((np.arccos(np.clip(r.astype(float), -1, 1)) + 2 * np.pi) / 3).astype(L)
    for _ in range(6):
        slope = 12 * c * c - 3
        c = np.where(slope != 0, c - (4 * c**3 - 3 * c - r) / np.where(slope == 0, 1, slope), c)
    return c


def main():
    k = np.arange(DEGREE + 1)
    nodes = np.cos(np.pi * (k + 0.5) / (DEGREE + 1))
    series = chebyshev.chebfit(nodes, smallest_cosine_root((nodes.astype(L) + 1) / np.sqrt(L(2))).astype(float), DEGREE)
    coefficients = chebyshev.cheb2poly(series)
    s = np.linspace(0, np.sqrt(2), 400_001)
    x = s * np.sqrt(2) - 1
    value = np.zeros_like(x)
    for a in coefficients[::-1]:
        value = value * x + a
    error = np.max(np.abs(value.astype(L) - smallest_cosine_root(s)))
    print(f"// degree {DEGREE}, largest error {float(error):.2e} over s in [0, sqrt 2]")
    print(f"const SMALLEST_COSINE_ROOT: [f64; {DEGREE + 1}] = [")
    for a in coefficients:
        print(f"    {float(a)!r},")
    print("];")


if __name__ == "__main__":
    main()
