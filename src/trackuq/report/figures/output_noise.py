"""Figures of the output-noise identification (paper section 4.3).

Figure 4: the selection criterion over the admissible pairs (N_g, p), one panel per curvature
class: the mean held-out log-likelihood per pair (selection cv) or err (Eq 32, selection err),
the selected pair framed.
Figure 5: joint PDF of C1_mod and C2_mod for one run, with its c_exp and c_sim points.
Marginals: PDFs of eta_exp_j (data) against eta_j of the fitted PCE, j = 1..9, log scale,
with the level 1/nu that bounds BI_j (Eq 33).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import scipy.stats  # noqa: E402

from trackuq.dynamics.indicators import N_INDICATORS  # noqa: E402
from trackuq.report.figures import grid_layout, save_figure  # noqa: E402
from trackuq.stats.kde import binned_kde_1d, pdf_1d, silverman_bandwidth_1d  # noqa: E402

EXP_COLOUR, SIM_COLOUR, MOD_COLOUR = "#000000", "#d7301f", "#2b5cab"
#: Kernel estimates of the joint PDF use at most this many realizations (cost ~ n x grid).
MAX_KDE_POINTS = 5000


def plot_err_map(err_tables: dict, path) -> None:
    """Figure 4: the selection criterion over (N_g, p) for each class. ``err_tables`` maps a
    class name to a table with columns ``ng``, ``p``, ``err`` and, from a held-out selection,
    ``cv_loglik`` and ``selected`` (as in ``OutputNoiseModel.err_table``). Pairs not tried
    (not admissible) are blank; the selected pair is framed."""
    if not err_tables:
        raise ValueError("plot_err_map: no err table")
    n = len(err_tables)
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n + 0.8, 3.4), squeeze=False)
    for ax, (name, t) in zip(axes[0], err_tables.items()):
        ng, p = np.asarray(t["ng"]), np.asarray(t["p"])
        cv = np.asarray(t["cv_loglik"], dtype=float) if "cv_loglik" in t else None
        if cv is not None and np.all(np.isfinite(cv)):
            value, label, cmap, fmt = cv, "held-out log-likelihood per pair", "viridis", "{:.2f}"
            k_best = int(np.argmax(cv))
        else:
            value, label, cmap, fmt = np.asarray(t["err"]), "err (Eq 32)", "viridis_r", "{:.1f}"
            k_best = int(np.nanargmin(value))
        sel = np.asarray(t["selected"]) if "selected" in t else None
        k = int(np.argmax(sel)) if sel is not None and sel.any() else k_best
        ngs, ps = np.arange(1, N_INDICATORS + 1), np.arange(1, int(p.max()) + 1)
        grid = np.full((len(ps), len(ngs)), np.nan)
        grid[p - 1, ng - 1] = value
        im = ax.imshow(grid, origin="lower", aspect="auto", cmap=cmap,
                       extent=(0.5, ngs[-1] + 0.5, 0.5, ps[-1] + 0.5))
        for a, b, e in zip(ng, p, value):
            light = im.norm(e) > 0.5 if cmap == "viridis" else im.norm(e) < 0.5
            ax.text(a, b, fmt.format(e), ha="center", va="center", fontsize=6,
                    color="k" if light else "w")
        ax.add_patch(plt.Rectangle((ng[k] - 0.5, p[k] - 0.5), 1, 1, fill=False, lw=2, ec="r"))
        ax.set_xticks(ngs)
        ax.set_yticks(ps)
        ax.set_xlabel("$N_g$")
        ax.set_ylabel("$p$")
        ax.set_title(f"{name}: selected ({ng[k]}, {p[k]})", fontsize=9)
        fig.colorbar(im, ax=ax, label=label)
    fig.suptitle("Selection of ($N_g$, $p$) over the admissible pairs", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


def plot_joint_pdf_c_mod(c_mod, c_exp, c_sim, path, indices=(0, 1), run_label: str = "") -> None:
    """Figure 5: joint PDF of C_i_mod and C_k_mod (default C1, C2) from realizations ``c_mod``
    (n, >= 2 columns) for one run, with the points c_exp and c_sim of that run (9-vectors).

    The kernel estimate is made on (ln C_i, ln C_k) and mapped back with the Jacobian
    1/(c_i c_k), so no mass falls below zero."""
    c_mod = np.asarray(c_mod, dtype=float)
    i, k = indices
    if c_mod.ndim != 2 or c_mod.shape[1] <= max(i, k):
        raise ValueError(f"plot_joint_pdf_c_mod: c_mod must be (n, > {max(i, k)}), got "
                         f"{c_mod.shape}")
    if np.any(c_mod[:, [i, k]] <= 0):
        raise ValueError("plot_joint_pdf_c_mod: C_mod must be positive")
    c_exp, c_sim = np.asarray(c_exp, dtype=float), np.asarray(c_sim, dtype=float)
    logs = np.log(c_mod[:, [i, k]])
    step = max(1, len(logs) // MAX_KDE_POINTS)
    kde = scipy.stats.gaussian_kde(logs[::step].T)
    # frame: the central 99 % of the realizations and the two points (extremes would shrink
    # the PDF to a corner)
    pts = np.vstack([np.quantile(logs, [0.005, 0.995], axis=0),
                     np.log([[c_exp[i], c_exp[k]], [c_sim[i], c_sim[k]]])])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.15 * (hi - lo)
    gx = np.exp(np.linspace(lo[0] - pad[0], hi[0] + pad[0], 120))
    gy = np.exp(np.linspace(lo[1] - pad[1], hi[1] + pad[1], 120))
    X, Y = np.meshgrid(gx, gy)
    dens = kde(np.log([X.ravel(), Y.ravel()])).reshape(X.shape) / (X * Y)
    fig, ax = plt.subplots(figsize=(5.2, 4.4))
    cs = ax.contourf(X, Y, dens, levels=14, cmap="Blues")
    fig.colorbar(cs, ax=ax, label="joint PDF")
    ax.plot(c_exp[i], c_exp[k], "o", ms=8, mfc="w", mec=EXP_COLOUR, mew=2, label="$c^{exp}$")
    ax.plot(c_sim[i], c_sim[k], "s", ms=7, color=SIM_COLOUR, label="$c^{sim}$")
    ax.set_xlabel(f"$C_{{{i + 1}}}^{{mod}}$")
    ax.set_ylabel(f"$C_{{{k + 1}}}^{{mod}}$")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"Joint PDF of $C_{{{i + 1}}}^{{mod}}$, $C_{{{k + 1}}}^{{mod}}$"
                 + (f" ({run_label})" if run_label else ""), fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


def plot_eta_marginals(eta_exp, eta_model, path, title: str = "") -> None:
    """PDFs of eta_exp_j (kernel estimate of the nu data, black) and of eta_j of the fitted PCE
    (``eta_model`` (n, 9), blue), log scale, with the level 1/nu bounding BI_j (Eq 33)."""
    eta_exp, eta_model = np.asarray(eta_exp, dtype=float), np.asarray(eta_model, dtype=float)
    for a, name in ((eta_exp, "eta_exp"), (eta_model, "eta_model")):
        if a.ndim != 2 or a.shape[1] != N_INDICATORS:
            raise ValueError(f"plot_eta_marginals: {name} must be (n, {N_INDICATORS}), got "
                             f"{a.shape}")
    nu = len(eta_exp)
    fig, axes = plt.subplots(3, 3, figsize=(9, 7.5), sharex=True)
    for j, ax in enumerate(axes.ravel()):
        x = eta_exp[:, j]
        grid = np.linspace(min(x.min(), -4) - 1, max(x.max(), 4) + 1, 600)
        p_exp = pdf_1d(x, grid, "silverman")
        p_mod = binned_kde_1d(eta_model[:, j], grid, silverman_bandwidth_1d(eta_model[:, j]))
        ax.semilogy(grid, p_exp, color=EXP_COLOUR, lw=1.4, label=r"$\eta^{exp}$ (data)")
        ax.semilogy(grid, p_mod, color=MOD_COLOUR, lw=1.2, ls="--", label="PCE")
        ax.axhline(1.0 / nu, color="0.5", lw=0.8, ls=":", label=r"$1/\nu$")
        ax.set_ylim(1e-4, 1.5)
        ax.minorticks_off()  # a log axis's minor ticks cost more to lay out than the curves
        ax.set_title(rf"$\eta_{{{j + 1}}}$", fontsize=9)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title or r"Marginal PDFs of $\eta^{exp}$ and of the fitted PCE", fontsize=10)
    grid_layout(fig, left=0.65, right=0.2, bottom=0.45, top=0.7, wgap=0.65, hgap=0.5)
    save_figure(fig, path)
