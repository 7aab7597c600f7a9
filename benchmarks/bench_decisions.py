"""Runs to a decision: the one-sided sequences and the tail model against the fixed-n exact test
and the two-sided confidence sequence, on Bernoulli streams and on generated laws of ln C.

    python benchmarks/bench_decisions.py [--repetitions 2000] [--cap 2000] [--chunk 30]
        [--stretch results/stretches/S0007 --thresholds results/thresholds.csv]
        [--stretch-chunk 20]

1. Bernoulli streams at p = 0, 0.01, 0.03, 0.05, 0.07, 0.10, 0.2 (looks after every chunk up to
   the cap): wrong-decision rate, undecided rate and the realizations at stopping (median,
   90th percentile) of ``one_sided`` and ``confidence_sequence``; and the fixed n at which the
   exact one-sided binomial test at the same level decides in half the repetitions.
2. Generated laws (trackuq.calibration.known_truth.TAIL_LAWS): the sampler (looks every chunk
   up to --law-cap) with the tail model and with the count alone, realizations used and
   wrong-decision rates.
3. With ``--stretch``: the sampler of the configured run (``local_model``) on C_mod rows of the
   stretch's c_mod.csv files resampled with replacement (no train): realizations per
   inspection.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from trackuq.calibration import known_truth as kt
from trackuq.decisions.adaptive_sampling import (
    LocalSamplingSettings,
    look_decision,
    simulate_sampler,
    simulate_stopping_many,
)
from trackuq.decisions.evolution_files import read_thresholds
from trackuq.decisions.exceedance import decision_options
from trackuq.decisions.forecast import ForecastSettings
from trackuq.dynamics.indicators import INDICATOR_LABELS
from trackuq.seeds import rng

PS = (0.0, 0.01, 0.03, 0.05, 0.07, 0.10, 0.2)


def fixed_n_exact(p: float, risk: float, alpha: float, n_max: int = 20000) -> int | None:
    """Smallest fixed n at which the exact one-sided binomial test at level alpha decides the
    side of p in at least half the repetitions (None: beyond n_max or p = r)."""
    if p == risk:
        return None
    for n in np.unique(np.geomspace(1, n_max, 400).astype(int)):
        if p < risk:  # "below": reject P >= r when P_r(K <= k) <= alpha
            k_max = int(stats.binom.ppf(alpha, n, risk))
            k_max -= stats.binom.cdf(k_max, n, risk) > alpha
            power = stats.binom.cdf(k_max, n, p) if k_max >= 0 else 0.0
        else:         # "above": reject P <= r when P_r(K >= k) <= alpha
            k_min = int(stats.binom.isf(alpha, n, risk)) + 1
            power = stats.binom.sf(k_min - 1, n, p)
        if power >= 0.5:
            lo = max(1, int(n / 1.03) - 2)
            for m in range(lo, n + 1):  # refine on the integers below
                if p < risk:
                    k_max = int(stats.binom.ppf(alpha, m, risk))
                    k_max -= stats.binom.cdf(k_max, m, risk) > alpha
                    pw = stats.binom.cdf(k_max, m, p) if k_max >= 0 else 0.0
                else:
                    k_min = int(stats.binom.isf(alpha, m, risk)) + 1
                    pw = stats.binom.sf(k_min - 1, m, p)
                if pw >= 0.5:
                    return int(m)
            return int(n)
    return None


def bernoulli_table(settings, forecast, n_rep):
    risk, conf = forecast.risk_level, forecast.confidence
    print(f"\n1. Bernoulli streams: {n_rep} per p, looks every {settings.chunk_size} from "
          f"{settings.chunk_span(settings.first_look)[1]} to {settings.n_realizations}, "
          f"confidence {conf}, risk {risk}")
    print(f"{'p':>5} | {'one-sided: wrong':>16} {'undec':>6} {'n med':>6} {'n q90':>6} | "
          f"{'two-sided CS: wrong':>19} {'undec':>6} {'n med':>6} {'n q90':>6} | fixed-n exact")
    for p in PS:
        cells = []
        for method in ("one_sided", "confidence_sequence"):
            d, n = simulate_stopping_many(p, settings, conf, risk, rng(7, "bench-dec", p, method),
                                          n_rep, method)
            wrong = np.mean(((d == "below") & (p >= risk)) | ((d == "above") & (p <= risk)))
            cells.append(f"{wrong:>16.3f} {np.mean(d == 'undecided'):>6.2f} "
                         f"{np.median(n):>6.0f} {np.quantile(n, 0.9):>6.0f}")
        fixed = fixed_n_exact(p, risk, 1.0 - conf)
        print(f"{p:>5.2f} | {cells[0]} | {cells[1]} | {fixed if fixed else '-':>6}")


def laws_table(settings, forecast, n_rep):
    print(f"\n2. Generated laws: {n_rep} streams per case, the sampler of section 1 with the "
          f"tail model and with the count alone")
    conf, risk = forecast.confidence, forecast.risk_level
    print(f"{'law':>34} {'case':>9} {'p':>6} | {'tail: below':>11} {'above':>6} {'n mean':>7} "
          f"{'by tail':>7} | {'count: below':>12} {'above':>6} {'n mean':>7}")
    for law in kt.TAIL_LAWS:
        g = rng(7, "bench-dec-law", law.name)
        for case, (limit, p, _) in kt.tail_cases(law, risk).items():
            x = law.draw(g, (n_rep, settings.n_realizations)) - limit
            tail = simulate_sampler(x, settings, conf, risk, forecast.interval,
                                    **decision_options(forecast))
            count = simulate_sampler(x, settings, conf, risk, forecast.interval,
                                     tail_model=False)
            print(f"{law.name:>34} {case:>9} {p:>6.3f} | {np.mean(tail[0] == 'below'):>11.3f} "
                  f"{np.mean(tail[0] == 'above'):>6.3f} {np.mean(tail[1]):>7.0f} "
                  f"{np.mean(tail[2] == 'tail_model'):>7.2f} | "
                  f"{np.mean(count[0] == 'below'):>12.3f} {np.mean(count[0] == 'above'):>6.3f} "
                  f"{np.mean(count[1]):>7.0f}", flush=True)


def stretch_table(stretch, thresholds_path, forecast, n_rep, chunk=None):
    """``chunk``: the sampler's chunk (and first look) instead of the configured one."""
    settings = LocalSamplingSettings.from_config(
        {} if chunk is None else {"chunk_size": chunk, "min_realizations": chunk})
    thresholds = read_thresholds(thresholds_path)
    paths = sorted(Path(stretch).glob("tau_*/c_mod.csv"),
                   key=lambda p: int(p.parent.name.split("_")[1]))
    print(f"\n3. {stretch}: the configured sampler ({settings.min_realizations}.."
          f"{settings.n_realizations} by {settings.chunk_size}) on resampled C_mod rows, "
          f"{n_rep} repetitions per inspection")
    means = []
    for path in paths:
        table = pd.read_csv(path)
        values = table[list(INDICATOR_LABELS)].to_numpy(float)
        values = values[np.isfinite(values).all(axis=1)]
        tau = int(path.parent.name.split("_")[1])
        g = rng(20160505, "bench-decisions", tau)
        used, by = [], []
        for _ in range(n_rep):
            frame = pd.DataFrame(values[g.integers(0, len(values), settings.n_realizations)],
                                 columns=list(INDICATOR_LABELS))
            for chunk in range(settings.first_look, settings.n_chunks):
                rec = look_decision(frame.iloc[:settings.chunk_span(chunk)[1]], thresholds,
                                    settings, chunk, forecast.confidence, forecast.risk_level,
                                    forecast.interval, **decision_options(forecast))
                if rec["stop"]:
                    break
            used.append(rec["n_realizations"])
            by.append(rec["decisions"]["any"]["decided_by"])
        means.append(np.mean(used))
        print(f"tau {tau:>3}: {np.mean(used):5.1f} realizations, 'any' decided by "
              f"{pd.Series(by).value_counts().to_dict()}")
    if means:
        print(f"mean over the inspections: {np.mean(means):.1f} realizations")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repetitions", type=int, default=2000)
    ap.add_argument("--cap", type=int, default=2000)
    ap.add_argument("--chunk", type=int, default=30)
    ap.add_argument("--stretch")
    ap.add_argument("--thresholds", default="results/thresholds.csv")
    ap.add_argument("--stretch-repetitions", type=int, default=20)
    ap.add_argument("--law-cap", type=int, default=300)
    ap.add_argument("--stretch-chunk", type=int,
                    help="section 3 with this chunk and first look instead of the configured")
    args = ap.parse_args()
    c0 = time.process_time()
    forecast = ForecastSettings.from_config()
    settings = LocalSamplingSettings.from_config(
        {"n_realizations": args.cap, "chunk_size": args.chunk, "adaptive": True,
         "min_realizations": args.chunk})
    bernoulli_table(settings, forecast, args.repetitions)
    laws_table(LocalSamplingSettings.from_config(
        {"n_realizations": args.law_cap, "chunk_size": args.chunk, "adaptive": True,
         "min_realizations": args.chunk}), forecast, args.repetitions)
    if args.stretch:
        stretch_table(args.stretch, args.thresholds, forecast, args.stretch_repetitions,
                      args.stretch_chunk)
    print(f"\nCPU {time.process_time() - c0:.1f} s")


if __name__ == "__main__":
    main()
