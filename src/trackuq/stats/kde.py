"""Gaussian kernel density estimates used by the likelihoods (Eq 14) and by the figures.

The delta search needs log p_W(w_meas; delta) at every node of a 4-D grid, where node
(i1, i2, i3, i4) uses the samples (W^1_{i1}, W^2_{i2}, W^3_{i3}, W^4_{i4}) (common random
numbers, see :mod:`trackuq.track_model.local_model`). :func:`grid_logpdf` evaluates, for every node
at once, exactly what ``scipy.stats.gaussian_kde(samples_of_node, bw_method).logpdf(w)`` gives:

* ``bandwidth="full"`` (default): kernel covariance = factor^2 x the node's sample covariance
  (ddof = 1), factor = Scott's n^(-1/(d+4)) or Silverman's (n (d+2)/4)^(-1/(d+4)), d = 4 — the
  rule of scipy.stats.gaussian_kde. Per node only a 4x4 covariance (from cross-products of the
  per-channel sample rows, one small GEMM per channel pair), its Cholesky factor and a
  log-sum-exp over the samples are needed; the last runs in a numba kernel, parallel over nodes,
  one thread per node (hence bitwise reproducible whatever the thread count), with a
  vectorizable exp (Cody-Waite + polynomial, relative error < 3e-14) so the sum over samples
  runs in SIMD.
* ``bandwidth="diagonal"``: the same with the off-diagonal covariances set to zero (product
  kernel). The kernel is then separable and the sum over samples of all nodes is one GEMM
  (channels 1-2 against channels 3-4); nodes whose sum underflows are redone exactly by the
  log-sum-exp kernel.

Also the one home of the other kernel estimates: :class:`KDELogLikelihood` (the likelihood of
the output-noise PCE, Eq 29, with its exact gradient), Silverman bandwidths and the binned 1-D
estimate used by err (Eq 32) and the figures.
"""

from __future__ import annotations

import math
from math import log, pi, sqrt

import numpy as np
import scipy  # ndimage, special and stats load when first used (scipy's lazy loading)

LOG2PI = math.log(2.0 * math.pi)
BANDWIDTHS = ("full", "diagonal")
BW_METHODS = ("scott", "silverman")


def bandwidth_factor(n: int, d: int, bw_method: str = "scott") -> float:
    """scipy.stats.gaussian_kde's factor (equal weights, so n_eff = n)."""
    if bw_method == "scott":
        return n ** (-1.0 / (d + 4))
    if bw_method == "silverman":
        return (n * (d + 2) / 4.0) ** (-1.0 / (d + 4))
    raise ValueError(f"bw_method must be one of {BW_METHODS}, got {bw_method!r}")


def _node_covariances(W: list[np.ndarray]) -> np.ndarray:
    """Sample covariance (ddof 1) of every node, (n0, n1, n2, n3, 4, 4)."""
    n = W[0].shape[1]
    Wc = [w - w.mean(axis=1, keepdims=True) for w in W]
    shape = tuple(w.shape[0] for w in W)
    S = np.empty(shape + (4, 4))
    for k in range(4):
        for l in range(k, 4):
            C = (Wc[k] @ Wc[l].T) / (n - 1)  # (n_k, n_l)
            idx = [None] * 4
            idx[k] = slice(None)
            if l != k:
                idx[l] = slice(None)
                blk = C.reshape([C.shape[0] if a == k else (C.shape[1] if a == l else 1)
                                 for a in range(4)])
            else:
                blk = np.diagonal(C).reshape([C.shape[0] if a == k else 1 for a in range(4)])
            S[..., k, l] = blk
            S[..., l, k] = blk
    return S


def _check_rows(W: list[np.ndarray], w: np.ndarray) -> None:
    if len(W) != 4 or len(w) != 4:
        raise ValueError("grid_logpdf expects 4 channels of samples and a 4-vector w")
    n = W[0].shape[1]
    if n < 2 or any(x.ndim != 2 or x.shape[1] != n for x in W):
        raise ValueError("every channel's samples must be (n_grid_k, n) with the same n >= 2")


