"""The maintenance forecast on generated stretches with a known date.

Generator: trackuq.calibration.known_truth.generate_forecast_case; seeds from the `seed` fixture
(TRACKUQ_TEST_SEED=random draws fresh ones). The estimator's family holds log_linear and
linear_c; concave (ln(1 + c x)), convex (power law x^p), saturating (hyperbolic), the AR(1)
state wander and a tamping inside the history are not in it. Each test's docstring says how the
estimator was broken and that the test then failed (the measured figures are in the project's
validation notes, section Forecast).
"""

import numpy as np
import pandas as pd
import pytest
import scipy.stats

from trackuq.calibration import known_truth as cal
from trackuq.decisions import forecast as fcm
from trackuq.decisions.evolution import stretch_evolution
from trackuq.decisions.forecast import (
    STATUSES,
    ForecastSettings,
    SlopePrior,
    backtest_split,
    detect_reset,
    forecast_stretch,
    quantile_series,
)
from trackuq.decisions.ranking import add_actions
from trackuq.errors import DataError
from trackuq.seeds import rng

SETTINGS = ForecastSettings.from_config({"n_draws": 100})
N_CASES = 40


def _cases(form, n, seed, **kw):
    rows = []
    for i in range(n):
        g = rng(seed, "test-forecast", form, i)
        evo, truth = cal.generate_forecast_case(form, g, SETTINGS.risk_level, **kw)
        rows.append(cal.score_forecast_case(evo, truth, SETTINGS, g))
    return pd.DataFrame(rows)


#: Acceptance per form over N_CASES cases: (least coverage, largest share of early misses),
#: about 2.8 binomial standard deviations from the rates measured on 100 cases per form (the
#: validation notes, Forecast), so that each fails by chance in about 1 % of sessions. The
#: 0.85 / 0.05 targets are checked by ``snakemake calibration``. Convex and AR(1) are held at
#: (0.75, 0.15): 2.8 standard deviations of 40 cases from coverage 0.88 and early misses 0.06,
#: below the rates measured after the lack-of-fit band, the floor of failing early-side forms
#: and the longer AR(1) grid; the other bounds are those set before them.
BOUNDS = {"log_linear": (0.85, 0.15), "concave": (0.72, 0.15), "convex": (0.75, 0.15),
          "saturating": (0.62, 0.15), "linear_c": (0.85, 0.15), "ar1": (0.75, 0.15),
          "tamped_logged": (0.85, 0.15), "tamped_unlogged": (0.65, 0.2)}


@pytest.mark.slow
@pytest.mark.parametrize("form", cal.FORECAST_FORMS)
def test_band_holds_the_true_date_and_is_rarely_late(form, seed):
    """Coverage of the true date (a truth beyond the horizon or without a band is not
    covered) and early misses (true date before band_low, or no band; a row due now is scored
    by its band, and without one is never late), 40 cases per form, accepted at BOUNDS.

    Breaks (30 cases, seed 777): independent inspections
    (PHI_GRID = [0]) on the AR(1) wander covered 0.67 with 0.17 early misses (below the 0.75
    bound); the reset test disabled on unlogged tampings covered 0.67, which the 0.65 bound
    misses: that break is caught by the reset test's own test, not by this one; the
    accelerating form removed (prior weight 0, no floor) on convex truths covered 0.27 with
    0.70 early misses. Reverting the lack-of-fit band, the failing forms' floor or the longer
    AR(1) grid one at a time moves convex / AR(1) by less than 40 cases resolve (early misses
    0.05 -> 0.12 for all three on convex, 60 cases): the first two are guarded by
    test_a_rise_no_form_fits_keeps_a_band_that_is_not_late and
    test_an_early_side_form_keeps_its_floor_when_it_fails_the_backtest, the grid by no test
    (its gain, 0.05 -> 0.03 early AR(1) misses in 60 cases, is within the noise).
    """
    cases = _cases(form, N_CASES, seed)
    least, most = BOUNDS[form]
    assert cases["covered"].mean() >= least, (seed, cases[["status", "covered", "early"]])
    assert cases["early"].mean() <= most, (seed, cases[["status", "covered", "early"]])


