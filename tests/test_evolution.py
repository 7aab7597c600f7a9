"""Container and per-inspection statistics of the long-term evolution, and its figures."""

import numpy as np
import pandas as pd
import pytest
from scipy import integrate, stats

from trackuq.decisions.evolution import YEAR, positive_pdf, stretch_evolution, summary_table
from trackuq.decisions.exceedance import ANY, exceedance_table
from trackuq.decisions.forecast import ForecastSettings, forecast_stretch
from trackuq.dynamics.indicators import INDICATOR_LABELS
from trackuq.errors import DataError
from trackuq.seeds import rng


def synthetic(stretch, n, n_insp, seed, months=3):
    """Log-normal indicators growing over time (a shape, not a truth: no answer is checked)."""
    g = rng(seed, "synthetic", stretch)
    dates = pd.date_range("2010-01-01", periods=n_insp, freq=f"{months}MS")
    t = np.asarray((dates - dates[0]) / YEAR)
    mods, sims = [], []
    for tk in t:
        y = np.log(np.linspace(1.0, 2.0, 9)) + 0.3 * tk + 0.15 * g.standard_normal((n, 9))
        mods.append(np.exp(y))
        sims.append(np.exp(y - 0.1 * g.standard_normal((n, 9))))
    return stretch_evolution(stretch, range(n_insp), dates, sims, mods)


def test_summary_table_matches_numpy():
    evo = synthetic("S1", 50, 3, 1)
    table = summary_table(evo)
    assert len(table) == 3 * 2 * 9
    row = table[(table.tau == 2) & (table.source == "mod") & (table.indicator == "c5")].iloc[0]
    col = evo.c_mod[2][:, 4]
    assert row["n"] == 50
    assert row["mean"] == pytest.approx(col.mean())
    assert row["std"] == pytest.approx(col.std(ddof=1))
    assert row["q05"] == pytest.approx(np.quantile(col, 0.05))
    assert row["q95"] == pytest.approx(np.quantile(col, 0.95))


def test_realizations_may_differ_between_inspections_and_c_sim_is_optional():
    g = rng(2, "n")
    mods = [np.exp(g.standard_normal((n, 2))) for n in (30, 60, 90)]
    evo = stretch_evolution("S", [0, 1, 2], ["2020-01-01", "2020-02-01", "2020-03-01"], None,
                            mods, labels=("c5", "c1"))
    assert evo.labels == ("c1", "c5")  # catalogue order
    assert list(summary_table(evo)["n"].unique()) == [30, 60, 90]


@pytest.mark.parametrize("mutate, message", [
    (lambda m: m[1].__setitem__((3, 2), -1.0), "tau 1, c_mod: row 3, c3"),
    (lambda m: m[0].__setitem__((0, 0), np.nan), "tau 0, c_mod: row 0, c1"),
])
def test_bad_arrays_name_tau_row_and_indicator(mutate, message):
    mods = [np.ones((5, 9)) for _ in range(2)]
    mutate(mods)
    with pytest.raises(DataError, match=message):
        stretch_evolution("S", [0, 1], ["2020-01-01", "2021-01-01"], [np.ones((5, 9))] * 2, mods)


def test_bad_structure_is_refused():
    ones = np.ones((5, 9))
    with pytest.raises(DataError, match="strictly increasing"):
        stretch_evolution("S", [0, 1], ["2021-01-01", "2020-01-01"], [ones] * 2, [ones] * 2)
    with pytest.raises(DataError, match="paired"):
        stretch_evolution("S", [0], ["2020-01-01"], [ones], [np.ones((6, 9))])
    with pytest.raises(DataError, match=r"shape \(n, 9\)"):
        stretch_evolution("S", [0], ["2020-01-01"], [np.ones((5, 8))], [np.ones((5, 8))])
    with pytest.raises(DataError, match="distinct labels"):
        stretch_evolution("S", [0], ["2020-01-01"], None, [ones[:, :1]], labels=("c10",))


