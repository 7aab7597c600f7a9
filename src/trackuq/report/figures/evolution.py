"""Figures of the long-term evolution (paper section 5.2) and of the maintenance forecast.

Figure 8: PDFs of C_sim and C_mod at tau_0 and tau_K for the nine indicators (3 x 3).
Figure 9: PDFs of C_mod / c* for a list of inspections (3 x 3).
Figure 10, generalised to every indicator: mean and 90 % band of C_mod against the inspection
date, with the threshold c*_j.
Exceedance: P(C_j_mod > c*_j) against date, observed with the interval of its decision
(trackuq.decisions.exceedance) and modelled by the forecast's trend with its prediction band
(trackuq.decisions.forecast), the risk level and the forecast date with its band.

PDFs are kernel estimates on ln c mapped back (trackuq.decisions.evolution.positive_pdf), so no mass
falls below zero. Forces (c5-c9) are drawn in kN, accelerations in m/s^2.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.dates as mdates  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from trackuq.decisions.evolution import positive_pdf  # noqa: E402
from trackuq.decisions.exceedance import ANY  # noqa: E402
from trackuq.dynamics.indicators import (  # noqa: E402
    CATALOGUE,
    INDICATOR_DESCRIPTIONS,
    INDICATOR_LABELS,
    N_INDICATORS,
    indicator,
    to_display,
)
from trackuq.report.figures import grid_layout, save_figure  # noqa: E402

SIM_COLOUR, MOD_COLOUR = "#d7301f", "#2b5cab"
#: What a title says of C_mod when no noise model was applied (C_mod = C_sim, Eq 20 without B_out)
NO_NOISE = "no output noise applied (C_mod = C_sim)"
#: Display scale and unit per indicator: accelerations as they are, forces in kN.
DISPLAY = [(s.display_scale, s.display_unit.replace("^2", "$^2$")) for s in CATALOGUE]


def noise_applied(c_mod_paths) -> bool:
    """Whether any of these c_mod.csv tables carries model-error output noise: their column
    ``noise_model`` names the model, or says "none" when C_mod = C_sim."""
    for path in [c_mod_paths] if isinstance(c_mod_paths, str) else c_mod_paths:
        models = pd.read_csv(path, usecols=["noise_model"], keep_default_na=False)["noise_model"]
        if (models.astype(str).str.strip() != "none").any():
            return True
    return False


def _check(arr, name) -> np.ndarray:
    a = np.asarray(arr, dtype=float)
    if a.ndim != 2 or a.shape[1] != N_INDICATORS:
        raise ValueError(f"{name}: expected shape (n, {N_INDICATORS}), got {a.shape}")
    return a


def _grid_for(*columns, n: int = 300) -> np.ndarray:
    """Positive evaluation grid covering all samples with a margin (geometric spacing)."""
    lo = min(np.min(c) for c in columns)
    hi = max(np.max(c) for c in columns)
    return np.geomspace(lo / 1.5, hi * 1.5, n)


def _title(ax, j):
    ax.set_title(f"$C_{{{j + 1}}}$: {INDICATOR_DESCRIPTIONS[j]}", fontsize=8)


def _pdf_axis(ax, j, xlabel: str) -> None:
    """Title, labels and limits of one indicator's density panel."""
    _title(ax, j)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel("PDF", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_ylim(bottom=0)


def _density(ax, samples, x, scale=1.0, **style) -> None:
    """PDF of positive samples on x; a sample without spread (the local model with delta = 0
    gives identical tracks, hence identical C_sim) is a Dirac mass, drawn as a vertical line."""
    samples = np.asarray(samples, dtype=float)
    if np.ptp(samples) <= 1e-12 * max(abs(samples).max(), 1e-300):
        ax.axvline(samples[0] * scale, **style)
        return
    ax.plot(x * scale, positive_pdf(samples, x) / scale, **style)


def plot_figure8(c_sim_0, c_mod_0, c_sim_k, c_mod_k, path, tau_labels=("tau_0", "tau_K"),
                 noise: bool = True) -> None:
    """Figure 8: PDFs of C_sim (red) and C_mod (blue) at tau_0 (dashed) and tau_K (solid);
    ``noise``: whether C_mod carries output noise (the title says so only then)."""
    arrays = [_check(a, n) for a, n in ((c_sim_0, "c_sim_0"), (c_mod_0, "c_mod_0"),
                                       (c_sim_k, "c_sim_k"), (c_mod_k, "c_mod_k"))]
    styles = [(SIM_COLOUR, "--", f"$C^{{sim}}$ {tau_labels[0]}"),
              (MOD_COLOUR, "--", f"$C^{{mod}}$ {tau_labels[0]}"),
              (SIM_COLOUR, "-", f"$C^{{sim}}$ {tau_labels[1]}"),
              (MOD_COLOUR, "-", f"$C^{{mod}}$ {tau_labels[1]}")]
    fig, axes = plt.subplots(3, 3, figsize=(12, 9))
    for j, ax in enumerate(axes.flat):
        scale, unit = DISPLAY[j]
        x = _grid_for(*(a[:, j] for a in arrays))
        for a, (colour, ls, label) in zip(arrays, styles):
            _density(ax, a[:, j], x, scale, color=colour, ls=ls, lw=1.3, label=label)
        _pdf_axis(ax, j, f"$c_{{{j + 1}}}$ ({unit})")
    axes.flat[0].legend(fontsize=7, frameon=False)
    what = (" without (sim) and with (mod) output noise" if noise else f", {NO_NOISE}")
    fig.suptitle(f"PDFs of the indicators{what}, first and last inspection (paper Figure 8)",
                 fontsize=10)
    grid_layout(fig)
    save_figure(fig, path)


def plot_figure9(c_mod_list, tau_labels, thresholds, path, noise: bool = True) -> None:
    """Figure 9: PDFs of C_mod_j / c*_j for several inspections; the vertical line is c*."""
    arrays = [_check(a, f"c_mod_list[{i}]") for i, a in enumerate(c_mod_list)]
    if len(arrays) != len(tau_labels) or not arrays:
        raise ValueError("plot_figure9: one tau label per array, at least one array")
    c_star = np.asarray(thresholds, dtype=float)
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, len(arrays)))
    fig, axes = plt.subplots(3, 3, figsize=(12, 9))
    for j, ax in enumerate(axes.flat):
        ratios = [a[:, j] / c_star[j] for a in arrays]
        x = _grid_for(*ratios, [1.05])
        for r, colour, label in zip(ratios, colours, tau_labels):
            _density(ax, r, x, color=colour, lw=1.3, label=str(label))
        ax.axvline(1.0, color="k", lw=1.0, ls=":")
        _pdf_axis(ax, j, f"$c_{{{j + 1}}} / c^*_{{{j + 1}}}$")
    axes.flat[0].legend(fontsize=7, frameon=False, title="inspection", title_fontsize=7)
    what = "" if noise else f", {NO_NOISE},"
    fig.suptitle(f"PDFs of $C^{{mod}}_j / c^*_j${what} at several inspections; dotted: "
                 f"threshold (paper Figure 9)", fontsize=10)
    grid_layout(fig)
    save_figure(fig, path)