@pytest.mark.slow
@pytest.mark.parametrize("form", cal.FLAT_FORMS)
def test_flat_stretches_get_no_false_date(form, seed):
    """No date on a stretch whose trend stays flat below its limit, with independent and with
    AR(1)-correlated inspections: accepted at <= 0.10 of 60 cases (target 0.05; at the
    measured 0.03 the bound fails with probability about 0.3 %).

    Break (30 cases, seed 777): independent inspections (PHI_GRID = [0]) gave 0.10 false dates
    on flat_ar1, at the bound: this test has little power against that break (the AR(1) test
    above catches it on the crossing cases).
    """
    cases = _cases(form, 60, seed)
    assert cases["dated"].mean() <= 0.10, (seed, cases["status"].value_counts())


def _log_q(form, g):
    evo, truth = cal.generate_forecast_case(form, g)
    return evo.years, quantile_series([np.log(m[:, 0]) for m in evo.c_mod], 0.05), truth


def test_reset_test_finds_tampings_and_spares_steady_histories(seed):
    """A step down in the quantiles (an unlogged tamping) is found in most tamped histories and
    in few steady ones (log-linear, AR(1) wander, saturating, convex, flat with wander).

    Break: the covariance taken from the most likely step model instead of the model without
    a step (anti-conservative) found resets in 0.05-0.25 of 20 steady histories per form
    (log-linear 0.05, convex 0.20, flat with wander 0.25) and fails the steady bound.
    Independent inspections (PHI_GRID = [0]) found resets in 0.13 of AR(1) histories (30
    cases), too few to fail the pooled bound alone.
    """
    g = np.random.default_rng(seed)
    found = [detect_reset(*_log_q("tamped_unlogged", g)[:2], g) is not None for _ in range(60)]
    steady = [detect_reset(*_log_q(f, g)[:2], g) is not None
              for f in ("log_linear", "ar1", "saturating", "convex", "flat_ar1")
              for _ in range(30)]
    assert np.mean(found) >= 0.35, np.mean(found)
    assert np.mean(steady) <= 0.05, np.mean(steady)


def test_a_detected_reset_is_reported_and_the_forecast_uses_the_later_inspections(seed):
    g = np.random.default_rng(seed)
    dates = pd.date_range("2020-01-01", periods=13, freq="MS")
    level = np.r_[np.linspace(-0.6, 0.4, 6), np.linspace(-0.9, -0.5, 7)]
    mods = [np.exp(lv + 0.15 * g.standard_normal((200, 1))) for lv in level]
    evo = stretch_evolution("S", range(13), dates, None, mods, labels=("c1",))
    row = forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g).table.iloc[0]
    assert row["reset_after"] == dates[5] and row["reset_before"] == dates[6]
    assert "probably maintained" in row["warnings"]
    assert row["status"] != "already_exceeded"   # the exceedance before the tamping is past


def test_since_uses_only_the_inspections_after_the_maintenance(seed):
    g = np.random.default_rng(seed)
    evo, truth = cal.generate_forecast_case("tamped_logged", g)
    one = forecast_stretch(evo, {"c1": 1.0}, SETTINGS, rng(seed, "a"), since=truth["since"])
    keep = evo.dates > truth["since"]
    cut = stretch_evolution("GEN", [t for t, k in zip(evo.taus, keep) if k], evo.dates[keep],
                            None, [m for m, k in zip(evo.c_mod, keep) if k], labels=("c1",))
    two = forecast_stretch(cut, {"c1": 1.0}, SETTINGS, rng(seed, "a"))
    trend = ["status", "trend", "date", "band_low", "band_high", "form", "horizon_end"]
    pd.testing.assert_frame_equal(one.table[trend], two.table[trend])
    assert (one.table["n_inspections_fitted"].iloc[0] == keep.sum()
            == two.table["n_inspections"].iloc[0])
    assert one.table["n_inspections"].iloc[0] == len(evo.taus)   # the history is kept
    after = forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g, since=evo.dates[-1]).table.iloc[0]
    assert (after["status"], after["trend"]) == ("no_trend", "not_inspected_since_maintenance")


