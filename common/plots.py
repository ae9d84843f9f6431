"""The one plotting helper: a headless matplotlib figure saved as PNG beside the JSON."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def figure(nrows: int = 1, ncols: int = 1, size: tuple[float, float] = (8, 4)) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, figsize=size, squeeze=False)
    return fig, axes


def save(fig: Any, path: str | Path) -> Path:
    import matplotlib.pyplot as plt

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p