def grid_logpdf(W: list[np.ndarray], w: np.ndarray, bandwidth: str = "full",
                bw_method: str = "scott") -> np.ndarray:
    """log KDE at ``w`` for every node of the outer-product grid, shape (n0, n1, n2, n3).

    ``W[k]`` is (n_k, n): row i holds the n samples of channel k at its i-th grid value.
    Non-positive-definite node covariances (e.g. a constant channel) give NaN.
    """
    _check_rows(W, w)
    if bandwidth not in BANDWIDTHS:
        raise ValueError(f"bandwidth must be one of {BANDWIDTHS}, got {bandwidth!r}")
    n = W[0].shape[1]
    d = 4
    fac2 = bandwidth_factor(n, d, bw_method) ** 2
    E = [np.ascontiguousarray(float(w[k]) - W[k]) for k in range(4)]
    shape = tuple(x.shape[0] for x in W)
    n_nodes = int(np.prod(shape))
    if bandwidth == "diagonal":
        h = [np.sqrt(fac2 * x.var(axis=1, ddof=1)) for x in W]  # (n_k,)
        return _diag_logpdf(E, h, shape, n)
    S = _node_covariances(W).reshape(n_nodes, 4, 4) * fac2
    Linv = np.full((n_nodes, 4, 4), np.nan)
    logdet = np.full(n_nodes, np.nan)
    ok = np.all(np.isfinite(S), axis=(1, 2))
    try:
        L = np.linalg.cholesky(S[ok])
        good = np.ones(L.shape[0], bool)
    except np.linalg.LinAlgError:
        # rare: find the offending nodes one by one, keep the rest
        L = np.zeros((int(ok.sum()), 4, 4))
        good = np.zeros(L.shape[0], bool)
        for i, s in enumerate(S[ok]):
            try:
                L[i] = np.linalg.cholesky(s)
                good[i] = True
            except np.linalg.LinAlgError:
                pass
    idx = np.flatnonzero(ok)[good]
    L = L[good]
    Linv[idx] = np.linalg.inv(L)
    logdet[idx] = 2.0 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
    from trackuq.stats.kde_kernels import POW2_NEG, lse_nodes  # numba: loaded when used

    lse = np.full(n_nodes, np.nan)
    Lz = np.where(np.isfinite(Linv), Linv, 0.0)
    lse_nodes(E[0], E[1], E[2], E[3], Lz, POW2_NEG, lse)
    out = lse - math.log(n) - 0.5 * (d * LOG2PI + logdet)
    return out.reshape(shape)


def _diag_logpdf(E, h, shape, n):
    """Product Gaussian kernel; one GEMM for the whole grid, exact fallback on underflow."""
    Ks, offs = [], []
    for k in range(4):
        z = -0.5 * (E[k] / h[k][:, None]) ** 2  # (n_k, n)
        m = z.max(axis=1)
        Ks.append(np.exp(z - m[:, None]))  # each row's largest kernel is exactly 1
        offs.append(m - np.log(h[k]) - 0.5 * LOG2PI)
    n0, n1, n2, n3 = shape
    T01 = (Ks[0][:, None, :] * Ks[1][None, :, :]).reshape(n0 * n1, n)
    T23 = (Ks[2][:, None, :] * Ks[3][None, :, :]).reshape(n2 * n3, n)
    P = (T01 @ T23.T).reshape(shape)
    off = (offs[0][:, None, None, None] + offs[1][None, :, None, None]
           + offs[2][None, None, :, None] + offs[3][None, None, None, :])
    with np.errstate(divide="ignore"):
        out = np.log(P) - math.log(n) + off
    # sums below ~1e-280 lost precision (subnormals) or underflowed: redo those nodes exactly
    bad = np.flatnonzero(~(P.ravel() > 1e-280))
    if bad.size:
        from trackuq.stats.kde_kernels import POW2_NEG, lse_nodes

        out = out.ravel()
        I = np.unravel_index(bad, shape)
        Linv = np.zeros((bad.size, 4, 4))
        for k in range(4):
            Linv[:, k, k] = 1.0 / h[k][I[k]]
        sub = [np.ascontiguousarray(E[k][I[k]]) for k in range(4)]
        # evaluate node by node on a 1x1x1xm "grid" of the selected rows
        lse = np.empty(bad.size)
        one = np.empty(1)
        for t in range(bad.size):
            lse_nodes(sub[0][t:t + 1], sub[1][t:t + 1], sub[2][t:t + 1], sub[3][t:t + 1],
                      Linv[t:t + 1], POW2_NEG, one)
            lse[t] = one[0]
        logdet = 2.0 * sum(np.log(h[k][I[k]]) for k in range(4))
        out[bad] = lse - math.log(n) - 0.5 * (4 * LOG2PI + logdet)
        out = out.reshape(shape)
    return out