def test_the_backtest_prefers_the_true_bend(seed):
    """On a strongly accelerating and a strongly saturating history the ensemble puts most of
    its draws on the matching form (their weight from the held-out log predictive density).

    Break: the scores set to 0 (weights from the prior alone) gave the saturating history its
    own form in 0 of 10 (accelerating 9 of 10) and failed."""
    g = np.random.default_rng(seed)
    t = np.arange(13) / 12.0
    wins = {"accelerating": 0, "saturating": 0}
    for _ in range(10):
        for form, trend in (("accelerating", 1.5 * t ** 3), ("saturating", 1.5 * t / (t + 0.2))):
            logs = [np.log(0.2) + tr + 0.02 * g.standard_normal() + 0.2 * g.standard_normal(200)
                    for tr in trend]
            fc = fcm.forecast_event(t, quantile_series(logs, 0.05), SETTINGS, g)
            w = {c.name: c.weight for c in fc.checks}
            wins[form] += max(w, key=w.get) == form
    assert wins["accelerating"] >= 7 and wins["saturating"] >= 7, wins


def test_grid_fit_matches_least_squares_when_the_scatter_is_known():
    """On the (sigma^2, phi = 0) cell the GLS coefficients are ordinary least squares."""
    g = np.random.default_rng(1)
    t = np.arange(10) / 12.0
    y = 0.3 + 0.8 * t + 0.05 * g.standard_normal(10)
    x = np.column_stack([np.ones(10), t])
    fit = fcm.grid_fit(x, y, np.full(10, 1e-6), t)
    c = np.flatnonzero(fit.phi == 0.0)[5]
    np.testing.assert_allclose(fit.beta[c], np.linalg.lstsq(x, y, rcond=None)[0], rtol=1e-6)


def test_statuses_are_the_contract(seed):
    cases = _cases("log_linear", 4, seed)
    assert set(cases["status"]) <= set(STATUSES)


def test_curvature_is_flagged_lack_of_fit(seed):
    """A trend that turns down steadily (no step) fits no form; a lack-of-fit row says so
    (and carries the band of every form mixed by its backtest, if that band crosses)."""
    g = np.random.default_rng(seed)
    dates = pd.date_range("2020-01-01", periods=12, freq="MS")
    level = np.r_[np.linspace(-1.2, -0.3, 6), np.linspace(-0.3, -1.2, 6)]
    mods = [np.exp(lv + 0.1 * g.standard_normal((200, 1))) for lv in level]
    evo = stretch_evolution("S", range(12), dates, None, mods, labels=("c1",))
    row = add_actions(forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g).table).iloc[0]
    assert row["status"] in ("lack_of_fit", "beyond_horizon")
    if row["status"] == "lack_of_fit":
        assert "no trend form fits" in row["reason"]
        assert "no date can be forecast" not in row["reason"] or pd.isna(row["band_low"])


def test_a_rise_no_form_fits_keeps_a_band_that_is_not_late(seed):
    """A history flat for half a year and then rising steadily (a broken line in ln C: outside
    every trend form of the estimator) fails the backtest of every form; the row still carries
    a band (every form mixed by its held-out predictive density) whose early end is at or before
    the true date in at least 11 of 12 histories (about 0.9 of the rows get lack_of_fit).

    Break: a lack-of-fit row without a band (the code before the mixed band) left 7 of 8 such
    histories without a band (seeds 1000-1007), and this test fails.
    """
    g = np.random.default_rng(seed)
    dates = pd.date_range("2020-01-01", periods=13, freq="MS")
    slope, sig = 0.09, 0.15       # ln C per month after the bend; spread over the realizations
    level = -1.6 + slope * np.clip(np.arange(13) - 6, 0, None)
    # the true date: the first monthly inspection at which ln C's 95th percentile reaches 0
    months = int(np.ceil(6 + (1.6 - sig * 1.6449) / slope))
    true = dates[0] + pd.DateOffset(months=months)
    settings = ForecastSettings.from_config({"n_draws": 100})
    not_late, statuses = 0, []
    for _ in range(12):
        mods = [np.exp(lv + sig * g.standard_normal((200, 1))) for lv in level]
        evo = stretch_evolution("S", range(13), dates, None, mods, labels=("c1",))
        row = add_actions(forecast_stretch(evo, {"c1": 1.0}, settings, g).table).iloc[0]
        statuses.append(row["status"])
        not_late += bool(pd.notna(row["band_low"]) and row["band_low"] <= true + pd.Timedelta(
            days=2))
        if row["status"] == "lack_of_fit" and pd.notna(row["band_low"]):
            assert row["action"] == "plan_by" and "no trend form fits" in row["reason"]
    assert not_late >= 11, (not_late, statuses)


def test_an_early_side_form_keeps_its_floor_when_it_fails_the_backtest(seed):
    """Saturating (hyperbolic: outside the estimator's family) truths with a strong rise (3-6
    spreads), where the accelerating form often fails its lack-of-fit tests while another form
    passes: it still holds about FORM_FLOOR of the predictive draws (the half-split backtest
    cannot rule out an acceleration that develops late), so the band's early end keeps its
    dates.

    Break: the floor given to passing forms only (the earlier rule) left such a form no draws,
    and this test fails (its share 0 in every such history; 10 of 24 histories, seed 5).
    """
    g = np.random.default_rng(seed)
    shares = []
    for _ in range(24):
        evo, _ = cal.generate_forecast_case("saturating", g, rise_sigmas=(3.0, 6.0))
        series = quantile_series([np.log(m[:, 0]) for m in evo.c_mod], 0.05)
        fc = fcm.forecast_event(evo.years, series, SETTINGS, g, detect=False)
        acc = next(c for c in fc.checks if c.name == "accelerating")
        if np.isfinite(acc.p_backtest) and not acc.passed and fc.status != "lack_of_fit":
            shares.append(acc.weight)
    assert len(shares) >= 4, shares       # the situation arises (about 0.4 of the histories)
    floor = fcm.FORM_FLOOR / (1.0 + len(fcm.FLOOR_FORMS) * fcm.FORM_FLOOR)  # after renormalising
    assert min(shares) >= floor - 1e-9, shares


def test_already_exceeded_is_decided_on_the_interval(seed):
    g = np.random.default_rng(seed)
    dates = pd.date_range("2020-01-01", periods=4, freq="MS")
    # p = 0.3 at tau 2: far above 0.05 with 60 realizations; p = 0.067 (4/60) alone is not
    mods = [np.where(g.random((60, 1)) < p, 2.0, 0.5) * np.exp(0.01 * g.standard_normal((60, 1)))
            for p in (0.0, 0.0, 0.3, 0.3)]
    evo = stretch_evolution("S", range(4), dates, None, mods, labels=("c1",))
    fc = forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g)
    row = fc.table.iloc[0]
    assert row["status"] == "already_exceeded" and row["date"] == dates[2]
    few = [np.r_[np.full(4, 2.0), np.full(56, 0.5)][:, None] for _ in range(4)]
    evo = stretch_evolution("S", range(4), dates, None, few, labels=("c1",))
    row = forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g).table.iloc[0]
    assert row["status"] == "undecided"  # 4/60 = 0.067 is not "above" 0.05 at 90 %


def test_horizon_grows_with_the_span_and_the_line_prior_unless_extended():
    g = rng(5, "horizon")
    evo, _ = cal.generate_forecast_case("log_linear", g)
    span = evo.years[-1]
    row = forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g).table.iloc[0]
    lead = (row["horizon_end"] - evo.dates[-1]).days / 365.25
    assert lead == pytest.approx(fcm.HORIZON_FACTOR * span, abs=0.01)
    assert row["supported_lead_years"] == pytest.approx(lead, abs=0.01)
    prior = SlopePrior(0.3, 0.01, support_years=3 * span)
    row = forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g, priors={"c1": prior}).table.iloc[0]
    lead = (row["horizon_end"] - evo.dates[-1]).days / 365.25
    assert lead == pytest.approx(min(10.0, fcm.HORIZON_FACTOR * 3 * span), abs=0.01)
    extended = ForecastSettings.from_config({"n_draws": 50, "extend_horizon": True})
    row = forecast_stretch(evo, {"c1": 1.0}, extended, g).table.iloc[0]
    assert (row["horizon_end"] - evo.dates[-1]).days / 365.25 == pytest.approx(10.0, abs=0.01)
    assert "beyond" in row["warnings"]


def test_forecast_is_reproducible_from_its_seed():
    evo, _ = cal.generate_forecast_case("concave", rng(3, "repro"))
    one = forecast_stretch(evo, {"c1": 1.0}, SETTINGS, rng(3, "f"))
    two = forecast_stretch(evo, {"c1": 1.0}, SETTINGS, rng(3, "f"))
    pd.testing.assert_frame_equal(one.table, two.table)
    pd.testing.assert_frame_equal(one.curves, two.curves)


def test_deterministic_stretch_gets_an_answer_and_a_warning():
    dates = pd.date_range("2020-01-01", periods=5, freq="MS")
    mods = [np.full((30, 1), 0.5 + 0.01 * k) for k in range(5)]
    evo = stretch_evolution("S", range(5), dates, None, mods, labels=("c1",))
    row = forecast_stretch(evo, {"c1": 1.0}, SETTINGS, rng(1)).table.iloc[0]
    assert row["status"] in STATUSES
    assert "no spread" in row["warnings"]


def test_backtest_split_keeps_three_for_the_fit():
    assert backtest_split(4) == 3 and backtest_split(13) == 7


# --------------------------------------------------------------------------------------------
# Maintenance: the status speaks of the current state, the trend of the track since the last
# maintenance. Cases: a stretch degrading log-linearly past its limit, tamped, then degrading
# again from a low level (a history no trend form of the forecast has: a step down).


def _tamped_case(g, n=100, k_before=6, k_after=6, step_days=61):
    """(evolution, tamping date): ln C rises through the limit (decided "above"), a tamping
    between inspections k_before - 1 and k_before resets it far below, then it rises slowly."""
    k = k_before + k_after
    dates = pd.Timestamp("2020-01-06") + pd.to_timedelta(step_days * np.arange(k), unit="D")
    rise = np.linspace(-0.8, 0.6, k_before) + 0.03 * g.standard_normal(k_before)
    after = -1.2 + 0.15 * np.arange(k_after) * step_days / 365.25 + 0.03 * g.standard_normal(
        k_after)
    level = np.r_[rise, after]
    mods = [np.exp(lv + 0.15 * g.standard_normal((n, 1))) for lv in level]
    tamped = dates[k_before - 1] + pd.Timedelta(days=step_days // 2)
    return stretch_evolution("T", range(k), dates, None, mods, labels=("c1",)), tamped


def test_a_stretch_tamped_after_an_exceedance_is_not_already_exceeded(seed):
    """Ten histories decided "above" before a tamping and "below" at every inspection after:
    the status follows the last inspection, with or without the maintenance log.

    Today's code (before this change) answered already_exceeded on every one of them (any past
    "above" decided the status); breaking the branch back to "any above" fails this test."""
    for i in range(10):
        g = rng(seed, "tamped", i)
        evo, tamped = _tamped_case(g)
        for since in (None, tamped):
            table = add_actions(forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g,
                                                 since=since).table)
            row = table.iloc[0]
            assert row["last_decision"] == "below", (seed, i)
            assert row["status"] != "already_exceeded", (seed, i, since, row["status"])
            assert row["action"] != "act_now"
            assert "It was above the risk level" in row["reason"]
            assert pd.notna(row["last_above"]) and row["last_above"] < tamped