def plot_figure10(dates, mean, low, high, thresholds, path, band_label="90 % band",
                  noise: bool = True) -> None:
    """Figure 10 for every indicator: mean and band of C_mod against date, with c*_j.

    ``mean``, ``low``, ``high``: (K+1, 9) arrays (e.g. mean, 5 % and 95 % quantiles).
    """
    dates = pd.DatetimeIndex(pd.to_datetime(list(dates)))
    mean, low, high = (np.asarray(a, dtype=float) for a in (mean, low, high))
    for a, name in ((mean, "mean"), (low, "low"), (high, "high")):
        if a.shape != (len(dates), N_INDICATORS):
            raise ValueError(f"plot_figure10: {name} must have shape ({len(dates)}, 9)")
    c_star = np.asarray(thresholds, dtype=float)
    fig, axes = plt.subplots(3, 3, figsize=(12, 9), sharex=True)
    for j, ax in enumerate(axes.flat):
        scale, unit = DISPLAY[j]
        ax.fill_between(dates, low[:, j] * scale, high[:, j] * scale, color=MOD_COLOUR,
                        alpha=0.25, lw=0, label=band_label)
        ax.plot(dates, mean[:, j] * scale, color=MOD_COLOUR, marker="o", ms=3, lw=1.4,
                label="mean")
        ax.axhline(c_star[j] * scale, color="k", ls="--", lw=1.0, label="threshold $c^*$")
        _title(ax, j)
        ax.set_ylabel(f"$C^{{mod}}_{{{j + 1}}}$ ({unit})", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.tick_params(axis="x", labelrotation=30)
    axes.flat[0].legend(fontsize=7, frameon=False)
    what = " with output noise" if noise else f", {NO_NOISE}"
    fig.suptitle(f"Long-term evolution of the indicators{what}: mean, band and threshold "
                 f"(paper Figure 10, all indicators)", fontsize=10)
    grid_layout(fig, bottom=0.75, hgap=0.4)
    save_figure(fig, path)


DECISION_COLOURS = {"below": "#1a9850", "above": "#d73027", "undecided": "#fc8d59"}


def _date_axis(ax) -> None:
    """Dates on every panel, short enough not to collide."""
    locator = mdates.AutoDateLocator(minticks=3, maxticks=6)
    ax.xaxis.set_major_locator(locator)
    ax.xaxis.set_major_formatter(mdates.ConciseDateFormatter(locator))
    ax.tick_params(labelsize=7, labelbottom=True)


def _exceedance_axis(ax, observed: pd.DataFrame, curve: pd.DataFrame, row, title: str) -> None:
    """One event: observed probability with its decision interval (zero counts drawn lightly),
    the model curve with its prediction band, the risk level, the forecast date and band."""
    risk = float(row["risk_level"])
    dates = pd.to_datetime(observed["date"])
    p = observed["p"].to_numpy(float)
    low, high = observed["ci_low"].to_numpy(float), observed["ci_high"].to_numpy(float)
    zero = observed["n_exceed"].to_numpy(int) == 0
    if len(curve):
        cd = pd.to_datetime(curve["date"])
        ax.fill_between(cd, curve["p_low"], curve["p_high"], color=MOD_COLOUR, alpha=0.18, lw=0)
        ax.plot(cd, curve["p_model"], color=MOD_COLOUR, lw=1.2)
    for mask, colour, alpha in ((zero, "#bbbbbb", 0.6), (~zero, "k", 1.0)):
        if mask.any():
            ax.errorbar(dates[mask], p[mask], yerr=np.vstack([p[mask] - low[mask],
                                                              high[mask] - p[mask]]),
                        fmt="none", ecolor=colour, alpha=alpha, lw=0.8, capsize=1.5)
    ax.scatter(dates, p, s=12, zorder=3, c=[DECISION_COLOURS.get(d, "k")
                                            for d in observed["decision"]])
    ax.axhline(risk, color="#d7301f", ls="--", lw=1.0)
    band_low, band_high = row["band_low"], row["band_high"]
    end = row["horizon_end"] if pd.notna(row["horizon_end"]) else dates.iloc[-1]
    if pd.notna(band_low):
        ax.axvspan(band_low, band_high if pd.notna(band_high) else end, color="#fdae61",
                   alpha=0.35, lw=0)
    if pd.notna(row["date"]):
        ax.axvline(row["date"], color="#d7301f", lw=1.2)
    if pd.notna(row.get("last_maintenance", pd.NaT)):  # the trend is fitted after it
        ax.axvline(pd.Timestamp(row["last_maintenance"]), color="#555555", ls=":", lw=1.2)
    # the span the forecast supports: first inspection to the horizon it was allowed
    span = max(end - dates.iloc[0], pd.Timedelta(days=30))
    ax.set_xlim(dates.iloc[0] - 0.03 * span, end + 0.03 * span)
    nonzero_high = high[~zero] if (~zero).any() else np.array([0.0])
    top = min(1.0, max(4.0 * risk, 1.2 * float(np.max(nonzero_high)), 1.2 * float(np.max(p))))
    ax.set_ylim(-0.02 * top, 1.05 * top)
    status = str(row["status"]).replace("_", " ")
    when = ""
    if pd.notna(row["date"]):
        when = f" {pd.Timestamp(row['date']).date()}"
    ax.set_title(f"{title}\n{status}{when}", fontsize=8)
    _date_axis(ax)


def _legend_handles():
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    return [Line2D([], [], marker="o", ls="", color=DECISION_COLOURS["below"],
                   label="observed, decided below"),
            Line2D([], [], marker="o", ls="", color=DECISION_COLOURS["undecided"],
                   label="observed, undecided"),
            Line2D([], [], marker="o", ls="", color=DECISION_COLOURS["above"],
                   label="observed, decided above"),
            Line2D([], [], color="k", lw=0.8, label="confidence interval of the decision"),
            Line2D([], [], color="#bbbbbb", lw=0.8, label="interval with no exceedance"),
            Line2D([], [], color=MOD_COLOUR, lw=1.2, label="trend (model probability)"),
            Patch(color=MOD_COLOUR, alpha=0.18, label="band of the trend"),
            Line2D([], [], color="#d7301f", ls="--", label="risk level"),
            Line2D([], [], color="#d7301f", lw=1.2, label="forecast date"),
            Line2D([], [], color="#555555", ls=":", lw=1.2,
                   label="last maintenance (the trend starts after it)"),
            Patch(color="#fdae61", alpha=0.35, label="band of the forecast date")]


def plot_exceedance_grid(observed: pd.DataFrame, curves: pd.DataFrame, table: pd.DataFrame,
                         path) -> None:
    """Each indicator and "any" (4 x 3 panels) from the tables of trackuq.decisions.forecast:
    ``observed`` = Forecast.exceedance, ``curves``/``table`` = Forecast.curves/.table.
    The legend sits in a panel of its own; each panel has its dates and the time axis ends
    where the forecast's supported horizon ends."""
    labels = [lab for lab in INDICATOR_LABELS + (ANY,) if lab in set(table["indicator"])]
    fig, axes = plt.subplots(4, 3, figsize=(12, 13))
    for ax, lab in zip(axes.flat, labels):
        row = table[table["indicator"] == lab].iloc[0]
        if lab == ANY:
            title = "any indicator (the stretch)"
        else:
            spec = indicator(lab)
            limit = float(to_display(lab, row["threshold"]))
            title = f"{lab}: {spec.description}\nlimit {limit:.3g} {spec.display_unit}"
        _exceedance_axis(ax, observed[observed["indicator"] == lab].sort_values("date"),
                         curves[curves["indicator"] == lab], row, title)
        ax.set_ylabel("P(C > c*)", fontsize=7)
    rest = list(axes.flat[len(labels):])
    for ax in rest:
        ax.axis("off")
    if rest:
        rest[0].legend(handles=_legend_handles(), loc="center", fontsize=7, frameon=False)
    stretch = table["stretch_id"].iloc[0]
    fig.suptitle(f"Stretch {stretch}: probability of exceeding each limit, the decision at each "
                 f"inspection and the forecast of the date it reaches the risk level", fontsize=10)
    grid_layout(fig, bottom=0.45, top=1.0, hgap=1.0)
    save_figure(fig, path)


def plot_indicators_at_tau(c_sim, c_mod, thresholds, path, tau_label: str,
                           noise: bool = True) -> None:
    """The nine indicators at one inspection: PDFs of C_sim and C_mod (Eq 20) with c*_j."""
    c_sim, c_mod = _check(c_sim, "c_sim"), _check(c_mod, "c_mod")
    c_star = np.asarray(thresholds, dtype=float)
    fig, axes = plt.subplots(3, 3, figsize=(12, 9))
    for j, ax in enumerate(axes.flat):
        scale, unit = DISPLAY[j]
        x = _grid_for(c_sim[:, j], c_mod[:, j])
        _density(ax, c_sim[:, j], x, scale, color=SIM_COLOUR, lw=1.3, label="$C^{sim}$")
        _density(ax, c_mod[:, j], x, scale, color=MOD_COLOUR, lw=1.3, label="$C^{mod}$")
        if c_star[j] <= 1.5 * x[-1]:
            ax.axvline(c_star[j] * scale, color="k", lw=1.0, ls=":", label="$c^*$")
        _pdf_axis(ax, j, f"$c_{{{j + 1}}}$ ({unit})")
    axes.flat[0].legend(fontsize=7, frameon=False)
    what = " and C_mod (with output noise)" if noise else f", {NO_NOISE}"
    fig.suptitle(f"Indicators at {tau_label}: C_sim (train model){what}; "
                 f"{c_sim.shape[0]} realizations", fontsize=10)
    grid_layout(fig)
    save_figure(fig, path)
