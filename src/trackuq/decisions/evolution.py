"""Long-term evolution of the random indicators over the inspections of a stretch.

Paper section 5.2 (Figures 8-10): the realizations of C_sim(tau) and C_mod(tau) (Eq 20,
C_mod_j = C_sim_j exp(B_j)) at the inspections tau_0 < ... < tau_K of a stretch, bundled in a
:class:`StretchEvolution`, and their per-inspection statistics (mean, std, 5 / 50 / 95 %
quantiles, Figure 10's data) and densities (Figures 8-9).

The rest of the chain has modules of its own: trackuq.decisions.exceedance (exceedance probabilities
and the decisions on their interval), trackuq.decisions.forecast (the trend, its backtest and the
maintenance date), trackuq.decisions.ranking (the stretches ranked, with warnings) and
trackuq.decisions.evolution_files (the workflow's files read back).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from trackuq.dynamics.indicators import INDICATOR_LABELS
from trackuq.errors import DataError
from trackuq.stats.kde import pdf_1d

YEAR = pd.Timedelta(days=365.25)
_QUANTILES = (0.05, 0.50, 0.95)


@dataclass(frozen=True)
class StretchEvolution:
    """The indicator realizations of one stretch over its inspections (SI units).

    ``c_mod[k]`` is an (n_k, m) array at inspection ``taus[k]`` dated ``dates[k]``, columns the
    indicators ``labels`` (a subset of c1..c9 in catalogue order); n_k may differ between
    inspections (adaptive Monte Carlo). ``c_sim[k]`` (or None) pairs with it row by row.
    """

    stretch_id: str
    taus: tuple[int, ...]
    dates: pd.DatetimeIndex
    c_sim: tuple[np.ndarray, ...] | None
    c_mod: tuple[np.ndarray, ...]
    labels: tuple[str, ...] = INDICATOR_LABELS

    @property
    def years(self) -> np.ndarray:
        """Time of each inspection in years since tau_0."""
        return np.asarray((self.dates - self.dates[0]) / YEAR, dtype=float)


def _check_indicator_array(arr, what: str, labels) -> np.ndarray:
    a = np.asarray(arr, dtype=float)
    if a.ndim != 2 or a.shape[1] != len(labels):
        raise DataError(f"{what}: expected an array of shape (n, {len(labels)}), got "
                        f"shape {a.shape}")
    if a.shape[0] < 2:
        raise DataError(f"{what}: expected at least 2 realizations, got {a.shape[0]}")
    bad = ~np.isfinite(a) | (a <= 0)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise DataError(f"{what}: row {i}, {labels[j]} = {a[i, j]!r}; indicators "
                        "c_j = max |A_j| must be positive and finite")
    return a


def stretch_evolution(stretch_id: str, taus, dates, c_sim, c_mod,
                      labels=INDICATOR_LABELS) -> StretchEvolution:
    """Validate and bundle per-tau arrays; every problem raises DataError naming tau and field.
    ``c_sim`` may be None (only C_mod known)."""
    labels = tuple(labels)
    unknown = [lab for lab in labels if lab not in INDICATOR_LABELS]
    if unknown or not labels or len(set(labels)) != len(labels):
        raise DataError(f"stretch {stretch_id}: indicators {list(labels)}: expected distinct "
                        f"labels among {', '.join(INDICATOR_LABELS)}")
    labels = tuple(lab for lab in INDICATOR_LABELS if lab in labels)
    taus = tuple(int(t) for t in taus)
    if not taus:
        raise DataError(f"stretch {stretch_id}: no inspection given")
    if len(set(taus)) != len(taus):
        raise DataError(f"stretch {stretch_id}: repeated tau in {taus}")
    n_sim = len(c_sim) if c_sim is not None else len(taus)
    if not (len(dates) == n_sim == len(c_mod) == len(taus)):
        raise DataError(f"stretch {stretch_id}: {len(taus)} taus but {len(dates)} dates, "
                        f"{n_sim} c_sim and {len(c_mod)} c_mod arrays")
    try:
        dates = pd.DatetimeIndex(pd.to_datetime(list(dates)))
    except (ValueError, TypeError) as err:
        raise DataError(f"stretch {stretch_id}: inspection dates not readable ({err})") from err
    if dates.isna().any() or not (np.diff(dates.asi8) > 0).all():
        raise DataError(f"stretch {stretch_id}: inspection dates must be strictly increasing, "
                        f"got {[str(d.date()) for d in dates]}")
    sims, mods = [], []
    for k, (tau, m) in enumerate(zip(taus, c_mod)):
        m = _check_indicator_array(m, f"stretch {stretch_id}, tau {tau}, c_mod", labels)
        mods.append(m)
        if c_sim is not None:
            s = _check_indicator_array(c_sim[k], f"stretch {stretch_id}, tau {tau}, c_sim",
                                       labels)
            if s.shape != m.shape:
                raise DataError(f"stretch {stretch_id}, tau {tau}: c_sim {s.shape} and c_mod "
                                f"{m.shape} must be paired (same shape)")
            sims.append(s)
    return StretchEvolution(str(stretch_id), taus, dates,
                            tuple(sims) if c_sim is not None else None, tuple(mods), labels)


def summary_table(evo: StretchEvolution) -> pd.DataFrame:
    """Long table, one row per (tau, source in sim/mod, indicator): n, mean, std, q05, q50, q95."""
    rows = []
    sims = evo.c_sim if evo.c_sim is not None else (None,) * len(evo.taus)
    for tau, date, sim, mod in zip(evo.taus, evo.dates, sims, evo.c_mod):
        for source, c in (("sim", sim), ("mod", mod)):
            if c is None:
                continue
            q = np.quantile(c, _QUANTILES, axis=0)
            mean, std = c.mean(axis=0), c.std(axis=0, ddof=1)
            for j, label in enumerate(evo.labels):
                rows.append((evo.stretch_id, tau, date, source, label, c.shape[0], mean[j],
                             std[j], q[0, j], q[1, j], q[2, j]))
    return pd.DataFrame(rows, columns=["stretch_id", "tau", "date", "source", "indicator", "n",
                                       "mean", "std", "q05", "q50", "q95"])


def positive_pdf(samples, x) -> np.ndarray:
    """Gaussian-kernel density of positive samples, estimated on ln c and mapped back.

    f_C(c) = f_lnC(ln c) / c: no probability leaks below zero (a plain kernel on c leaks 3-4 %
    for these indicators); bandwidth by Scott's rule on ln c (:func:`trackuq.stats.kde.pdf_1d`).
    ``x`` must be positive; returns the density at x.
    """
    samples = np.asarray(samples, dtype=float)
    x = np.asarray(x, dtype=float)
    if samples.ndim != 1 or samples.size < 2 or np.any(samples <= 0):
        raise DataError("positive_pdf: expected at least 2 positive samples")
    if np.any(x <= 0):
        raise DataError("positive_pdf: evaluation points must be positive")
    logs = np.log(samples)
    if np.ptp(logs) == 0:
        raise DataError("positive_pdf: all samples are equal; no density to estimate")
    return pdf_1d(logs, np.log(x)) / x


def mean_and_band(evo: StretchEvolution, band: float = 0.90):
    """Mean and central ``band`` interval of C_mod per inspection: three (n_tau, 9) arrays."""
    lo_q, hi_q = 0.5 - band / 2, 0.5 + band / 2
    mean = np.array([m.mean(axis=0) for m in evo.c_mod])
    low = np.array([np.quantile(m, lo_q, axis=0) for m in evo.c_mod])
    high = np.array([np.quantile(m, hi_q, axis=0) for m in evo.c_mod])
    return mean, low, high