def test_the_trend_is_fitted_since_the_last_maintenance(seed):
    """With the tamping date the trend is fitted on the six inspections after it (a steady
    rise: a date band or beyond the horizon, never lack of fit); without it the step down is
    fitted with the rest. Broken by fitting every inspection whatever the date (the
    n_inspections_fitted check fails and lack_of_fit comes back in most cases)."""
    statuses = []
    for i in range(8):
        g = rng(seed, "since", i)
        evo, tamped = _tamped_case(g)
        fc = forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g, since=tamped)
        row = fc.table.iloc[0]
        assert row["n_inspections_fitted"] == 6 and row["n_inspections"] == 12
        assert row["last_maintenance"] == tamped
        assert fc.curves["date"].min() > tamped
        assert fc.exceedance["since_last_maintenance"].sum() == 6 * 2  # c1 and any
        statuses.append(row["status"])
    assert sum(s in ("forecast", "beyond_horizon") for s in statuses) >= 6, statuses


def test_a_stretch_maintained_after_its_last_inspection_waits_for_an_inspection(seed):
    """Decided "above" at its last inspection, then tamped: inspect it, not act now (today's
    code had no maintenance at all and said already_exceeded)."""
    g = rng(seed, "after")
    evo, _ = _tamped_case(g, k_after=0)
    late = evo.dates[-1] + pd.Timedelta(days=10)
    row = add_actions(forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g,
                                       since=late).table).iloc[0]
    assert row["last_decision"] == "above"
    assert (row["status"], row["trend"], row["action"]) == (
        "no_trend", "not_inspected_since_maintenance", "inspect")
    assert "inspect the stretch" in row["answer"]


def test_already_exceeded_needs_the_last_inspection_above(seed):
    """A run of "above" at the end dates the exceedance from its first inspection; an "above"
    followed by an undecided inspection is undecided now (today's code: already_exceeded)."""
    g = np.random.default_rng(seed)
    dates = pd.date_range("2020-01-01", periods=5, freq="MS")

    def mods(ps):
        return [np.where(g.random((60, 1)) < p, 2.0, 0.5) * np.exp(
            0.01 * g.standard_normal((60, 1))) for p in ps]

    evo = stretch_evolution("S", range(5), dates, None, mods((0.0, 0.3, 0.0, 0.3, 0.3)),
                            labels=("c1",))
    row = forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g).table.iloc[0]
    assert row["status"] == "already_exceeded" and row["exceeded_since"] == dates[3]
    few = mods((0.0, 0.3, 0.3, 0.3, 0.0))
    evo = stretch_evolution("S", range(5), dates, None, few, labels=("c1",))
    row = forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g).table.iloc[0]
    assert row["last_decision"] != "above" and row["status"] != "already_exceeded"


