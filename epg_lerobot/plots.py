"""Small matplotlib helpers: PNG curves people would rather look at than read."""

from collections.abc import Sequence
from pathlib import Path


def save_curve(
    path: str | Path,
    x: Sequence[float],
    series: dict[str, Sequence[float]],
    xlabel: str,
    ylabel: str,
    title: str,
) -> Path:
    """One line per series, saved as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    for name, values in series.items():
        ax.plot(x[: len(values)], values, label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def save_grid_maps(path: str | Path, maps: Sequence[tuple[str, dict] | None], columns: int | None = None) -> Path:
    """Side-by-side heat maps of success per grid cell, one per (title, epg-eval grid report), `columns` to a
    row (default: all in one); a None leaves its place empty (one row per recipe, a seed missing); cells
    outside the workspace are blank, each cell is annotated with its rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    columns = columns or len(maps)
    rows = -(-len(maps) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.6 * columns + 1.2, 3.8 * rows), dpi=100, squeeze=False, constrained_layout=True)
    for ax in axes.flat[len(maps) :]:
        ax.set_visible(False)
    for ax, entry in zip(axes.flat, maps, strict=False):
        if entry is None:
            ax.set_visible(False)
            continue
        title, report = entry
        grid = report["grid"]
        n, xs, ys = grid["n"], grid["x_centres"], grid["y_centres"]
        rates = np.full((n, n), np.nan)
        for cell in grid["cells"]:
            if cell["result"] is not None:
                rates[cell["row"], cell["col"]] = cell["result"]["success_rate"]
        image = ax.imshow(rates, origin="lower", vmin=0, vmax=1, cmap="RdYlGn", extent=grid["extent"], aspect="auto")
        for cell in grid["cells"]:
            x, y = xs[cell["col"]], ys[cell["row"]]
            text = f"{cell['result']['success_rate']:.0%}" if cell["result"] is not None else "out"
            ax.text(x, y, text, ha="center", va="center", fontsize=8)
        inside = rates[~np.isnan(rates)]
        ax.set_title(f"{title}\nmean {inside.mean():.0%}, min {inside.min():.0%}" if inside.size else title, fontsize=9)
        ax.set_xlabel("door offset x (m)")
    for row in axes:
        row[0].set_ylabel("door offset y (m)")
    fig.colorbar(image, ax=axes.ravel().tolist(), label="success rate")
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def save_rate_dots(
    path: str | Path,
    labels: Sequence[str],
    series: dict[str, Sequence[tuple[float, tuple[float, float]]]],
    title: str,
    faded: Sequence[bool] = (),
) -> Path:
    """One row per label (top to bottom), one marker per series at its (rate, (low, high)) with the interval as a
    line (an eval report's success_rate and ci95); labels flagged in `faded` are drawn grey (e.g. not eligible).
    50 rows stay readable."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    height = 0.22 * len(labels) + 1.6
    fig, ax = plt.subplots(figsize=(7, height), dpi=100)
    rows = np.arange(len(labels))[::-1]
    nudge = np.linspace(0.2, -0.2, len(series)) if len(series) > 1 else [0.0]
    for (name, points), marker, dy in zip(series.items(), "o^s", nudge, strict=False):
        rates = np.array([rate for rate, _ in points])
        low, high = np.array([interval for _, interval in points]).reshape(-1, 2).T
        errors = np.clip([rates - low, high - rates], 0, None)  # the interval's float rounding at 0 and 1
        ax.errorbar(rates, rows + dy, xerr=errors, fmt=marker, markersize=4, elinewidth=1, label=name)
    ax.set_yticks(rows, labels, fontsize=8)
    for tick, grey in zip(ax.get_yticklabels(), faded, strict=False):
        tick.set_color("0.6" if grey else "black")
    ax.set_ylim(-0.6, len(labels) - 0.4)
    ax.set_xlim(-0.02, 1.02)
    ax.axvline(0.9, color="0.4", linestyle=":", linewidth=1)
    ax.grid(axis="y", alpha=0.2)
    ax.set_xlabel("success rate (95% interval)")
    ax.set_title(title, fontsize=9)
    fig.legend(fontsize=8, loc="lower center", ncol=len(series))
    fig.tight_layout(rect=(0, 0.35 / height, 1, 1))  # the legend's strip below the axis
    fig.savefig(path)
    plt.close(fig)
    return Path(path)
