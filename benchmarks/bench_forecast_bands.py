"""Why forecast bands stay open: the ensemble's members on generated cases of known truth.

    python benchmarks/bench_forecast_bands.py [--seed 4321] [--cases 30] [--draws 200]
        [--forms convex flat_ar1 ...] [--save cases.pkl | --load cases.pkl]

Per generated case (trackuq.calibration.known_truth, the calibration's cases and scoring):
the real forecast's score, then per member of the trend ensemble (trackuq.decisions.forecast)
its half-split backtest (score, lack-of-fit p-values), the log predictive density of the
held-out inspections from every origin and block length (leave-future-out), and ``--draws``
crossing draws (future only, and from the state at the last inspection). The bands are then
rebuilt offline from the members' draws under several weightings (the estimator's own rule with
the scores swapped, the band's split and the rise a date needs as in forecast_event), which
needs no new forecast per variant. Prints, over the crossings within
the supported horizon: the closed-band share (width <= NARROW_YEARS), open bands (upper end
beyond the horizon) against closed wide ones, by lead; the never-crossing mass each member
brings to the open bands; the band of the straight trend in ln q alone (the oracle form of the
log-linear truths); and coverage / early misses / false dates / closed bands per variant.
CPU-s per case are printed (about 1.2 on the shared host).
"""

from __future__ import annotations

import argparse
import copy
import pickle
import time

import numpy as np
import pandas as pd

from trackuq.calibration import known_truth as kt
from trackuq.decisions import forecast as fcm
from trackuq.seeds import rng as label_rng

SETTINGS = fcm.ForecastSettings.from_config({})
TOL = 2.0 / 365.25     # the scoring's tolerance (dates are whole days)


