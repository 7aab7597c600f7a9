"""The numba kernels of the grid KDE (trackuq.stats.kde.grid_logpdf): an exp for x <= 0 that
LLVM vectorizes, and the log-sum-exp over the samples at every node of the grid, parallel over
nodes. In a module of their own so that importing the KDE does not load numba."""

from __future__ import annotations

import math

import numba
import numpy as np

# exp(x) for x <= 0 as 2^-k exp(r): Cody-Waite reduction (fdlibm's split of ln 2), degree-13
# Taylor polynomial on |r| <= ln2/2 (truncation < 4e-18 relative) and a table of 2^-k (exact,
# subnormals included, 0 beyond 2^-1074). Written out so LLVM vectorizes the kernel sum
# (math.exp is a scalar libm call). Relative error < 2e-15 for x >= -40 and < 3e-14 down to the
# underflow (reassociation may merge the two parts of ln 2), checked in the tests.
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
_X_MIN = -760.0  # below this exp underflows to 0 in float64 (e^-745.2 < 2^-1075)
POW2_NEG = np.array([math.ldexp(1.0, -k) for k in range(1100)])
_FAST = {"reassoc", "contract", "nsz", "arcp"}  # lets the sums vectorize; no NaN/inf shortcuts


@numba.njit(inline="always", fastmath=_FAST)
def _exp_nonpos(x, pow2):
    x = max(x, _X_MIN)
    kf = math.floor(0.5 - x * _INV_LN2)  # x = -k ln2 + r, |r| <= ln2/2
    r = (x + kf * _LN2_HI) + kf * _LN2_LO
    p = 1.0 + r * (1.0 + r * (1 / 2 + r * (1 / 6 + r * (1 / 24 + r * (1 / 120 + r * (
        1 / 720 + r * (1 / 5040 + r * (1 / 40320 + r * (1 / 362880 + r * (1 / 3628800 + r * (
            1 / 39916800 + r * (1 / 479001600 + r * (1 / 6227020800)))))))))))))
    return p * pow2[int(kf)]


@numba.njit(cache=True, fastmath=_FAST)
def exp_nonpos(x, pow2=POW2_NEG):
    """Vector of exp(x) for x <= 0 by the kernel's exp (for tests)."""
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = _exp_nonpos(x[i], pow2)
    return out


@numba.njit(inline="always", fastmath=_FAST)
def _half_quad(tri, e0, e1, e2, e3, j):
    """0.5 ||L e_j||^2 for the lower-triangular L given row by row in ``tri`` (10 entries)."""
    z0 = tri[0] * e0[j]
    z1 = tri[1] * e0[j] + tri[2] * e1[j]
    z2 = tri[3] * e0[j] + tri[4] * e1[j] + tri[5] * e2[j]
    z3 = tri[6] * e0[j] + tri[7] * e1[j] + tri[8] * e2[j] + tri[9] * e3[j]
    return 0.5 * (z0 * z0 + z1 * z1 + z2 * z2 + z3 * z3)


@numba.njit(parallel=True, cache=True, fastmath=_FAST)
def lse_nodes(E0, E1, E2, E3, Linv, pow2, out):
    """out[node] = log sum_j exp(-0.5 ||Linv[node] e_j||^2), e_j = (E0[i0,j], .., E3[i3,j]).

    Linv (n_nodes, 4, 4) lower triangular, nodes in C order over (i0, i1, i2, i3).
    One pass sums exp(-q_j / 2) directly (every term <= 1: no overflow). If that sum is below
    1e-280 (w far in the tail: terms underflow or lose digits), the node is redone in two passes
    with the shift h = min_j q_j / 2, i.e. sum_j exp(h - q_j / 2) whose largest term is 1.
    Above 1e-280 the terms lost to underflow (< 1e-308 each) cannot change the float64 sum.
    """
    n0, n = E0.shape
    n1, n2, n3 = E1.shape[0], E2.shape[0], E3.shape[0]
    for node in numba.prange(n0 * n1 * n2 * n3):
        i3 = node % n3
        r = node // n3
        i2 = r % n2
        r = r // n2
        i1 = r % n1
        i0 = r // n1
        L = Linv[node]
        tri = (L[0, 0], L[1, 0], L[1, 1], L[2, 0], L[2, 1], L[2, 2], L[3, 0], L[3, 1], L[3, 2],
               L[3, 3])
        e0, e1, e2, e3 = E0[i0], E1[i1], E2[i2], E3[i3]
        h = 0.0
        s = 0.0
        for j in range(n):
            s += _exp_nonpos(-_half_quad(tri, e0, e1, e2, e3, j), pow2)
        if not s > 1e-280:
            h = 1e308
            for j in range(n):
                h = min(h, _half_quad(tri, e0, e1, e2, e3, j))
            s = 0.0
            for j in range(n):
                s += _exp_nonpos(h - _half_quad(tri, e0, e1, e2, e3, j), pow2)
        out[node] = math.log(s) - h
