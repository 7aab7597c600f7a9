"""Figures of the line: Figure 3 (stretches by curvature class, design curvature and cant) and the
PSD check of the synthetic line against its target spectra."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import NullLocator  # noqa: E402

from trackuq import CHANNELS, CURVATURE_CLASSES  # noqa: E402
from trackuq.data import spectra
from trackuq.data.synthetic import design_alignment, target_psd  # noqa: E402
from trackuq.report.figures import grid_layout, save_figure  # noqa: E402

CLASS_COLOURS = {
    "tangent": "#d9d9d9",
    "curve": "#fdb863",
    "curve_entrance": "#80cdc1",
    "curve_exit": "#b2abd2",
}
CLASS_LABELS = {
    "tangent": "tangent",
    "curve": "curve",
    "curve_entrance": "curve entrance",
    "curve_exit": "curve exit",
}


def plot_line_section(stretches, path, step_m: float = 0.5, first: int = 0,
                      count: int = 24) -> None:
    """Figure 3: ``count`` consecutive stretches from the ``first``-th (by start_m), coloured by
    curvature class, with the design curvature (1/km) and cant (mm) against distance (km).

    ``stretches``: the stretches table (as read by ``trackuq.data.measurements.read_stretches``).
    """
    frame = stretches.reset_index() if "stretch_id" not in stretches.columns else stretches
    frame = frame.sort_values("start_m", kind="stable").iloc[first : first + count]
    if frame.empty:
        raise ValueError(f"no stretches in the section starting at index {first}")
    s, curvature, cant = design_alignment(frame, step_m)
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.2), sharex=True)
    for ax in axes:
        for row in frame.itertuples(index=False):
            a, b = row.start_m / 1e3, (row.start_m + row.length_m) / 1e3
            ax.axvspan(a, b, color=CLASS_COLOURS[row.curvature_class], lw=0)
            ax.axvline(a, color="white", lw=0.8)
    axes[0].plot(s / 1e3, 1e3 * curvature, color="k", lw=1.2)
    axes[0].axhline(0, color="k", lw=0.4)
    axes[0].set_ylabel("design curvature (1/km)")
    axes[1].plot(s / 1e3, cant, color="k", lw=1.2)
    axes[1].axhline(0, color="k", lw=0.4)
    axes[1].set_ylabel("design cant (mm)")
    axes[1].set_xlabel("distance along the line (km)")
    axes[1].set_xlim(s[0] / 1e3, s[-1] / 1e3)
    present = [c for c in CURVATURE_CLASSES if c in set(frame["curvature_class"])]
    handles = [plt.Rectangle((0, 0), 1, 1, color=CLASS_COLOURS[c]) for c in present]
    axes[0].legend(handles, [CLASS_LABELS[c] for c in present], ncol=len(present),
                   loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    length = float(frame["length_m"].iloc[0])
    fig.suptitle(f"Line section cut into stretches of S = {length:g} m "
                 f"(signed: positive = left-hand curve)", fontsize=10, y=0.995)
    fig.tight_layout()
    save_figure(fig, path, dpi=130)


def plot_psd_comparison(series: dict, step_m: float, path, level: str = "low",
                        band_m: tuple[float, float] = spectra.BAND_M, segment_m: float = 1000.0,
                        target=None, target_label: str | None = None) -> None:
    """Welch PSD of each channel (one-sided, m^2/(rad/m)) against the target spectrum.

    ``series``: label -> line-long irregularities in mm, shape (4, N), channel order CHANNELS,
    or a list of such arrays (separate runs, pooled). The band of interest is shaded; the
    German spectrum of ``level`` is drawn over the whole frequency axis, and ``target(channel,
    omega)`` (the line's own target, when given) with ``target_label``.
    """
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), sharex=True)
    omega_t = np.geomspace(2 * np.pi / 1000.0, np.pi / step_m, 400)
    lo, hi = 2 * np.pi / band_m[1], 2 * np.pi / band_m[0]
    estimates = {
        label: spectra.welch_psd_runs(x if isinstance(x, (list, tuple)) else [x], step_m, segment_m)
        for label, x in series.items()
    }
    for k, (ax, ch) in enumerate(zip(axes.flat, CHANNELS)):
        ax.axvspan(lo, hi, color="#eef3fb", lw=0)
        for i, (label, (omega, s)) in enumerate(estimates.items()):
            ax.loglog(omega, s[k], lw=0.8, alpha=0.9 if i == 0 else 0.6, label=f"Welch, {label}")
        ax.loglog(omega_t, spectra.target_psd(ch, omega_t, level), "k:", lw=1.0,
                  label=f"German HSR, {level} interference")
        if target is not None:
            ax.loglog(omega_t, target(ch, omega_t), "k--", lw=1.4,
                      label=target_label or "target")
        ax.set_title(f"{ch}" + (" (rail height difference, 2b = 1.5 m)" if ch == "cant" else ""),
                     fontsize=10)
        ax.set_ylim(1e-11, 1e-2)
        ax.yaxis.set_minor_locator(NullLocator())  # nine decades of minor ticks: costly, unread
        ax.grid(True, which="major", lw=0.3)
        if k % 2 == 0:
            ax.set_ylabel("PSD (m$^2$/(rad/m))")
        if k >= 2:
            ax.set_xlabel(r"$\Omega$ (rad/m)")
        top = ax.secondary_xaxis("top", functions=(lambda o: 2 * np.pi / np.maximum(o, 1e-9),
                                                   lambda w: 2 * np.pi / np.maximum(w, 1e-9)))
        if k < 2:
            top.set_xlabel("wavelength (m)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, loc="lower center", ncol=2, frameon=False)
    fig.suptitle(
        f"Synthetic line against its target spectra; shaded: {band_m[0]:g}-{band_m[1]:g} m",
                 fontsize=10)
    grid_layout(fig, left=0.9, right=0.2, bottom=1.2, top=1.1, wgap=0.7, hgap=0.7)  # legend below
    save_figure(fig, path, dpi=130)


def _runs(line, tau: int) -> list[np.ndarray]:
    """Records of a measured ``Line`` at tau: adjoining stretches (by start_m) joined, the shared
    joint sample once; a gap, an overlap or a missing inspection starts a new record."""
    table = line.stretches.sort_values("start_m", kind="stable")
    runs, current, end = [], [], None
    for sid, row in table.iterrows():
        if tau not in line.measured.get(sid, []):
            end = None
            continue
        x = line.read(sid, tau)
        if current and end is not None and abs(row["start_m"] - end) < 1e-6:
            current.append(x[:, 1:])
        else:
            if current:
                runs.append(np.concatenate(current, axis=1))
            current = [x]
        end = row["start_m"] + row["length_m"]
    if current:
        runs.append(np.concatenate(current, axis=1))
    return runs


def plot_psd_check(line, settings, path, taus: tuple[int, ...] | None = None) -> None:
    """PSD check of the synthetic line: ``line`` is the line read back
    (:func:`trackuq.data.measurements.read_line`) or a
    :class:`trackuq.data.synthetic.SyntheticLine`; ``settings`` its
    :class:`~trackuq.data.synthetic.SyntheticLineSettings`. Draws tau_0 (which follows the target)
    and the last inspection (degraded)."""
    if hasattr(line, "irregularities"):
        n_tau = len(line.dates)
        get = line.irregularities
    else:
        n_tau = len(line.taus)
        get = lambda tau: _runs(line, tau)  # noqa: E731
    taus = taus if taus is not None else tuple(sorted({0, n_tau - 1}))
    series = {f"tau_{t}": get(t) for t in taus}
    plot_psd_comparison(series, settings.step_m, path, level=settings.spectrum_level,
                        band_m=(settings.band_min_m, settings.band_max_m),
                        target=lambda ch, omega: target_psd(ch, omega, settings),
                        target_label="target at tau_0: the spectrum x amplitude$^2$ "
                                     "(well-kept line after tamping)")