def test_an_exceeded_stretch_keeps_its_band_and_acts_now(seed):
    """A steady rise decided "above" at its last inspection: the row acts now, dated from the
    first inspection of the trailing run above, and carries the trend's band, which starts at
    the last inspection (the state then is at the limit in most draws); the reason quotes it.
    Broken by the earlier band of the future inspections only (band_low the next inspection,
    a reason without the band): the test fails."""
    g = rng(seed, "exceeded-band")
    dates = pd.date_range("2020-01-01", periods=13, freq="MS")
    level = np.linspace(-0.9, 0.35, 13) + 0.02 * g.standard_normal(13)
    mods = [np.exp(lv + 0.12 * g.standard_normal((200, 1))) for lv in level]
    evo = stretch_evolution("S", range(13), dates, None, mods, labels=("c1",))
    row = add_actions(forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g).table).iloc[0]
    assert row["status"] == "already_exceeded" and row["action"] == "act_now"
    assert row["date"] == row["exceeded_since"] <= dates[-1]
    assert pd.notna(row["band_low"]) and pd.notna(row["band_high"])
    assert row["band_low"] == dates[-1] <= row["band_high"]
    assert f"band {dates[-1].date()} to {row['band_high'].date()}" in row["reason"]
    assert "maintenance is due now" in row["reason"]


def test_the_band_leaves_the_stricter_tail_before_its_early_end():
    """band_low is the band_early_tail quantile of the crossing draws and band_high the
    band_early_tail + band one (band the total level), by order statistic with "never" kept:
    by default the 2.5 % and 95 % draws; a band_early_tail of 1 - band or more is refused
    naming the setting.

    Broken by the central band (band_quantiles returning (1 -+ band) / 2): band_low at the
    3.75 % draw and band_high at the 96.25 % one, the test failed."""
    settings = ForecastSettings.from_config({})
    assert (settings.band, settings.band_early_tail) == (0.925, 0.025)
    draws = np.r_[np.arange(1.0, 951.0), np.full(50, np.inf)]   # 5 % never cross
    np.random.default_rng(3).shuffle(draws)
    median, low, high = fcm.crossing_band(draws, settings)
    # order statistics floor(p * 999 + 0.5) of the sorted draws 1, 2, ..., 950, inf x 50
    assert (median, low, high) == (501.0, 26.0, 950.0)
    central = ForecastSettings.from_config({"band": 0.9, "band_early_tail": 0.05})
    assert fcm.crossing_band(draws, central)[1:] == (51.0, 950.0)
    with pytest.raises(DataError, match="band_early_tail"):
        ForecastSettings.from_config({"band": 0.95, "band_early_tail": 0.06})


def test_an_earlier_early_end_changes_neither_the_date_nor_the_status(seed):
    """The same draws (same seed) under the default band (2.5 % to 95 %) and the central 90 %
    band (5 % to 95 %): the date (the median), the status and band_high are the same, so
    moving band_low earlier gives no false date and no late end; band_low is no later, and
    earlier on 2 or more of 8 rows (about 0.7 each: the test fails by chance in about 0.1 % of
    seeds); the row says what the band is (band_level, band_early_tail).

    Broken by band_quantiles ignoring band_early_tail (centred on band): band_high earlier
    than the central band's, the test failed."""
    strict = ForecastSettings.from_config({"n_draws": 100})
    central = ForecastSettings.from_config({"n_draws": 100, "band": 0.9, "band_early_tail": 0.05})
    earlier = 0   # ties are common (the crossings fall on future inspections): 8 histories
    for i in range(8):
        g = rng(seed, "early-end", i)
        evo, truth = cal.generate_forecast_case("log_linear", g, strict.risk_level)
        rows = [forecast_stretch(evo, {"c1": 1.0}, s, rng(seed, "early-end-draws", i))
                .table.iloc[0] for s in (strict, central)]
        assert rows[0]["status"] == rows[1]["status"]
        for col in ("date", "band_high"):
            assert rows[0][col] == rows[1][col] or pd.isna(rows[0][col]) and pd.isna(
                rows[1][col]), (col, rows[0][col], rows[1][col])
        assert (rows[0]["band_level"], rows[0]["band_early_tail"]) == (0.925, 0.025)
        if pd.notna(rows[1]["band_low"]):
            assert rows[0]["band_low"] <= rows[1]["band_low"]
            earlier += rows[0]["band_low"] < rows[1]["band_low"]
    assert earlier >= 2


