"""matplotlib for figures written to files: the non-interactive backend, chosen in one place."""

from __future__ import annotations


def pyplot():
    """matplotlib.pyplot on the Agg backend, imported on first use (the runtime has no matplotlib)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt
