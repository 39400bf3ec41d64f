"""The paper's Fig. 9 for a robot: G, O and A against terrain complexity, samples and regressed trend."""

from __future__ import annotations

import numpy as np

from .._files import save_figure
from ..errors import require
from ..learn.regression import SPREAD_Z, MobilityModel, complexity, tipped_rows

LABELS = {"G": "Ground clearance G", "O": "Orientation O", "A": "Angle stability A"}


def plot_mobility(columns: dict, model: MobilityModel, path=None, *, targets=("G", "O", "A")):
    """Draw Fig. 9: one panel per target, the samples as points, the trend curve and its 10-90 % band.

    Parameters
    ----------
    columns : dict of dataset columns (``slope`` rad, ``roughness`` m, ``valid`` and the targets).
    model : MobilityModel whose ``trend`` and ``scales`` define the curve and the complexity axis.
    path : where to save the PNG (None: only return the figure).

    Returns
    -------
    matplotlib.figure.Figure
    """
    require("matplotlib", "viz")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    targets = [t for t in targets if t in model.trend]
    valid = np.asarray(columns["valid"], bool)
    tipped = np.zeros(len(valid), bool)
    tipped[valid] = tipped_rows(columns, np.flatnonzero(valid), model.window_half_size)
    upright = valid & ~tipped
    c = complexity(np.asarray(columns["slope"], float), np.asarray(columns["roughness"], float), model.scales)
    grid = np.linspace(0.0, max(2.0, float(np.nanmax(c[valid])) if valid.any() else 2.0), 200)
    fig, axes = plt.subplots(len(targets), 1, figsize=(6.4, 2.4 * len(targets)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], targets):
        y = np.asarray(columns[name], float)
        ax.scatter(c[upright], y[upright], s=3, alpha=0.35, color="0.35", linewidths=0, label="samples")
        finite = y[upright][np.isfinite(y[upright])]
        if len(finite):
            top = float(np.percentile(finite, 99.5)) * 1.1
            bottom = min(0.0, float(finite.min()))
            ax.set_ylim(bottom, top)
            if tipped.any():  # tipped over or slid off: drawn at the top edge, not fitted
                ax.scatter(c[tipped], np.full(int(tipped.sum()), top * 0.985), s=8, marker="x", color="tab:red",
                           linewidths=0.8, label=f"tipped / slid off ({int(tipped.sum())})")
        mean, sigma = model.trend_at(name, grid)
        ax.fill_between(grid, mean - SPREAD_Z * sigma, mean + SPREAD_Z * sigma, color="tab:blue", alpha=0.2,
                        label="10-90 % band")
        ax.plot(grid, mean, color="tab:blue", lw=2, label="regressed trend")
        m = model.metrics.get(name, {})
        ax.set_ylabel(LABELS.get(name, name))
        if m:
            ax.set_title(f"{LABELS.get(name, name)}: trend R² {m['trend_r2']:.2f}, model R² {m['r2']:.2f}",
                         fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper left", fontsize=7)
    slope_max, rough_max = np.degrees(model.scales[0]), model.scales[1]
    axes[-1, 0].set_xlabel(f"terrain complexity = slope/{slope_max:.0f}° + roughness/{rough_max:.2f} m")
    fig.suptitle(f"Mobility of {model.robot_name} ({model.method}, {int(valid.sum())} samples; y axes clipped at "
                 "the 99.5th percentile)", fontsize=9)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=120)
        plt.close(fig)
    return fig
