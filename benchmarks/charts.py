"""The benchmarks' one way of writing a chart (PNG, 120 dpi, tight layout, the figure closed)."""

from __future__ import annotations

from pathlib import Path


def save_chart(fig, path) -> Path:
    """Write ``fig`` to ``path`` and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
