"""Maintenance forecast: when will the exceedance probability of a stretch reach the risk level?

For an event E (one indicator c_j > c*_j, or "any": at least one indicator above its threshold
on the same realization), P(E at t) >= r (the risk level) exactly when the (1 - r)-quantile
q(t) of the ratio R = C_mod / c* (for "any": R = max_j C_j_mod / c*_j) is at least 1. The
forecast therefore follows one number per inspection: q_k, the (1 - r)-quantile of R at
inspection k, and asks when q(t) reaches 1.

Estimating q_k
--------------
ln R at inspection k has sample mean m_k and standard deviation s_k over its realizations; the
standardised residuals z = (ln R - m_k) / s_k of every inspection are pooled (a location-scale
family in ln R, the shape kept empirical: the non-Gaussian law the output noise gives carries
over), zeta = their (1 - r)-quantile, and ln q_k = m_k + s_k zeta. Its Monte-Carlo variance is
v_k = s_k^2 (1 + zeta^2 / 2) / n_k (delta method, normal approximation), plus, for an
inspection decided on the fast train model, the variance of that model's inspection effect
(``extra_var``; trackuq.decisions.screening.inspection_effect_var): an error common to all
the inspection's realizations, which no number of them averages out.

Trend forms, weighted out of sample
-----------------------------------
y_k = g_lambda(q_k) = a + b f(t_k) + e_k, g_lambda the Box-Cox transform, t in years since
the first inspection used (after the last maintenance: ``since``, or a detected reset). The
threshold is g(1) = 0 for every form. Forms: "log" (lambda 0, f = t), "sqrt" (0.5), "linear"
(1, linear in C), "accelerating" (lambda 0, f = T (exp(t / T) - 1)) and "saturating" (lambda 0,
f = T (1 - exp(-t / T))), T a multiple of the span (SHAPE_SCALES); each (form, T) is a member
of an ensemble. b is the initial rate in every ln q form.

*Between-inspection deviations*: e = u + MC noise, u an AR(1) process in continuous time
(correlation phi per month between inspections one month apart, up to 0.98: a wander that may
outlast the data), Cov(e) = sigma^2 R(phi) + diag(v). Each member is fitted by generalized
least squares on a grid of (sigma^2, phi), the cells weighted by their restricted likelihood
(flat prior on the coefficients, log-uniform on sigma^2, uniform on the phi grid): the band
integrates over the covariance, not a plug-in.

*Choice between forms*: each member is fitted on the first K_fit = max(3, ceil(K / 2))
inspections and predicts the others; its score is the log predictive density of the
held-out ln q (the joint predictive law given the fitted residuals, a mixture over the grid;
Jacobian to the common ln q scale). The draws of the band are shared among the members in
proportion to prior weight x exp(score) (pseudo Bayesian model averaging; the prior gives a
third each to the straight, the up-bending and the down-bending trends in ln q), and a form on
the early side (log, accelerating) keeps at least FORM_FLOOR of them even when it fails the
lack-of-fit tests (the half-split backtest is blind to an acceleration that develops late; the
floor widens the band's early end, the dangerous side): the choice is carried into the band.
The bent forms join only when the backtest has MIN_HELD_OUT_BENT held-out inspections.
*Lack of fit*: a member fails if the posterior-predictive p-value of the
held-out errors' Mahalanobis distance, or the z-test of a quadratic term added to it, is below
lack_of_fit_level / 2; no passing member: status ``lack_of_fit``, and the band then mixes every
member by prior weight x exp(score) (the same floor), so that a crossing the data show is not
left without a band, on the dangerous side (figures: docs/validation.md, Forecast). With 3
inspections there is no backtest: the "log" form is used and the answer carries a warning.

*Unlogged resets*: before the fit, a change-point test for a step down of ln q
(:func:`detect_reset`); when it fires, the forecast uses the inspections after the step and
the row says "probably maintained" between the two inspections.

*Line-wide prior*: trackuq.decisions.line_model gives each stretch a normal prior on the rate b
from the other stretches of its curvature class (empirical Bayes); it enters every member's
fit (scaled to its Box-Cox scale).

*Horizon*: the forecast reaches HORIZON_FACTOR times the span of the fitted data after the last
inspection, or of the line prior's data if that is longer, never beyond ``horizon_years``
(``extend_horizon`` lifts the cap).

Prediction band
---------------
The forecast date is the first future inspection (at the median spacing of the past ones) at
which q reaches 1, on the track as it will be then: trend plus the AR(1) deviation continued
from the fitted residuals. Each of ``n_draws`` predictive draws picks a member (by its weight),
a covariance cell (by its posterior weight), the coefficients from their normal law given the
cell (with the line prior if any), the future deviations from their conditional law given the
past residuals, and the pooled quantile zeta from its order-statistic law; the date is the
median of the draws' first crossings, the band the interval holding ``band`` of them with
``band_early_tail`` before band_low and the rest after band_high (the early end at the stricter
tail: a date too late is worse than one too early; an end beyond the horizon is left empty).
*A date needs a rise*: a row below its limit gets a date only when the straight trend in ln q
rises significantly (:func:`rise_p` below ``rise_level``, the AR(1) wander's variance
included); otherwise its status is ``no_significant_rise`` and only the band is given (on a
flat history a wander drifting up over a short record reads as a crossing trend). A row
whose last inspection is above the risk level or undecided
takes the band with the latent state at the last inspection as its first point (a draw
already at the limit crosses then: the limit may already be reached).

What the band contains: the between-inspection scatter and its serial correlation, the trend's
estimation uncertainty, the uncertainty of the covariance, the uncertainty of the form (the
ensemble), the Monte-Carlo noise and the estimation uncertainty of zeta; the spread of the
realizations themselves, hence the output noise B_out (Eq 20) and the local model's delta,
enters q_k. delta's and B_out's *estimation* uncertainty are in the band only when the
realizations carry them (the local model drawing delta per realization, the output noise drawn
from replicate models); otherwise the band treats delta and the B_out model as known.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pandas as pd
import scipy  # its submodules load when first used (scipy's lazy loading)

from trackuq.decisions.evolution import YEAR, StretchEvolution
from trackuq.decisions.exceedance import (
    ANY,
    decision_options,
    exceedance_table,
    realizations_to_certify_below,
)
from trackuq.errors import DataError
from trackuq.settings import SectionSettings

#: Forecast statuses of a (stretch, indicator), in ranking order (most urgent first); they
#: speak of the current state (the last inspection) and the trend since the last maintenance:
#: ``already_exceeded`` the last inspection decided "above"; ``undecided`` the risk level lies
#: inside its interval; ``forecast`` / ``beyond_horizon`` below now and the trend reaches the
#: risk level within / not within the supported horizon; ``lack_of_fit`` below now and no trend
#: form fits (its band, when it crosses, mixes every form by its backtest); ``no_trend`` below
#: now (or not inspected since a maintenance) and too few inspections since the last maintenance
#: for a trend; ``no_significant_rise`` below now, the trend's predictive median reaches the
#: risk level within the horizon but the rise since the last maintenance is not significant at
#: ``rise_level`` (no date is named; the band is kept, its early end the action's date).
STATUSES = ("already_exceeded", "undecided", "forecast", "lack_of_fit", "no_trend",
            "no_significant_rise", "beyond_horizon")
#: What the trend of the inspections since the last maintenance gave (column ``trend``).
TREND_CODES = ("forecast", "no_significant_rise", "beyond_horizon", "lack_of_fit",
               "too_few_inspections", "not_inspected_since_maintenance")
MIN_INSPECTIONS = 3


@dataclass(frozen=True)
class ForecastSettings(SectionSettings):
    """Config section ``evolution``: decisions and forecast."""

    SECTION: ClassVar[str] = "evolution"
    risk_level: float
    confidence: float
    interval: str
    horizon_years: float
    extend_horizon: bool
    band: float
    band_early_tail: float
    rise_level: float
    n_draws: int
    lack_of_fit_level: float
    tail_model: bool
    tail_fraction: float
    gof_level: float

    def __post_init__(self):
        if not self.band_early_tail < 1.0 - self.band:
            raise DataError(f"evolution.band_early_tail: {self.band_early_tail!r} with band "
                            f"{self.band!r}; expected below 1 - band = {1.0 - self.band:.4g} "
                            "(the share of the draws before band_low, out of the two tails)")

    def band_quantiles(self) -> tuple[float, float]:
        """Quantiles of the crossing draws at band_low and band_high: band_early_tail of the
        draws lie before band_low (the dangerous side), 1 - band - band_early_tail after
        band_high; ``band`` is the total level."""
        return self.band_early_tail, self.band_early_tail + self.band


# --------------------------------------------------------------------------------------------
# Quantile series


def _boxcox(q, lam: float):
    q = np.asarray(q, dtype=float)
    return np.log(q) if lam == 0.0 else (q ** lam - 1.0) / lam


def _boxcox_inv(y, lam: float):
    y = np.asarray(y, dtype=float)
    if lam == 0.0:
        return np.exp(y)
    return np.clip(1.0 + lam * y, 0.0, None) ** (1.0 / lam)


@dataclass(frozen=True)
class QuantileSeries:
    """ln R statistics per inspection of one event and the pooled standardised residuals."""

    m: np.ndarray  # (K,) mean of ln R
    s: np.ndarray  # (K,) std of ln R (0: no spread)
    n: np.ndarray  # (K,) realizations
    z: np.ndarray  # pooled standardised residuals (inspections with spread)
    risk_level: float
    extra_var: np.ndarray | None = None  # (K,) added variance of ln q (None: none)

    def zeta(self, z=None) -> float:
        if z is None:
            if "_zeta" not in self.__dict__:
                object.__setattr__(self, "_zeta", self.zeta(self.z))
            return self.__dict__["_zeta"]
        return float(np.quantile(z, 1.0 - self.risk_level)) if len(z) else 0.0

    def log_q(self, zeta=None) -> np.ndarray:
        return self.m + self.s * (self.zeta() if zeta is None else zeta)

    def mc_var_log_q(self) -> np.ndarray:
        zeta = self.zeta()
        v = self.s ** 2 * (1.0 + zeta ** 2 / 2.0) / self.n
        return v if self.extra_var is None else v + self.extra_var


def quantile_series(log_ratios, risk_level: float, extra_var=None) -> QuantileSeries:
    """From per-inspection arrays of ln R (one value per realization); ``extra_var`` (K,) a
    variance of each ln q beyond its Monte-Carlo one (a screened inspection's)."""
    m, s, n, zs = [], [], [], []
    for r in log_ratios:
        r = np.asarray(r, dtype=float)
        mk = r.mean()
        sk = r.std(ddof=1) if r.size > 1 else 0.0
        if sk <= 1e-12 * max(1.0, abs(mk)):
            sk = 0.0
        else:
            zs.append((r - mk) / sk)
        m.append(mk)
        s.append(sk)
        n.append(r.size)
    z = np.concatenate(zs) if zs else np.zeros(0)
    if extra_var is not None:
        extra_var = np.asarray(extra_var, float)
        if extra_var.shape != (len(m),) or not np.all(np.isfinite(extra_var)) or (
                extra_var < 0).any():
            raise ValueError(f"quantile_series: extra_var {extra_var}; expected {len(m)} "
                             f"finite values >= 0")
    return QuantileSeries(np.array(m), np.array(s), np.array(n, float), z, risk_level,
                          extra_var)


# --------------------------------------------------------------------------------------------
# Trend forms, their generalized-least-squares fit over the covariance grid


#: Trend forms: Box-Cox exponent of q and the shape of the second basis function.
FORMS = {"log": 0.0, "sqrt": 0.5, "linear": 1.0, "accelerating": 0.0, "saturating": 0.0}
FORM_WORDS = {"log": "linear in ln C", "sqrt": "linear in sqrt(C)", "linear": "linear in C",
              "accelerating": "accelerating in ln C", "saturating": "saturating in ln C"}
#: Time scales T of the accelerating (T (exp(t / T) - 1)) and saturating (T (1 - exp(-t / T)))
#: shapes, as multiples of the fitted span; an estimate: from a mild bend (1.4 spans) to a
#: strong one (a third of the span). Each (form, T) is one member of the ensemble.
SHAPE_SCALES = {"accelerating": (0.35, 0.7, 1.4), "saturating": (0.35, 0.7, 1.4)}
FORM_PRIOR = {"log": 1 / 3, "sqrt": 1 / 9, "linear": 1 / 9, "accelerating": 1 / 3,
              "saturating": 1 / 9}
#: AR(1) correlation of the between-inspection deviations over one month, grid of its posterior
#: (an estimate spanning independent to strongly correlated inspections). It reaches 0.98 (a
#: correlation time of about four years), a persistence a short history cannot rule out: the
#: band then integrates over a wander that outlasts the data (docs/validation.md, Forecast).
PHI_GRID = np.array([0.0, 0.5, 0.8, 0.9, 0.95, 0.98])
#: Variance of the between-inspection deviation in the transformed scale, grid (log-uniform
#: prior): standard deviations from 0.2 % to 100 %.
SIG2_GRID = np.logspace(np.log10(4e-6), 0.0, 12)
MONTH = 1.0 / 12.0
#: Least share of the predictive draws of a form on the early side (FLOOR_FORMS), whether or
#: not it passes the lack-of-fit tests; an estimate, checked by the calibration's early misses.
FORM_FLOOR = 0.1
FLOOR_FORMS = ("log", "accelerating")
#: Held-out inspections the backtest needs before the bent forms join the ensemble.
MIN_HELD_OUT_BENT = 3
#: The supported horizon is this many times the span of the fitted data (since the last
#: maintenance) or of the line-wide prior's data; an estimate, checked by the calibration's
#: coverage of true dates within it.
HORIZON_FACTOR = 2.0
#: Significance level of the reset (change-point) test; an estimate, checked by the false
#: detections on steady generated histories.
RESET_LEVEL = 0.01


def _shape(form: str, scale: float | None, t, t0: float, span: float) -> np.ndarray:
    x = np.asarray(t, dtype=float) - t0
    if form == "accelerating":
        big_t = scale * span
        return big_t * np.expm1(x / big_t)
    if form == "saturating":
        big_t = scale * span
        return -big_t * np.expm1(-x / big_t)
    return x


@dataclass(frozen=True)
class Member:
    """One trend of the ensemble: a form and, for a bent form, its time scale."""

    form: str
    scale: float | None
    prior_weight: float

    @property
    def lam(self) -> float:
        return FORMS[self.form]


def members() -> list[Member]:
    """The ensemble with its prior weights: one third each to the straight trend in ln q, to
    the trends that bend up in ln q (accelerating) and to those that bend down (sqrt, linear,
    saturating: concave in ln q), so that the prior leans to neither side of the date."""
    out = []
    for form, share in FORM_PRIOR.items():
        scales = SHAPE_SCALES.get(form, (None,))
        out += [Member(form, s, share / len(scales)) for s in scales]
    return out


@dataclass(frozen=True)
class SlopePrior:
    """Line-wide normal prior on the initial rate of ln q per year (trackuq.decisions.line_model);
    ``support_years`` the span of the line's data it comes from."""

    mean: float
    var: float
    support_years: float = 0.0


@dataclass(frozen=True)
class GridFit:
    """GLS fit of one member on the (sigma^2, phi) grid: per cell c (flattened)."""

    x: np.ndarray        # (K, 2) design
    y: np.ndarray        # (K,)
    sig2: np.ndarray     # (C,)
    phi: np.ndarray      # (C,)
    weight: np.ndarray   # (C,) posterior weight of the cell
    beta: np.ndarray     # (C, 2)
    a_inv: np.ndarray    # (C, 2, 2) posterior covariance of beta given the cell
    s_inv: np.ndarray    # (C, K, K)
    log_ml: float        # log marginal (restricted) likelihood, grid-averaged
    ll: np.ndarray | None = None   # (C,) restricted log-likelihood of each cell


def _corr(ta, tb, phi) -> np.ndarray:
    """AR(1) correlation phi^(|ta - tb| / month), phi of shape (C,)."""
    lag = np.abs(np.subtract.outer(np.asarray(ta, float), np.asarray(tb, float))) / MONTH
    with np.errstate(divide="ignore"):
        return np.where(lag[None] == 0.0, 1.0, phi[:, None, None] ** lag[None])


def grid_fit(x, y, v, t, prior: SlopePrior | None = None) -> GridFit:
    """Generalized least squares under Cov(e) = sigma^2 R(phi) + diag(v) on every grid cell,
    flat prior on the intercept (and the slope without a line prior); the cells weighted by
    their restricted likelihood (the integrated likelihood of the covariance parameters)."""
    phi = np.repeat(PHI_GRID, SIG2_GRID.size)
    sig2 = np.tile(SIG2_GRID, PHI_GRID.size)
    cov = sig2[:, None, None] * _corr(t, t, phi) + np.diag(v)[None]
    chol = np.linalg.cholesky(cov)
    s_inv = np.linalg.inv(cov)
    xts = np.einsum("ki,ckl->cil", x, s_inv)
    a = xts @ x
    b = xts @ y
    if prior is not None:
        a[:, 1, 1] += 1.0 / prior.var
        b[:, 1] += prior.mean / prior.var
    a_inv = np.linalg.inv(a)
    beta = np.einsum("cij,cj->ci", a_inv, b)
    r = y[None] - beta @ x.T
    quad = np.einsum("ck,ckl,cl->c", r, s_inv, r)
    if prior is not None:
        quad += (beta[:, 1] - prior.mean) ** 2 / prior.var
    logdet = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
    ll = -0.5 * (logdet + np.linalg.slogdet(a)[1] + quad)
    top = ll.max()
    w = np.exp(ll - top)
    log_ml = float(top + np.log(w.mean()))
    return GridFit(x, y, sig2, phi, w / w.sum(), beta, a_inv, s_inv, log_ml, ll)


def _conditional(fit: GridFit, t_obs, t_new, v_new=None):
    """Per cell: kriging weights of the new deviations on the residuals, the new design's
    correction, and the conditional covariance of the new values (parameter uncertainty
    included); v_new adds Monte-Carlo noise (for observations)."""
    c_no = fit.sig2[:, None, None] * _corr(t_new, t_obs, fit.phi)
    c_nn = fit.sig2[:, None, None] * _corr(t_new, t_new, fit.phi)
    if v_new is not None:
        c_nn = c_nn + np.diag(v_new)[None]
    krig = c_no @ fit.s_inv                                   # (C, H, K)
    cond = c_nn - krig @ np.swapaxes(c_no, 1, 2)
    return krig, cond


@dataclass(frozen=True)
class FormCheck:
    name: str
    score: float          # log predictive density of held-out ln q (nan: no backtest)
    p_backtest: float
    p_curvature: float
    coverage: float       # held-out points inside their `band` prediction interval
    passed: bool
    weight: float = 0.0   # share of the predictive draws given to the form


def _member_y(series: QuantileSeries, lam: float):
    log_q = series.log_q()
    y = _boxcox(np.exp(log_q), lam)
    v = np.exp(2.0 * lam * log_q) * series.mc_var_log_q()
    return y, np.maximum(v, 1e-10), log_q


def _design(member: Member, t, t0: float, span: float) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    return np.column_stack([np.ones_like(t), _shape(member.form, member.scale, t, t0, span)])


def _prior_for(member: Member, prior: SlopePrior | None, log_q=None):
    """The line-wide rate of ln q as a prior on the member's rate coefficient: in the Box-Cox
    scale g_lambda the rate is q^lambda d ln q / dt, taken at the data's geometric mean q."""
    if prior is None or member.lam == 0.0:
        return prior
    scale = float(np.exp(member.lam * np.mean(log_q)))
    return SlopePrior(prior.mean * scale, prior.var * scale ** 2, prior.support_years)


def _span(t, prior: SlopePrior | None) -> float:
    """Span setting the bent shapes' time scales: the data's, or the line prior's if longer."""
    return max(float(t[-1] - t[0]), prior.support_years if prior is not None else 0.0)


def backtest_member(member: Member, t, series: QuantileSeries, k_fit: int,
                    band: tuple[float, float], prior: SlopePrior | None = None):
    """Fit on the first k_fit inspections, predict the rest (their joint predictive law, a
    mixture over the covariance grid): log predictive density of the held-out ln q, its
    posterior-predictive p-value (Mahalanobis distance) and the pointwise band coverage.
    ``band``: the date band's quantiles (ForecastSettings.band_quantiles); a high q is an
    early date, so a held-out point's interval leaves the early tail above it."""
    y, v, log_q = _member_y(series, member.lam)
    t0, span = float(t[0]), _span(t, prior)
    x = _design(member, t, t0, span)
    fit = grid_fit(x[:k_fit], y[:k_fit], v[:k_fit], t[:k_fit],
                   _prior_for(member, prior, log_q[:k_fit]))
    krig, cond = _conditional(fit, t[:k_fit], t[k_fit:], v[k_fit:])
    r = y[None, :k_fit] - fit.beta @ x[:k_fit].T
    mean = fit.beta @ x[k_fit:].T + np.einsum("chk,ck->ch", krig, r)
    xh = x[None, k_fit:] - krig @ x[:k_fit]                   # (C, H, p)
    cov = cond + xh @ fit.a_inv @ np.swapaxes(xh, 1, 2)
    err = y[None, k_fit:] - mean
    chol = np.linalg.cholesky(cov)
    white = np.linalg.solve(chol, err[..., None])[..., 0]
    d2 = (white ** 2).sum(axis=1)
    h = err.shape[1]
    logdet = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
    logp = -0.5 * (d2 + logdet + h * np.log(2 * np.pi))
    keep = fit.weight > 0
    lpd = float(np.log(np.sum(fit.weight[keep] * np.exp(logp[keep] - logp[keep].max())))
                + logp[keep].max())
    lpd += float(member.lam * log_q[k_fit:].sum())            # Jacobian to the ln q scale
    p_bt = float(np.sum(fit.weight * scipy.stats.chi2.sf(d2, h)))
    sd = np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
    below, above = scipy.stats.norm.ppf(1.0 - band[1]), scipy.stats.norm.isf(band[0])
    inside = (err >= below * sd) & (err <= above * sd)
    coverage = float(np.sum(fit.weight * np.mean(inside, axis=1)))
    return lpd, p_bt, coverage


def curvature_p(member: Member, t, series: QuantileSeries) -> float:
    """Two-sided test of a quadratic term added to the member, at its most likely covariance
    cell (correlated deviations are not taken for curvature)."""
    y, v, _ = _member_y(series, member.lam)
    t0, span = float(t[0]), float(t[-1] - t[0])
    x = _design(member, t, t0, span)
    fit = grid_fit(x, y, v, t)
    c = int(np.argmax(fit.weight))
    tc = (np.asarray(t) - np.mean(t)) / max(span, 1e-9)
    x3 = np.column_stack([x, tc ** 2])
    s_inv = fit.s_inv[c]
    a_inv = np.linalg.inv(x3.T @ s_inv @ x3)
    beta = a_inv @ x3.T @ s_inv @ y
    return float(2.0 * scipy.stats.norm.sf(abs(beta[2]) / np.sqrt(a_inv[2, 2])))


def rise_p(t, series: QuantileSeries, prior: SlopePrior | None = None) -> float:
    """Posterior probability that the straight trend in ln q does not rise (rate <= 0), mixed
    over the covariance grid's posterior; with the flat prior on the rate it is the one-sided
    p-value of the GLS z-test, the AR(1) wander's variance included (with a line prior it
    borrows the line's rate). Small: a significant degradation."""
    y, v, log_q = _member_y(series, 0.0)
    t = np.asarray(t, dtype=float)
    x = np.column_stack([np.ones_like(t), t - t[0]])
    fit = grid_fit(x, y, v, t, prior)
    return float(np.sum(fit.weight * scipy.stats.norm.sf(
        fit.beta[:, 1] / np.sqrt(fit.a_inv[:, 1, 1]))))


def backtest_split(k: int) -> int:
    """Inspections the backtest fits on (the rest are predicted)."""
    return max(MIN_INSPECTIONS, -(-k // 2))


# --------------------------------------------------------------------------------------------
# Unlogged resets


@dataclass(frozen=True)
class Reset:
    """A step down detected in the quantile series: the first inspection after it."""

    index: int
    p_value: float
    step: float   # fitted step of ln q


def detect_reset(t, series: QuantileSeries, rng: np.random.Generator, level: float = RESET_LEVEL,
                 n_null: int = 4000) -> Reset | None:
    """Change-point test for a step down of ln q (a maintenance the data do not log).

    Model: ln q_k = a + b t_k + c 1[k >= j] + e, e with the covariance of the log-linear fit
    without a step (its most likely cell on the grid; a step inflates that covariance, which
    makes the test conservative, never anti-conservative). For every split j (at least 2
    inspections before, 3 after) the GLS z-statistic of c; the statistic is the smallest z,
    its null law the same minimum over white noise through the same whitened designs (exact
    for Gaussian e, by simulation). Detected when the p-value is below ``level``; returns the
    split of the smallest z.
    """
    t = np.asarray(t, dtype=float)
    k = len(t)
    splits = np.arange(2, k - 2)
    if splits.size == 0:
        return None
    y, v, _ = _member_y(series, 0.0)
    x = np.column_stack([np.ones(k), t - t[0]])
    fit = grid_fit(x, y, v, t)
    cov = np.linalg.inv(fit.s_inv[int(np.argmax(fit.weight))])
    w = np.linalg.inv(np.linalg.cholesky(cov))               # whitening: w cov w' = I
    yw, xw = w @ y, w @ x
    # z_j = g_j' yw with g_j the whitened contrast of the step column after projecting out x
    proj = np.eye(k) - xw @ np.linalg.pinv(xw)
    steps = (np.arange(k)[None, :] >= splits[:, None]).astype(float) @ w.T   # (J, K)
    res = steps @ proj                                          # (J, K)
    norm = np.sqrt((res ** 2).sum(axis=1))
    ok = norm > 1e-9
    if not ok.any():
        return None
    g = res[ok] / norm[ok, None]
    z = g @ yw
    j = int(np.argmin(z))
    null = (rng.standard_normal((n_null, k)) @ g.T).min(axis=1)
    p = float((1 + np.sum(null <= z[j])) / (n_null + 1))
    if p >= level:
        return None
    return Reset(int(splits[ok][j]), p, float(z[j] / norm[ok][j]))


# --------------------------------------------------------------------------------------------
# Forecast of one event


@dataclass(frozen=True)
class EventForecast:
    status: str | None       # forecast / beyond_horizon / lack_of_fit (decisions come first)
    years: float             # predictive median of the first crossing (inf: beyond horizon)
    band_years: tuple[float, float]
    form: str
    checks: tuple[FormCheck, ...]
    horizon_years: float     # horizon used (after the last inspection)
    supported_years: float   # lead the data (and the line-wide prior) support
    backtest_lead_years: float
    curve: pd.DataFrame      # years, q_model, q_low, q_high, p_model, p_low, p_high
    warnings: tuple[str, ...]
    start: int = 0           # first inspection of the fitted series (after a detected reset)
    reset: Reset | None = None
    # the same band with the track's state at the last inspection as its first point: a
    # draw already at the limit then crosses "at the last inspection" (or before it); the band
    # of a row whose last inspection is above the risk level or undecided
    years_now: float = np.nan
    band_now_years: tuple[float, float] = (np.nan, np.nan)
    p_rise: float = np.nan   # rise_p of the fitted series


def _pooled_sf(z: np.ndarray, u: np.ndarray) -> np.ndarray:
    """P(Z > u) for the pooled standardised residuals, kernel-smoothed (Gaussian kernel,
    Silverman's bandwidth) so that the drawn curve is smooth; for the figure only."""
    u = np.asarray(u, dtype=float)
    if z.size < 2:
        return (u < 0).astype(float)
    h = 1.06 * max(float(np.std(z)), 1e-6) * z.size ** -0.2
    zz = z if z.size <= 400 else np.quantile(z, (np.arange(400) + 0.5) / 400)
    return scipy.stats.norm.sf((u[:, None] - zz[None, :]) / h).mean(axis=1)


def _subseries(series: QuantileSeries, start: int) -> QuantileSeries:
    extra = None if series.extra_var is None else series.extra_var[start:]
    return QuantileSeries(series.m[start:], series.s[start:], series.n[start:], series.z,
                          series.risk_level, extra)


def _draw_member(member: Member, t, series: QuantileSeries, t_future, t_curve, n: int,
                 prior, rng):
    """n predictive draws of one member: the covariance cell from its posterior, the
    coefficients from their normal law given the cell, the future deviations from their AR(1)
    law given the past residuals, the pooled quantile zeta from its order-statistic law."""
    y, v, log_q = _member_y(series, member.lam)
    t0, span = float(t[0]), _span(t, prior)
    x = _design(member, t, t0, span)
    fit = grid_fit(x, y, v, t, _prior_for(member, prior, log_q))
    xf = _design(member, t_future, t0, span)
    xc = _design(member, t_curve, t0, span)
    cells = rng.choice(fit.weight.size, size=n, p=fit.weight)
    paths = np.empty((n, len(t_future)))
    trend = np.empty((n, len(t_curve)))
    for c in np.unique(cells):
        idx = np.flatnonzero(cells == c)
        one = GridFit(fit.x, fit.y, fit.sig2[[c]], fit.phi[[c]], fit.weight[[c]], fit.beta[[c]],
                      fit.a_inv[[c]], fit.s_inv[[c]], fit.log_ml)
        krig, cond = _conditional(one, t, t_future)
        beta = fit.beta[c] + rng.standard_normal((idx.size, x.shape[1])) @ np.linalg.cholesky(
            fit.a_inv[c]).T
        resid = y[None] - beta @ x.T
        jitter = 1e-12 * np.eye(len(t_future))
        lc = np.linalg.cholesky(cond[0] + jitter)
        paths[idx] = (beta @ xf.T + resid @ krig[0].T
                      + rng.standard_normal((idx.size, len(t_future))) @ lc.T)
        trend[idx] = beta @ xc.T
    # the pooled quantile zeta: the sample quantile's order-statistic law shifts ln q by
    # s_last (zeta_b - zeta); near the threshold (q = 1) the same shift in every form's scale
    z = np.sort(series.z)
    if z.size:
        zeta = series.zeta()
        order = rng.binomial(z.size, 1.0 - series.risk_level, size=n).clip(0, z.size - 1)
        shift = float(series.s[-1]) * (z[order] - zeta)
        paths += shift[:, None]
        trend += shift[:, None]
    # the curve for the figure: q beyond 1e6 times the limit is off any scale shown
    return paths, _boxcox_inv(np.minimum(trend, _boxcox(1e6, member.lam)), member.lam)


def crossing_band(crossings, settings: ForecastSettings) -> tuple[float, float, float]:
    """(median, band_low, band_high) of the draws' first crossing times (inf: none within the
    horizon), by order statistic so that inf stays inf; band_low leaves band_early_tail of the
    draws before it, band_high 1 - band - band_early_tail after it."""
    srt = np.sort(np.asarray(crossings, dtype=float))
    n = srt.size
    return tuple(float(srt[min(n - 1, int(np.floor(p * (n - 1) + 0.5)))])
                 for p in (0.5, *settings.band_quantiles()))


def trend_status(fits: bool, median: float, p_rise: float, rise_level: float) -> str:
    """What the trend gives: lack_of_fit, beyond_horizon (the median crossing beyond the
    horizon), forecast, or no_significant_rise (a median crossing from an insignificant rise)."""
    if not fits:
        return "lack_of_fit"
    if not np.isfinite(median):
        return "beyond_horizon"
    return "forecast" if p_rise < rise_level else "no_significant_rise"


def forecast_event(t, series: QuantileSeries, settings: ForecastSettings,
                   rng: np.random.Generator, prior: SlopePrior | None = None,
                   detect: bool = True) -> EventForecast:
    """Reset test, trend ensemble weighted by the backtest's log predictive density, horizon
    and predictive crossing draws of one event."""
    t_all = np.asarray(t, dtype=float)
    warnings = []
    reset = detect_reset(t_all, series, rng) if detect else None
    start = reset.index if reset is not None else 0
    t = t_all[start:]
    series = _subseries(series, start)
    k = len(t)
    k_fit = backtest_split(k)
    # a bent form's time scale needs a backtest of 3 or more held-out inspections
    ensemble = [m for m in members() if k - k_fit >= MIN_HELD_OUT_BENT or m.scale is None]
    span = float(t[-1] - t[0])
    if k_fit < k:
        lead = float(t[-1] - t[k_fit - 1])
        rows = []
        for mem in ensemble:
            lpd, p_bt, cov = backtest_member(mem, t, series, k_fit, settings.band_quantiles(),
                                             prior)
            rows.append((lpd, p_bt, cov))
        p_curv = np.array([curvature_p(m, t, series) if k >= 5 else np.nan for m in ensemble])
        level = settings.lack_of_fit_level / 2.0
        passed = np.array([r[1] >= level and not (np.isfinite(pc) and pc < level)
                           for pc, r in zip(p_curv, rows)])
        lpds = np.array([r[0] for r in rows])
        logw = lpds + np.log([m.prior_weight for m in ensemble])
        # no passing member (lack of fit): the band still mixes every member by its held-out
        # predictive density, so that a crossing the data show is not left without a band
        pool = passed if passed.any() else np.ones(len(ensemble), bool)
        w = np.exp(np.where(pool, logw, -np.inf) - logw[pool].max())
        w /= w.sum()
        # a form on the early side keeps at least FORM_FLOOR of the draws, passing or not: a
        # half-split backtest on a dozen inspections cannot rule it out (its fit half misses an
        # acceleration that develops late), and the band must hold its (earlier) dates; its
        # members share the floor by prior weight x exp(score)
        forms = np.array([m.form for m in ensemble])
        w_all = np.exp(logw - logw.max())
        for name in set(forms) & set(FLOOR_FORMS):
            sel = forms == name
            if w[sel].sum() < FORM_FLOOR:
                w[sel] = w_all[sel] / w_all[sel].sum() * FORM_FLOOR
        w /= w.sum()
    else:
        lead = 0.0
        warnings.append(f"{k} inspections: no backtest of the trend (needs {MIN_INSPECTIONS + 1})")
        rows = [(np.nan, np.nan, np.nan)] * len(ensemble)
        p_curv = np.full(len(ensemble), np.nan)
        w = np.array([1.0 if m.form == "log" else 0.0 for m in ensemble])
        passed = w > 0
    checks = []
    for name in FORMS:
        idx = [i for i, m in enumerate(ensemble) if m.form == name]
        if not idx:
            checks.append(FormCheck(name, np.nan, np.nan, np.nan, np.nan, False, 0.0))
            continue
        best = max(idx, key=lambda i: np.nan_to_num(rows[i][0], nan=-np.inf))
        checks.append(FormCheck(name, rows[best][0], rows[best][1], p_curv[best], rows[best][2],
                                bool(passed[idx].any()), float(w[idx].sum())))
    checks = tuple(checks)
    support = max(span, prior.support_years if prior is not None else 0.0)
    supported = HORIZON_FACTOR * support
    horizon = float(settings.horizon_years) if settings.extend_horizon else min(
        float(settings.horizon_years), supported)
    if settings.extend_horizon and settings.horizon_years > supported:
        warnings.append(f"horizon extended to {settings.horizon_years:g} years beyond the "
                        f"{supported:.2f} years the data support")
    fits = bool(passed.any())
    if fits:
        chosen = max(checks, key=lambda c: c.weight)
    else:
        chosen = max(checks, key=lambda c: min(np.nan_to_num(c.p_backtest, nan=1.0),
                                               np.nan_to_num(c.p_curvature, nan=1.0)))
        warnings.append("no trend form passes the lack-of-fit tests: the band mixes every "
                        "form by its held-out predictive density")
    t_last = float(t[-1])
    step = float(np.median(np.diff(t))) if k > 1 else 1.0
    n_future = max(1, int(np.floor(horizon / step + 1e-9)))
    t_future = t_last + step * np.arange(1, n_future + 1)
    # the state at the last inspection (latent: without its Monte-Carlo noise) leads the path
    t_path = np.r_[t_last, t_future]
    t_curve = np.linspace(float(t[0]), t_last + horizon, 200)
    n_draws = int(settings.n_draws)
    counts = rng.multinomial(n_draws, w)
    paths, q_curve = [], []
    for mem, n in zip(ensemble, counts):
        if n:
            p, q = _draw_member(mem, t, series, t_path, t_curve, int(n), prior, rng)
            paths.append(p)
            q_curve.append(q)
    paths, q_curve = np.concatenate(paths), np.concatenate(q_curve)
    lo_q, hi_q = settings.band_quantiles()

    def band_of(hit, times):
        first = np.argmax(hit, axis=1)
        return crossing_band(np.where(hit.any(axis=1), times[first], np.inf), settings)

    median, low, high = band_of(paths[:, 1:] >= 0.0, t_future)
    now = band_of(paths >= 0.0, t_path)
    # a date needs a significant rise: the AR(1) wander of a flat history drifting up over a
    # short record otherwise reads as a trend that crosses (docs/validation.md, Forecast: the
    # dangerous side); the band stays
    p_rise = rise_p(t, series, prior)
    status = trend_status(fits, median, p_rise, settings.rise_level)

    # curve of q and of the model probability P(R > 1) (location shift of ln R at the last
    # inspection's spread, pooled shape)
    # a high q is an early date: the curve's upper end leaves the date band's early tail
    q_mid, q_lo, q_hi = np.quantile(q_curve, [0.5, 1.0 - hi_q, 1.0 - lo_q], axis=0)
    zeta, s_last = series.zeta(), float(series.s[-1])

    def prob(q):
        with np.errstate(divide="ignore"):
            lq = np.log(np.clip(q, 1e-300, None))
        if s_last <= 0:
            return (lq > 0).astype(float)
        return _pooled_sf(series.z, zeta - lq / s_last)

    curve = pd.DataFrame({"years": t_curve, "q_model": q_mid, "q_low": q_lo, "q_high": q_hi,
                          "p_model": prob(q_mid), "p_low": prob(q_lo), "p_high": prob(q_hi)})
    return EventForecast(status, median, (low, high), chosen.name, checks, horizon, supported,
                         lead, curve, tuple(warnings), start, reset, now[0], now[1:], p_rise)


# --------------------------------------------------------------------------------------------
# A stretch


@dataclass(frozen=True)
class Forecast:
    """Result of :func:`forecast_stretch`: ``table`` one row per indicator and "any";
    ``exceedance`` the per-inspection decisions with the quantile ratios; ``curves`` the model
    curves of q and P against date with their prediction band."""

    table: pd.DataFrame
    exceedance: pd.DataFrame
    curves: pd.DataFrame


def _to_date(date0: pd.Timestamp, years: float):
    if not np.isfinite(years):
        return pd.NaT
    return (date0 + years * YEAR).normalize()


def since_maintenance(evo: StretchEvolution, since=None) -> StretchEvolution:
    """The inspections of ``evo`` dated after the maintenance of ``since`` (all when None; none
    when it followed the last inspection): the trend is fitted on the track as it has been
    since its last tamping or renewal. An inspection on the day of a maintenance is taken as
    before it (recorded, then maintained)."""
    if since is None or pd.isna(since):
        return evo
    keep = np.flatnonzero(evo.dates > pd.Timestamp(since))
    return StretchEvolution(
        evo.stretch_id, tuple(evo.taus[i] for i in keep), evo.dates[keep],
        None if evo.c_sim is None else tuple(evo.c_sim[i] for i in keep),
        tuple(evo.c_mod[i] for i in keep), evo.labels)


def _current_status(decisions: np.ndarray, trend: str) -> str:
    """The status of one event from the decisions at the inspections since the last maintenance
    (oldest first) and the trend code: the last inspection decides the current state."""
    if decisions.size == 0:
        return "no_trend"
    last = decisions[-1]
    if last == "above":
        return "already_exceeded"
    if last == "undecided":
        return "undecided"
    if trend in ("forecast", "no_significant_rise", "beyond_horizon", "lack_of_fit"):
        return trend
    return "no_trend"


def _trailing_run_start(decisions: np.ndarray, value: str) -> int | None:
    """Index of the first of the last consecutive decisions equal to ``value`` (None: the
    last decision is another)."""
    if decisions.size == 0 or decisions[-1] != value:
        return None
    i = decisions.size - 1
    while i > 0 and decisions[i - 1] == value:
        i -= 1
    return i


def any_extra_var(evo: StretchEvolution, c_star, extra_var: dict, risk_level: float
                  ) -> np.ndarray:
    """The added variance of ln q for "any" (K,) from the indicators' (``extra_var``, label ->
    (K,)): (sum_j pi_j sd_j)^2, pi_j the share of the inspection's upper-tail realizations
    (the top max(5, 2 r n)) whose largest ratio is indicator j. A shift a_j of each ln C_j
    moves ln q_any by sum_j pi_j a_j to first order (pi_j: how often j is the largest ratio at
    the quantile), whose variance is at most (sum_j pi_j sd_j)^2 whatever the a_j's
    correlation; the largest sd_j^2 would bound it without the weights, but lets an indicator
    that never drives (a small ratio with a large effect) swamp the band."""
    labels = list(evo.labels)
    sd = np.sqrt(np.array([np.asarray(extra_var[lab], float) for lab in labels]))  # (J, K)
    out = np.zeros(len(evo.taus))
    for i, m in enumerate(evo.c_mod):
        if not sd[:, i].any():
            continue
        log_r = np.log(m / c_star)
        top = max(5, int(np.ceil(2.0 * risk_level * len(m))))
        tail = np.argsort(log_r.max(axis=1))[-top:]
        pi = np.bincount(np.argmax(log_r[tail], axis=1), minlength=len(labels)) / len(tail)
        out[i] = float(pi @ sd[:, i]) ** 2
    return out


def forecast_stretch(evo: StretchEvolution, thresholds: dict, settings: ForecastSettings,
                     rng: np.random.Generator, since=None,
                     priors: dict | None = None, extra_var: dict | None = None) -> Forecast:
    """Decisions per inspection and forecast per indicator present and "any".

    ``since``: date of the stretch's last maintenance restoring its geometry (None: none
    logged); the trend is fitted on the inspections after it, the status speaks of the last
    inspection. The table holds codes and numbers only (no sentences): the words
    come from trackuq.decisions.wording, the action from trackuq.decisions.ranking.
    ``priors``: line-wide :class:`SlopePrior` per indicator label (and "any"), from
    trackuq.decisions.line_model. ``extra_var``: per label (and "any") a variance (K,) over
    ``evo``'s inspections added to each ln q's Monte-Carlo one (a screened inspection's
    inspection effect, trackuq.decisions.screening.inspection_effect_var); "any", when not
    given, from the indicators' (:func:`any_extra_var`).
    """
    priors = priors or {}
    extra_var = extra_var or {}
    labels = list(evo.labels)
    c_star = np.array([thresholds[lab] for lab in labels], dtype=float)
    risk, conf = settings.risk_level, settings.confidence
    exc = exceedance_table(evo, thresholds, conf, risk, settings.interval,
                           **decision_options(settings))
    fit_evo = since_maintenance(evo, since)
    k_all, k = len(evo.taus), len(fit_evo.taus)
    since = pd.Timestamp(since) if since is not None and not pd.isna(since) else pd.NaT

    def log_ratios(e):
        out = {lab: [np.log(m[:, j] / c_star[j]) for m in e.c_mod] for j, lab in enumerate(labels)}
        out[ANY] = [np.max(np.log(m / c_star), axis=1) for m in e.c_mod]
        return out

    log_ratio = log_ratios(evo)
    fit_ratio = log_ratios(fit_evo) if k else {}
    if extra_var and ANY not in extra_var and all(lab in extra_var for lab in labels):
        extra_var = {**extra_var, ANY: any_extra_var(evo, c_star, extra_var, risk)}
    t = fit_evo.years if k else np.zeros(0)
    date0 = fit_evo.dates[0] if k else evo.dates[0]
    qcols = {"quantile_ratio": [], "quantile_ratio_sd": []}
    min_below = realizations_to_certify_below(conf, risk, settings.interval)
    rows, curves, fc_of = [], [], {}
    fitted = exc["date"] > since if pd.notna(since) else np.ones(len(exc), bool)
    # the inspections since_maintenance keeps, for the added variances
    kept = np.flatnonzero(evo.dates > since) if pd.notna(since) else np.arange(k_all)
    for lab in labels + [ANY]:
        extra = extra_var.get(lab)
        if extra is not None and np.shape(extra) != (k_all,):
            raise ValueError(f"forecast_stretch: extra_var of {lab} has shape "
                             f"{np.shape(extra)}; expected ({k_all},)")
        series = quantile_series(log_ratio[lab], risk, extra)  # every inspection: the history
        ex = exc[exc["indicator"] == lab].reset_index(drop=True)
        ex_fit = exc[(exc["indicator"] == lab) & fitted].reset_index(drop=True)
        decisions = ex_fit["decision"].to_numpy()
        last = ex.iloc[-1]
        thr = float(thresholds[lab]) if lab != ANY else np.nan
        q_last = float(np.exp(series.log_q()[-1]))
        warnings = []
        if series.s.max() == 0.0:
            warnings.append("no spread over the realizations (a deterministic answer)")
        n_last = int(last["n"])
        if n_last < min_below and last["decision"] != "below":  # below at fewer: the tail model
            warnings.append(f"{n_last} realizations cannot certify a probability below the "
                            f"risk level by counting (needs {min_below} or more)")
        row = dict(stretch_id=evo.stretch_id, indicator=lab, threshold=thr, risk_level=risk,
                   confidence=conf, interval=settings.interval, status=None, trend="",
                   date=pd.NaT, band_low=pd.NaT, band_high=pd.NaT, band_level=settings.band,
                   band_early_tail=settings.band_early_tail, p_rise=np.nan,
                   form="", p_backtest=np.nan, p_curvature=np.nan, backtest_coverage=np.nan,
                   backtest_lead_years=np.nan, horizon_end=pd.NaT,
                   supported_lead_years=np.nan, exceeded_since=pd.NaT, exceeded_tau=np.nan,
                   last_above=pd.NaT, last_maintenance=since, last_inspection=evo.dates[-1],
                   last_decision=last["decision"], p_last=last["p"],
                   # the bounds of the test that decided (the tail model's or the count's), so
                   # that a sentence quoting them agrees with the decision
                   p_last_ci_low=last.get("p_low", last["ci_low"]),
                   p_last_ci_high=last.get("p_high", last["ci_high"]),
                   decided_by=last.get("decided_by", "count"),
                   n_exceed_last=int(last["n_exceed"]), quantile_ratio_last=q_last,
                   n_realizations=n_last, n_inspections=k_all, n_inspections_fitted=k,
                   min_realizations_below=min_below, reset_after=pd.NaT,
                   reset_before=pd.NaT, warnings="")
        above = np.flatnonzero(ex["decision"].to_numpy() == "above")
        if above.size:
            row["last_above"] = ex.iloc[above[-1]]["date"]
        fc = None
        if k == 0:
            trend = "not_inspected_since_maintenance"
        elif k < MIN_INSPECTIONS:
            trend = "too_few_inspections"
            where = " since the last maintenance" if pd.notna(since) else ""
            warnings.append(f"{k} inspection(s){where}: a trend needs at least "
                            f"{MIN_INSPECTIONS}")
        else:
            if lab == ANY and len(labels) == 1:
                fc = fc_of[labels[0]]   # one indicator: "any" is the same event
            else:
                fit_series = quantile_series(fit_ratio[lab], risk,
                                             None if extra is None else np.asarray(extra)[kept])
                fc = forecast_event(t, fit_series, settings, rng, priors.get(lab))
            fc_of[lab] = fc
            trend = fc.status
            chosen = next(c for c in fc.checks if c.name == fc.form)
            row.update(form=fc.form, p_backtest=chosen.p_backtest,
                       p_curvature=chosen.p_curvature, backtest_coverage=chosen.coverage,
                       backtest_lead_years=fc.backtest_lead_years, p_rise=fc.p_rise,
                       supported_lead_years=fc.supported_years,
                       horizon_end=_to_date(date0, float(t[-1]) + fc.horizon_years))
            warnings += list(fc.warnings)
            if fc.reset is not None:
                row.update(reset_after=fit_evo.dates[fc.start - 1],
                           reset_before=fit_evo.dates[fc.start])
                warnings.append(f"a step down of the quantile (p = {fc.reset.p_value:.2g}): "
                                f"probably maintained between {fit_evo.dates[fc.start - 1].date()} "
                                f"and {fit_evo.dates[fc.start].date()}; forecast from the later "
                                "inspections")
            if not fc.curve.empty:
                curve = fc.curve.assign(stretch_id=evo.stretch_id, indicator=lab,
                                        date=[_to_date(date0, y) for y in fc.curve["years"]])
                curves.append(curve)
        # decisions before a detected reset describe the track before its maintenance
        offset = fc.start if fc is not None and fc.start else 0
        status = _current_status(decisions[offset:], trend)
        row.update(status=status, trend=trend)
        if fc is not None and fc.status in ("forecast", "no_significant_rise", "beyond_horizon",
                                            "lack_of_fit"):
            # a band exists: shown whatever the decision; above or undecided now, the band
            # starts from the state at the last inspection (it may already be reached)
            now = status in ("already_exceeded", "undecided")
            years, band = (fc.years_now, fc.band_now_years) if now else (fc.years, fc.band_years)
            low, high = (_to_date(date0, y) for y in band)
            # no significant rise: no date is named (the band stays, its early end the action's)
            named = now or status != "no_significant_rise"
            row.update(date=_to_date(date0, years) if named else pd.NaT, band_low=low,
                       band_high=high)
        start = _trailing_run_start(decisions[offset:], "above")
        if start is not None:
            row.update(exceeded_since=ex_fit.iloc[offset + start]["date"],
                       exceeded_tau=int(ex_fit.iloc[offset + start]["tau"]))
            row["date"] = row["exceeded_since"]   # reached since then; the band is the trend's
        row["warnings"] = "; ".join(dict.fromkeys(warnings))
        rows.append(row)
        qcols["quantile_ratio"].append(np.exp(series.log_q()))
        qcols["quantile_ratio_sd"].append(np.exp(series.log_q()) * np.sqrt(series.mc_var_log_q()))
    # quantile ratios into the exceedance table, in its (tau, label) order
    n_lab = len(labels) + 1
    exc["quantile_ratio"] = np.array(qcols["quantile_ratio"]).T.reshape(k_all * n_lab)
    exc["quantile_ratio_sd"] = np.array(qcols["quantile_ratio_sd"]).T.reshape(k_all * n_lab)
    exc["since_last_maintenance"] = fitted
    cols = ["stretch_id", "indicator", "date", "years", "q_model", "q_low", "q_high",
            "p_model", "p_low", "p_high"]
    curves = (pd.concat(curves, ignore_index=True)[cols] if curves
              else pd.DataFrame(columns=cols))
    return Forecast(pd.DataFrame(rows), exc, curves)