def origin_scores(mem, t, series):
    """{origin i: log p(y_{i..i+M-1} | y_{<i}) for M = 1.., in the ln q scale}, i >= 3."""
    y, v, log_q = fcm._member_y(series, mem.lam)
    x = fcm._design(mem, t, float(t[0]), fcm._span(t, None))
    out = {}
    for i in range(fcm.MIN_INSPECTIONS, len(t)):
        fit = fcm.grid_fit(x[:i], y[:i], v[:i], t[:i])
        krig, cond = fcm._conditional(fit, t[:i], t[i:], v[i:])
        r = y[None, :i] - fit.beta @ x[:i].T
        mean = fit.beta @ x[i:].T + np.einsum("chk,ck->ch", krig, r)
        xh = x[None, i:] - krig @ x[:i]
        cov = cond + xh @ fit.a_inv @ np.swapaxes(xh, 1, 2)
        chol = np.linalg.cholesky(cov)
        # the leading blocks' densities from one Cholesky factor (its leading blocks)
        white = np.linalg.solve(chol, (y[None, i:] - mean)[..., None])[..., 0]
        logdet = np.cumsum(2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
        h = np.arange(1, len(t) - i + 1)
        logp = -0.5 * (np.cumsum(white ** 2, axis=1) + logdet + h * np.log(2 * np.pi))
        keep = fit.weight > 0
        lw = np.log(fit.weight[keep])[:, None] + logp[keep]
        top = lw.max(axis=0)
        out[i] = top + np.log(np.exp(lw - top).sum(axis=0)) + mem.lam * np.cumsum(log_q[i:])
    return out


def diagnose_case(form: str, i: int, seed: int, n_draws: int) -> dict:
    g = label_rng(seed, "calibration-forecast", form, i)
    evo, truth = kt.generate_forecast_case(form, g, SETTINGS.risk_level)
    g2 = copy.deepcopy(g)
    base = kt.score_forecast_case(evo, truth, SETTINGS, g)
    fit_evo = fcm.since_maintenance(evo, truth.get("since"))
    t_all = fit_evo.years
    series = fcm.quantile_series([np.log(m[:, 0]) for m in fit_evo.c_mod], SETTINGS.risk_level)
    reset = fcm.detect_reset(t_all, series, g2)
    start = reset.index if reset is not None else 0
    t, series = t_all[start:], fcm._subseries(series, start)
    k, k_fit = len(t), fcm.backtest_split(len(t))
    ensemble = [m for m in fcm.members()
                if k - k_fit >= fcm.MIN_HELD_OUT_BENT or m.scale is None]
    level = SETTINGS.lack_of_fit_level / 2.0
    horizon = min(SETTINGS.horizon_years, fcm.HORIZON_FACTOR * float(t[-1] - t[0]))
    step = float(np.median(np.diff(t)))
    t_future = t[-1] + step * np.arange(1, max(1, int(np.floor(horizon / step + 1e-9))) + 1)
    t_path = np.r_[t[-1], t_future]
    members = []
    for mem in ensemble:
        lpd, p_bt, _ = fcm.backtest_member(mem, t, series, k_fit, SETTINGS.band_quantiles())
        p_curv = fcm.curvature_p(mem, t, series) if k >= 5 else np.nan
        paths, _ = fcm._draw_member(mem, t, series, t_path, t_path, n_draws, None, g2)
        hit_f, hit_n = paths[:, 1:] >= 0.0, paths >= 0.0
        members.append(dict(
            form=mem.form, scale=mem.scale, prior=mem.prior_weight, lpd_half=lpd, p_bt=p_bt,
            p_curv=p_curv, passed=bool(p_bt >= level and not (np.isfinite(p_curv)
                                                              and p_curv < level)),
            scores=origin_scores(mem, t, series),
            cross_f=np.where(hit_f.any(1), t_future[np.argmax(hit_f, 1)], np.inf),
            cross_n=np.where(hit_n.any(1), t_path[np.argmax(hit_n, 1)], np.inf)))
    return dict(form=form, i=i, base=base, truth=truth, k=k, k_fit=k_fit, t_last=float(t[-1]),
                p_rise=fcm.rise_p(t, series),
                horizon=horizon, members=members, offset=float(evo.years[-1] - t_all[-1]))


def member_weights(case, score, floor=fcm.FORM_FLOOR):
    """The estimator's weighting (forecast_event) with the members' scores from ``score``."""
    ms = case["members"]
    logw = np.array([score(case, m) for m in ms]) + np.log([m["prior"] for m in ms])
    passed = np.array([m["passed"] for m in ms])
    pool = passed if passed.any() else np.ones(len(ms), bool)
    with np.errstate(invalid="ignore"):    # a member left out scores -inf
        w = np.exp(np.where(pool, logw, -np.inf) - logw[pool].max())
        w_all = np.exp(logw - logw.max())
    w /= w.sum()
    forms = np.array([m["form"] for m in ms])
    for name in set(forms) & set(fcm.FLOOR_FORMS):
        sel = forms == name
        if w[sel].sum() < floor:
            w[sel] = w_all[sel] / w_all[sel].sum() * floor
    return w / w.sum(), bool(passed.any())


def _key(case):
    return "cross_n" if case["base"]["status"] in ("already_exceeded", "undecided") else "cross_f"


def score_band(case, w, fits) -> dict:
    """The case scored as known_truth.score_forecast_case scores it, the band mixed by w."""
    key = _key(case)
    vals = np.concatenate([m[key] for m in case["members"]])
    wts = np.concatenate([np.full(m[key].size, wi / m[key].size)
                          for m, wi in zip(case["members"], w)])
    o = np.argsort(vals, kind="stable")
    cum = np.cumsum(wts[o]) / wts.sum()
    lo_q, hi_q = SETTINGS.band_quantiles()
    med, low, high = (float(vals[o][min(len(vals) - 1, np.searchsorted(cum, p - 1e-12))])
                      + case["offset"] for p in (0.5, lo_q, hi_q))
    status = case["base"]["status"]
    if status not in ("already_exceeded", "undecided"):   # the trend's status, as forecast_event
        status = fcm.trend_status(fits, med, case["p_rise"], SETTINGS.rise_level)
    true, t_last = case["truth"]["true_years"], case["t_last"] + case["offset"]
    within = bool(true <= t_last + case["horizon"] + 1e-6)
    banded = bool(np.isfinite(low))
    width = high - low if banded else np.inf
    return dict(form=case["form"], status=status, within=within,
                covered=bool(banded and within and low - TOL <= true <= high + TOL),
                early=bool(within and (true < low - TOL if banded
                                       else status != "already_exceeded")),
                dated=bool(np.isfinite(med) and status in ("forecast", "undecided",
                                                           "lack_of_fit")),
                open=bool(banded and not np.isfinite(high)),
                narrow=bool(np.isfinite(width) and width <= kt.NARROW_YEARS),
                lead_spans=(true - t_last) / case["truth"]["span_years"])


def rebuild(cases, score, **kw) -> pd.DataFrame:
    rows = []
    for c in cases:
        w, fits = member_weights(c, score, **kw)
        rows.append({**score_band(c, w, fits), "w": w})
    return pd.DataFrame(rows)


def summary(df: pd.DataFrame) -> str:
    flat = df["form"].isin(kt.FLAT_FORMS)
    # per crossing form: coverage / early misses / closed narrow bands among its crossings
    # within the horizon
    parts = [f"{f} {s.covered.mean():.2f}/{s.early.mean():.2f}/"
             f"{s[s.within].narrow.mean():.2f}" for f, s in df[~flat].groupby("form", sort=False)]
    parts += [f"{f} false {s.dated.mean():.2f}" for f, s in df[flat].groupby("form", sort=False)]
    inside = df[~flat & df["within"]]
    if len(inside):
        parts.append(f"closed<=1.5y {inside.narrow.mean():.3f} ({inside.narrow.sum()}/"
                     f"{len(inside)}), open {inside.open.mean():.3f}")
    return "; ".join(parts)


def lfo(block):
    """Leave-future-out score (Buerkner, Gabry & Vehtari 2020): the sum over origins from the
    half split of the log predictive density of the next ``block`` inspections."""
    def score(case, m):
        return float(sum(m["scores"][i][block - 1]
                         for i in range(case["k_fit"], case["k"] - block + 1)))
    return score


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, default=4321)
    parser.add_argument("--cases", type=int, default=30, help="cases per form")
    parser.add_argument("--draws", type=int, default=200, help="crossing draws per member")
    parser.add_argument("--forms", nargs="*", default=list(kt.FORECAST_FORMS + kt.FLAT_FORMS))
    parser.add_argument("--save", help="pickle the diagnosed cases here")
    parser.add_argument("--load", nargs="*", help="pickled cases instead of new ones")
    args = parser.parse_args()
    if args.load:
        cases = [c for p in args.load for c in pickle.load(open(p, "rb"))]
    else:
        cases, c0 = [], time.process_time()
        for form in args.forms:
            cases += [diagnose_case(form, i, args.seed, args.draws) for i in range(args.cases)]
        print(f"{len(cases)} cases, {(time.process_time() - c0) / len(cases):.2f} CPU-s a case")
        if args.save:
            with open(args.save, "wb") as f:
                pickle.dump(cases, f)
    real = pd.DataFrame([dict(form=c["form"], covered=c["base"]["covered"],
                              early=c["base"]["early"], within=c["base"]["within_horizon"],
                              dated=c["base"]["dated"], narrow=c["base"]["closed_narrow"],
                              open=bool(np.isinf(c["base"]["band_width_years"])))
                         for c in cases])
    print("per form coverage / early misses / closed narrow; flat forms: false dates")
    print("real forecast:          ", summary(real))
    half = rebuild(cases, lambda c, m: m["lpd_half"])
    print("rebuilt (the estimator):", summary(half))
    inside = half[~half["form"].isin(kt.FLAT_FORMS) & half["within"]]
    print(f"crossings within the horizon {len(inside)}: closed <= {kt.NARROW_YEARS:g} y "
          f"{inside.narrow.mean():.3f}, open {inside.open.mean():.3f}, closed wider "
          f"{(~inside.open & ~inside.narrow).mean():.3f}")
    for lo, hi in ((0, 0.25), (0.25, 0.5), (0.5, 1.0), (1.0, np.inf)):
        s = inside[(inside.lead_spans >= lo) & (inside.lead_spans < hi)]
        if len(s):
            print(f"  lead {lo:g}-{hi:g} spans: {len(s)} cases, closed narrow "
                  f"{s.narrow.mean():.2f}, open {s.open.mean():.2f}")
    full = [(c, r) for c, (_, r) in zip(cases, half.iterrows())
            if len(c["members"]) == len(fcm.members()) and r.within
            and c["form"] not in kt.FLAT_FORMS]
    if full:
        names = [f"{m['form']}{'' if m['scale'] is None else ' ' + str(m['scale'])}"
                 for m in full[0][0]["members"]]
        never = np.array([r.w * [np.isinf(m[_key(c)]).mean() for m in c["members"]]
                          for c, r in full])
        wts = np.array([r.w for _, r in full])
        is_open = np.array([r.open for _, r in full])
        print("never-crossing mass in the open bands by member (total "
              f"{never[is_open].sum(1).mean():.3f}; a band opens above {1 - 0.95:.2f}):")
        for j, name in enumerate(names):
            print(f"  {name:18s} never {never[is_open, j].mean():.3f}   weight open "
                  f"{wts[is_open, j].mean():.3f} closed {wts[~is_open, j].mean():.3f}")
    oracle = rebuild(cases, lambda c, m: 0.0 if m["form"] == "log" else -np.inf, floor=0.0)
    print("straight trend in ln q alone (no floor):", summary(oracle))
    for name, score in [("lfo 1 (= half split)", lfo(1)), ("lfo 3", lfo(3)),
                        ("joint from origin 3", lambda c, m: float(m["scores"][3][-1])),
                        ("floor 0", None)]:
        df = (rebuild(cases, lambda c, m: m["lpd_half"], floor=0.0) if score is None
              else rebuild(cases, score))
        print(f"{name:24s}", summary(df))


if __name__ == "__main__":
    main()
