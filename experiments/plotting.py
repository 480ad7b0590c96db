"""Figure output shared by the experiment scripts."""
from __future__ import annotations

import matplotlib.pyplot as plt


def save_figure(fig, path, dpi: int = 120) -> None:
    """Lay out, write and close ``fig`` (PNG at ``dpi``)."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
