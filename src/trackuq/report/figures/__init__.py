"""The paper's figures, one function each, grouped by the stage that produces them.

Every function takes arrays and an output path, writes a PNG atomically (:func:`save_figure`),
and returns nothing.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from trackuq.io import atomic_path  # noqa: E402


def grid_layout(fig, *, left: float = 0.75, right: float = 0.25, bottom: float = 0.6,
                top: float = 0.7, wgap: float = 0.85, hgap: float = 0.75) -> None:
    """Margins and gaps between the panels of a grid figure, in inches (room for tick labels
    of up to about seven characters, an axis label and a one-line title; ``top`` holds the
    suptitle). A fixed layout instead of ``tight_layout``, which measures every tick label
    before the figure is drawn: about 40 % of a 3 x 3 figure's time (docs/validation.md)."""
    width, height = fig.get_size_inches()
    nrows, ncols = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    ax_w = (width - left - right - (ncols - 1) * wgap) / ncols
    ax_h = (height - bottom - top - (nrows - 1) * hgap) / nrows
    fig.subplots_adjust(left=left / width, right=1 - right / width, bottom=bottom / height,
                        top=1 - top / height, wspace=wgap / ax_w, hspace=hgap / ax_h)


def save_figure(fig, path, dpi: int = 120) -> None:
    """Write ``fig`` as a PNG at ``path`` atomically (no half file on failure) and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    plt.close(fig)