def logpdf_scipy(samples: np.ndarray, w: np.ndarray, bandwidth: str = "full",
                 bw_method: str = "scott") -> float:
    """Reference: log KDE at w of samples (d, n) with scipy (full) or a direct product kernel
    (diagonal), for tests and the naive method."""
    samples = np.asarray(samples, dtype=np.float64)
    if bandwidth == "full":
        kde = scipy.stats.gaussian_kde(samples, bw_method=bw_method)
        return float(kde.logpdf(np.asarray(w)[:, None])[0])
    d, n = samples.shape
    h = np.sqrt(samples.var(axis=1, ddof=1)) * bandwidth_factor(n, d, bw_method)
    z = -0.5 * np.sum(((np.asarray(w)[:, None] - samples) / h[:, None]) ** 2, axis=0)
    m = z.max()
    return float(m + np.log(np.exp(z - m).sum()) - np.log(n) - np.sum(np.log(h))
                 - 0.5 * d * LOG2PI)


def pdf_1d(samples: np.ndarray, x: np.ndarray, bw_method: str = "scott") -> np.ndarray:
    """1-D Gaussian KDE of ``samples`` on ``x``, for the figures: the estimate of
    scipy.stats.gaussian_kde (bandwidth = factor x sample std, ddof = 1), written in numpy so
    that a figure job does not import scipy.stats (docs/validation.md, "Job start and the tiny
    run, evening")."""
    samples = np.asarray(samples, dtype=np.float64).ravel()
    x = np.asarray(x, dtype=np.float64)
    n = samples.size
    # as scipy.stats.gaussian_kde, which refuses these: no bandwidth to take from the sample
    if n < 2 or not np.all(np.isfinite(samples)) or np.ptp(samples) == 0:
        raise ValueError(f"pdf_1d: a kernel estimate needs at least 2 distinct finite samples, "
                         f"got {n}")
    h = float(np.std(samples, ddof=1)) * bandwidth_factor(n, 1, bw_method)
    flat = x.ravel()
    out = np.empty(flat.size)
    step = max(1, 2_000_000 // max(n, 1))   # bounds the (points x samples) block in memory
    for k in range(0, flat.size, step):
        z = (flat[k:k + step, None] - samples[None, :]) / h
        out[k:k + step] = np.exp(-0.5 * z * z).sum(axis=1)
    return (out / (n * h * math.sqrt(2.0 * math.pi))).reshape(x.shape)


# ------------------------------------------------------------------ 1-D estimates
def silverman_bandwidth_1d(x) -> float:
    """Silverman's rule 1.06 sigma n^(-1/5) (scipy's 'silverman' factor (3n/4)^(-1/5))."""
    return float(np.std(x, ddof=1) * (0.75 * len(x)) ** -0.2)


def binned_kde_1d(x, grid: np.ndarray, bw: float) -> np.ndarray:
    """1-D Gaussian KDE of a large sample on a regular grid: linear binning, then a Gaussian
    filter (scipy.ndimage) of width bw. Samples off the grid are dropped (see err)."""
    dx = grid[1] - grid[0]
    pos = (x - grid[0]) / dx
    i = np.floor(pos).astype(np.int64)
    frac = pos - i
    ok = (i >= 0) & (i < len(grid) - 1)
    counts = (np.bincount(i[ok], 1 - frac[ok], minlength=len(grid))
              + np.bincount(i[ok] + 1, frac[ok], minlength=len(grid)))
    dens = scipy.ndimage.gaussian_filter1d(counts, bw / dx, mode="constant", truncate=8.0)
    return dens / (len(x) * dx)


# ------------------------------------------------------------------ PCE likelihood (Eq 29)
def silverman_bandwidth(n: int, m: int) -> float:
    """Isotropic Silverman bandwidth for n samples of an m-dimensional unit-covariance law,
    (4 / (n (m + 2)))^(1/(m + 4)) (Silverman 1986, Eq 4.14)."""
    return (4.0 / (n * (m + 2))) ** (1.0 / (m + 4))


class KDELogLikelihood:
    """L([y]) = sum_l ln p_eta(eta_exp_l; [y]) (Eq 29) where p_eta is the Gaussian KDE of the
    samples eta = [y] psi (psi: a fixed, re-orthonormalised CRN basis sample, (N, n)).

    With s the bandwidth, ``ln p(e) = -|e|^2/(2 s^2) + lse_k(e.eta_k/s^2 - |eta_k|^2/(2 s^2))
    - ln n - m ln(sqrt(2 pi) s)``; the argument of the log-sum-exp is one GEMM of the augmented
    matrices [e, 1] and [eta/s^2; -|eta|^2/(2 s^2)], computed in float32 by blocks of samples.
    The gradient is exact: dL/d eta_k = sum_l w_lk (e_l - eta_k)/s^2 (softmax weights w),
    dL/d[y] = (dL/d eta) psi^T.

    """

    #: keep the kernel blocks between value and gradient passes below this many bytes
    STORE_LIMIT = 400 * 2**20

    def __init__(self, eta_exp, psi, bandwidth: float | None = None, block: int = 8192,
                 dtype=np.float32):
        eta_exp = np.asarray(eta_exp, dtype=float)
        self.nu, self.m = eta_exp.shape
        self.n = psi.shape[1]
        self.s = silverman_bandwidth(self.n, self.m) if bandwidth is None else float(bandwidth)
        self.block = int(block)
        self.dtype = np.dtype(dtype)  # float32: about 2x faster, relative error ~1e-5 on L (tested)
        self._psi = np.ascontiguousarray(psi, dtype=self.dtype)
        self._e = eta_exp.T.astype(self.dtype)  # (m, nu)
        self._e_aug = np.hstack([eta_exp, np.ones((self.nu, 1))]).astype(self.dtype)  # (nu, m+1)
        s2 = self.s**2
        self._point_const = (-(eta_exp**2).sum(axis=1) / (2 * s2) - log(self.n)
                             - self.m * log(sqrt(2 * pi) * self.s))
        self._const = float(self._point_const.sum())
        self._store = self.nu * self.n * self.dtype.itemsize <= self.STORE_LIMIT

    def _aug(self, y):
        eta = np.asarray(y, dtype=self.dtype) @ self._psi  # (m, n)
        s2 = self.dtype.type(self.s**2)
        z = np.empty((self.m + 1, self.n), dtype=self.dtype)
        np.divide(eta, s2, out=z[: self.m])
        np.einsum("ij,ij->j", eta, eta, out=z[self.m])
        z[self.m] *= self.dtype.type(-0.5) / s2
        return eta, z

    def _kernel_block(self, z, sl):
        d = self._e_aug @ z[:, sl]  # (nu, b)
        mx = d.max(axis=1)
        d -= mx[:, None]
        # terms below e^-80 of the largest are negligible; clipping avoids float32 denormals,
        # which made exp() 4x slower
        np.maximum(d, self.dtype.type(-80.0), out=d)
        np.exp(d, out=d)
        return mx.astype(np.float64), d

    def _lse(self, z, keep):
        parts, kept = [], []
        for s0 in range(0, self.n, self.block):
            sl = slice(s0, min(self.n, s0 + self.block))
            mx, d = self._kernel_block(z, sl)
            parts.append(mx + np.log(d.sum(axis=1, dtype=np.float64)))
            if keep:
                kept.append((sl, mx, d))
        lse = scipy.special.logsumexp(np.stack(parts), axis=0)  # (nu,)
        return lse, kept

    def pointwise(self, y) -> np.ndarray:
        """ln p_eta(eta_exp_l; [y]) for every point l, shape (nu,)."""
        _, z = self._aug(y)
        lse, _ = self._lse(z, keep=False)
        return lse + self._point_const

    def value(self, y) -> float:
        _, z = self._aug(y)
        lse, _ = self._lse(z, keep=False)
        return float(lse.sum() + self._const)

    __call__ = value

    def value_and_grad(self, y) -> tuple[float, np.ndarray]:
        eta, z = self._aug(y)
        lse, kept = self._lse(z, keep=self._store)
        if not kept:  # too large to keep: recompute the kernel blocks
            kept = [(slice(s0, min(self.n, s0 + self.block)), *self._kernel_block(
                z, slice(s0, min(self.n, s0 + self.block)))) for s0 in range(0, self.n, self.block)]
        grad = np.zeros((self.m, self._psi.shape[0]))
        inv_s2 = 1.0 / self.s**2
        for sl, mx, d in kept:
            # softmax weights w = d * exp(mx - lse) row-wise: fold the scale into the left factor
            scale = np.exp(mx - lse).astype(self.dtype)  # (nu,)
            left = np.vstack([self._e * scale, scale])  # (m+1, nu)
            ew = left @ d  # (m+1, b): rows 0..m-1 = sum_l w_lk e_l, row m = sum_l w_lk
            g_eta = (ew[: self.m] - eta[:, sl] * ew[self.m]) * self.dtype.type(inv_s2)
            # (psi_blk @ g_eta^T)^T: this layout is the fast BLAS path for K >> N (measured)
            grad += (self._psi[:, sl] @ g_eta.T).T
        return float(lse.sum() + self._const), grad