def _rise_rate(form, n, seed):
    """Share of n generated histories of ``form`` whose rise test is significant at 0.05."""
    p = []
    for i in range(n):
        evo, _ = cal.generate_forecast_case(form, rng(seed, "rise-level", form, i))
        p.append(fcm.rise_p(evo.years, quantile_series([np.log(m[:, 0]) for m in evo.c_mod],
                                                         SETTINGS.risk_level)))
    return float(np.mean(np.array(p) < 0.05))


@pytest.mark.slow
def test_the_rise_test_holds_its_level_with_correlated_inspections(seed):
    """rise_p below 0.05 on at most 0.11 of 300 flat histories with the AR(1) wander (measured
    0.06-0.08: slightly above the level, the grid's posterior on short records leaning to less
    persistence), at most 0.05 of 300 flat ones with independent scatter (measured 0.01), and
    at least 0.80 of 100 log-linear rises (measured 0.90-0.92).

    Broken by the rise test without the AR(1) wander's variance (rise_p on the PHI_GRID = [0]
    cells only): 0.20 of the flat AR(1) histories significant, the test failed."""
    assert _rise_rate("flat_ar1", 300, seed) <= 0.11
    assert _rise_rate("flat", 300, seed) <= 0.05
    assert _rise_rate("log_linear", 100, seed) >= 0.80


@pytest.mark.slow
def test_a_wander_drifting_up_is_not_dated_without_a_significant_rise(seed):
    """Flat AR(1) histories of two years or more whose wander drifted up (the 95th
    percentile's least-squares slope over 2 standard errors under independent errors, the last
    within e^0.45 of the limit: the histories that got false dates) and whose rise test is not
    significant: the first whose predictive median crosses within the horizon (about one in
    four) is `no_significant_rise`, without a date, with its band, the action no action before
    its early end and a reason that never says "no date can be forecast"; no dated row has an
    insignificant rise. Such a history is about one in a hundred flat AR(1) histories (3,000
    tries at most; 6-19 CPU-s over seeds 1-5). On 20 drifted histories (seed 5, whatever their
    rise) the rule dates 4, the rule before it 7.

    Breaks: the date given whenever the median crosses (rise_level 1, the rule before the rise
    test): the row is `forecast` with a date, the test failed; the rise test without the AR(1)
    wander's variance (rise_p on the PHI_GRID = [0] cells): no drifted history is insignificant
    within the tries, the test failed."""
    found, i = None, 0
    while found is None and i < 3000:
        g = rng(seed, "drifted-flat", i)
        i += 1
        evo, _ = cal.generate_forecast_case("flat_ar1", g, SETTINGS.risk_level)
        q95 = [np.quantile(np.log(m[:, 0]), 0.95) for m in evo.c_mod]
        fit = scipy.stats.linregress(evo.years, q95)
        if evo.years[-1] < 2.0 or fit.slope <= 2.0 * fit.stderr or q95[-1] < -0.45:
            continue
        series = quantile_series([np.log(m[:, 0]) for m in evo.c_mod], SETTINGS.risk_level)
        if fcm.rise_p(evo.years, series) < 0.05:   # the default rise_level
            continue
        row = add_actions(forecast_stretch(evo, {"c1": 1.0}, SETTINGS, g).table).iloc[0]
        assert not (row["status"] == "forecast" and row["p_rise"] >= 0.05), (seed, i,
                                                                              row["p_rise"])
        if row["status"] == "no_significant_rise":
            found = row
    assert found is not None, (seed, i)
    row = found
    assert pd.isna(row["date"]) and pd.notna(row["band_low"]) and row["p_rise"] >= 0.05
    assert row["action"] == "no_action_before" and row["action_date"] == row["band_low"]
    assert "not risen significantly" in row["reason"]
    assert "no date can be forecast" not in row["reason"]
