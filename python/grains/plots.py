"""Plots of a detection: force with the GP's prediction band, and the z-score stream."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["plot_detection", "save_figure"]


def plot_detection(
    t_s: ArrayLike,
    result: object,
    threshold: float,
    path: str | Path,
    *,
    title: str = "GRAINS detection",
    contact_index: int | None = None,
) -> Path:
    """Writes a PNG of |f| with the predicted mean ± threshold·std band (top) and z with the
    threshold (bottom); marks the stop sample and, if given, the contact sample.

    ``result`` is a :class:`grains.RunResult` (or anything with ``force_n``, ``mean``, ``std``,
    ``z`` and ``stop_index``). Needs matplotlib (``pip install grains[plot]``).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(t_s, dtype=float)
    force = np.asarray(result.force_n)  # type: ignore[attr-defined]
    mean = np.asarray(result.mean)  # type: ignore[attr-defined]
    std = np.asarray(result.std)  # type: ignore[attr-defined]
    z = np.asarray(result.z)  # type: ignore[attr-defined]
    stop = result.stop_index  # type: ignore[attr-defined]
    fig, (ax_f, ax_z) = plt.subplots(2, 1, figsize=(10, 6), sharex=True, constrained_layout=True)
    ax_f.plot(t, force, lw=0.7, color="tab:red", label="|f| measured")
    ax_f.plot(t, mean, lw=1.0, ls="--", color="tab:blue", label="GP mean")
    ax_f.fill_between(
        t,
        mean - threshold * std,
        mean + threshold * std,
        color="tab:blue",
        alpha=0.2,
        label=f"mean ± {threshold:g}·std",
    )
    ax_f.set_ylabel("force magnitude (N)")
    ax_z.plot(t, z, lw=0.7, color="k", label="z")
    ax_z.axhline(threshold, color="tab:orange", ls="--", label=f"threshold z̄ = {threshold:g}")
    ax_z.set_ylabel("z-score")
    ax_z.set_xlabel("time (s)")
    for ax in (ax_f, ax_z):
        if stop is not None:
            ax.axvline(t[stop], color="tab:green", lw=1.2, label="stop")
        if contact_index is not None:
            ax.axvline(t[contact_index], color="tab:purple", lw=1.2, ls=":", label="contact")
        ax.legend(loc="upper left", fontsize=8)
    ax_f.set_title(title)
    return save_figure(fig, path, dpi=120)


def save_figure(fig: Any, path: str | os.PathLike[str], *, dpi: int = 120) -> Path:
    """Writes ``fig`` as a PNG to ``path`` (making its folder), closes it; returns the path."""
    import matplotlib.pyplot as plt

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
