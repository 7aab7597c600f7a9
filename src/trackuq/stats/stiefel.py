"""Optimisation on the compact Stiefel manifold {[y] in R^{m x N}: [y][y]^T = I_m}.

Used by the output-noise identification (paper Eq 28: the rows of the PCE coefficient matrix
[y] are orthonormal), but generic: a retraction, the tangent projection, Haar sampling, a
random-search start and a Riemannian gradient ascent with Barzilai-Borwein steps and Armijo
backtracking (Absil, Mahony & Sepulchre 2008, *Optimization Algorithms on Matrix Manifolds*,
sections 3.6 and 4.2; Wen & Yin 2013, Math. Program. 142, for the BB steps on this manifold).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from math import sqrt

import numpy as np


def polar_retraction(z) -> np.ndarray:
    """Closest matrix with orthonormal rows (polar factor U V^T of the thin SVD)."""
    u, _, vt = np.linalg.svd(z, full_matrices=False)
    return u @ vt


def tangent_projection(y, g) -> np.ndarray:
    """Project a Euclidean gradient g onto the tangent space at y: g - sym(g y^T) y."""
    s = g @ y.T
    return g - 0.5 * (s + s.T) @ y


def random_stiefel(m: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """A Haar-distributed point of the manifold."""
    return polar_retraction(rng.standard_normal((m, n)))


def random_search(f: Callable, y0, rng: np.random.Generator, n_global: int, n_local: int,
                  step: float = 0.3) -> tuple[np.ndarray, float]:
    """Start point: the best of y0, ``n_global`` uniform trials, then ``n_local`` trials around
    the incumbent (Gaussian perturbation + polar retraction, step halved every 20 trials)."""
    m, n = y0.shape
    best, f_best = y0, f(y0)
    for _ in range(n_global):
        y = random_stiefel(m, n, rng)
        fy = f(y)
        if fy > f_best:
            best, f_best = y, fy
    for k in range(n_local):
        y = polar_retraction(best + step * rng.standard_normal((m, n)) / sqrt(n))
        fy = f(y)
        if fy > f_best:
            best, f_best = y, fy
        if (k + 1) % 20 == 0:
            step *= 0.5
    return best, f_best


@dataclass
class AscentResult:
    y: np.ndarray
    value: float
    n_iter: int
    history: list[float]


def riemannian_ascent(fg: Callable, y, max_iter: int, rel_tol: float = 1e-6,
                      armijo: float = 1e-4, t0: float = 1e-2,
                      monitor: Callable | None = None) -> AscentResult:
    """Maximise f on the manifold: Riemannian gradient (tangent projection), Barzilai-Borwein
    step length, Armijo backtracking along the polar retraction. ``fg(y) -> (f, Euclidean
    grad)``; ``monitor(y)``, if given, is called on the start and on every accepted iterate
    (diagnostics that score the iterates on other data)."""
    f, g = fg(y)
    xi = tangent_projection(y, g)
    t = t0
    if monitor is not None:
        monitor(y)
    history = [f]
    prev = None
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 (it is reported after the loop)
        if prev is not None:
            dy, dxi = y - prev[0], xi - prev[1]
            sy = abs(float((dy * dxi).sum()))
            if sy > 0:
                t = min(max(float((dy * dy).sum()) / sy, 1e-6), 10.0)
        g2 = float((xi * xi).sum())
        if g2 == 0.0:
            break
        while True:
            y_new = polar_retraction(y + t * xi)
            f_new, g_new = fg(y_new)
            if f_new >= f + armijo * t * g2 or t < 1e-10:
                break
            t *= 0.3
        if f_new < f:  # no ascent possible at this resolution
            break
        prev = (y, xi)
        gain = (f_new - f) / max(1.0, abs(f))
        y, f = y_new, f_new
        xi = tangent_projection(y, g_new)
        history.append(f)
        if monitor is not None:
            monitor(y)
        if gain < rel_tol:
            break
    return AscentResult(y, f, it, history)