def test_positive_pdf_integrates_to_one_on_positive_axis():
    g = rng(4, "kde")
    samples = np.exp(0.5 + 0.6 * g.standard_normal(2000))
    x = np.geomspace(1e-4, 1e3, 20001)
    total = integrate.trapezoid(positive_pdf(samples, x), x)
    assert total == pytest.approx(1.0, abs=2e-3)  # no mass below zero to lose
    xs = np.array([1.0, 1.6, 2.5])
    np.testing.assert_allclose(positive_pdf(samples, xs),
                               stats.lognorm.pdf(xs, 0.6, scale=np.exp(0.5)), rtol=0.1)
    with pytest.raises(DataError):
        positive_pdf(samples, np.array([-1.0, 1.0]))


@pytest.mark.parametrize("bw_method", ["scott", "silverman"])
def test_figure_kde_equals_scipy(bw_method):
    """The figures' 1-D kernel estimate is scipy.stats.gaussian_kde's, written in numpy: the
    same values on a skewed sample, in blocks (more points than one block holds) or not.
    Tried break: the bandwidth's std with ddof=0 fails (every point, at n = 3 by a factor)."""
    from trackuq.stats.kde import pdf_1d

    g = rng(5, "kde-scipy")
    for n in (3, 400, 5000):
        samples = np.exp(g.normal(0.0, 0.7, n))
        x = np.linspace(-1.0, samples.max() * 1.2, 701)
        ref = stats.gaussian_kde(samples, bw_method=bw_method)(x)
        np.testing.assert_allclose(pdf_1d(samples, x, bw_method), ref, rtol=1e-10, atol=1e-300)
    for bad in ([1.0], [2.0, 2.0, 2.0]):   # no bandwidth to take: refused, as scipy refuses
        with pytest.raises(ValueError, match="2 distinct finite samples"):
            pdf_1d(np.array(bad), x, bw_method)


@pytest.mark.slow
def test_figures_write_pngs(tmp_path):
    from trackuq.report.figures import evolution as fe

    evo = synthetic("S1", 60, 8, 13)
    c_star = dict(zip(INDICATOR_LABELS, np.linspace(1.0, 2.0, 9) * 2.0))
    fc = forecast_stretch(evo, c_star, ForecastSettings.from_config({"n_draws": 50}),
                          rng(1, "fig"))
    mod = summary_table(evo).query("source == 'mod'")

    def pivot(col):
        return mod.pivot(index="tau", columns="indicator", values=col)[list(INDICATOR_LABELS)]

    vec = np.array(list(c_star.values()))
    paths = {name: tmp_path / f"{name}.png" for name in ("f8", "f9", "f10", "grid")}
    fe.plot_figure8(evo.c_sim[0], evo.c_mod[0], evo.c_sim[-1], evo.c_mod[-1], paths["f8"])
    fe.plot_figure9(list(evo.c_mod), [f"tau_{t}" for t in evo.taus], vec, paths["f9"])
    fe.plot_figure10(evo.dates, pivot("mean"), pivot("q05"), pivot("q95"), vec, paths["f10"])
    fe.plot_exceedance_grid(fc.exceedance, fc.curves, fc.table, paths["grid"])
    for path in paths.values():
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(fc.table["indicator"]) == set(INDICATOR_LABELS) | {ANY}
    with pytest.raises(ValueError, match="shape"):
        fe.plot_figure8(np.ones((5, 8)), evo.c_mod[0], evo.c_sim[-1], evo.c_mod[-1],
                        tmp_path / "bad.png")


def test_exceedance_counts_and_any_on_same_realization():
    base = np.ones((4, 9))
    mod = base.copy()
    mod[0, 0] = 3.0            # realization 0 exceeds c1
    mod[1, 0] = mod[1, 8] = 3  # realization 1 exceeds c1 and c9: counted once in "any"
    evo = stretch_evolution("S", [0], ["2020-01-01"], [base], [mod])
    table = exceedance_table(evo, dict(zip(INDICATOR_LABELS, [2.0] * 9)), 0.9, 0.05)
    by = table.set_index("indicator")
    assert by.loc["c1", "n_exceed"] == 2 and by.loc["c9", "n_exceed"] == 1
    assert by.loc["c2", "n_exceed"] == 0
    assert by.loc[ANY, "n_exceed"] == 2 and by.loc[ANY, "p"] == 0.5
    assert (table["ci_low"] <= table["p"]).all() and (table["p"] <= table["ci_high"]).all()
