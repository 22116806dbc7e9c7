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
    bands: dict[str, Sequence[float]] | None = None,
) -> Path:
    """One line per series (optionally with a +- band of the same name), saved as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    for name, values in series.items():
        line = ax.plot(x[: len(values)], values, label=name)[0]
        if bands and name in bands:
            mean, spread = np.asarray(values), np.asarray(bands[name])
            ax.fill_between(x[: len(values)], mean - spread, mean + spread, color=line.get_color(), alpha=0.2)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)
