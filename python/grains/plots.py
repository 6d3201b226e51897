"""Every figure of GRAINS: a detection (force, prediction band, z-score), a test-bed run like
the paper's Fig. 6 (with the top view of the bed, its objects and the path), and a study's
box plot and threshold sweep. Needs matplotlib (``pip install 'grains[plot]'``); the figures
are written as PNG files with the Agg backend.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from grains._errors import InvalidInputError
from grains.calibration import Calibration
from grains.probelog import ProbeLog
from grains.replay import ReplayResult, replay

__all__ = [
    "plot_detection",
    "plot_log",
    "plot_run",
    "plot_threshold_sweep",
    "plot_top_view",
    "plot_zeta_boxplot",
    "save_figure",
]


def _pyplot(backend_agg: bool = True) -> Any:
    """matplotlib.pyplot (on the Agg backend unless drawing into a caller's axes), or a clear
    error naming the extra to install."""
    try:
        import matplotlib

        if backend_agg:
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        raise InvalidInputError("plotting needs matplotlib: pip install 'grains[plot]'") from e
    return plt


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

    ``result`` is a :class:`grains.RunResult` (or anything with ``force_magnitude_n``, ``mean``, ``std``,
    ``z`` and ``stop_index``). Needs matplotlib (``pip install grains[plot]``).
    """
    plt = _pyplot()
    t = np.asarray(t_s, dtype=float)
    force = np.asarray(result.force_magnitude_n)  # type: ignore[attr-defined]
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


#: z of the two-sided 99 % band drawn around the GP mean.
Z99 = 2.576


def plot_run(
    log: Any,
    result: ReplayResult,
    path: str | os.PathLike[str],
    *,
    window: int | None = None,
    horizon: int | None = None,
    stride: int | None = None,
    force_threshold_n: float | None = 15.0,
    title: str | None = None,
) -> Path:
    """A figure like the paper's Fig. 6 for one test-bed run: (a) |f| with the fixed force
    threshold, (b) the last training window and the GP mean with its 99 % band against the
    measured force, (c) the z-score against z̄, (d) the top view with the stop point."""
    plt = _pyplot()
    t = result.t_s
    fig = plt.figure(figsize=(12, 9), constrained_layout=True)
    gs = fig.add_gridspec(3, 2, width_ratios=[1.6, 1])
    ax_a = fig.add_subplot(gs[0, 0])
    ax_b = fig.add_subplot(gs[1, 0], sharex=ax_a)
    ax_c = fig.add_subplot(gs[2, 0], sharex=ax_a)
    ax_d = fig.add_subplot(gs[:, 1])
    ax_a.plot(t, result.force_magnitude_n, lw=0.6, color="tab:red", label="|f| measured")
    if force_threshold_n is not None:
        ax_a.axhline(force_threshold_n, color="k", ls="--", lw=1, label=f"fixed threshold {force_threshold_n:g} N")
    ax_a.set_ylabel("force (N)")
    ax_a.set_title("(a) force on the probe")
    stop = result.stop_index
    ax_b.plot(t, result.force_magnitude_n, lw=0.6, color="tab:red", label="measured")
    ax_b.plot(t, result.mean, lw=1.0, ls="--", color="tab:blue", label="GP mean")
    ax_b.fill_between(
        t,
        result.mean - Z99 * result.std,
        result.mean + Z99 * result.std,
        color="tab:blue",
        alpha=0.2,
        label="99 % band",
    )
    if window and stop is not None and stop >= window:
        # The window the model in use at the stop was fitted on (refits every `stride`
        # samples after the first window), and the horizon it predicted.
        step = stride or horizon or window
        n_fit = window + ((stop - window) // step) * step
        lo, hi = n_fit - window, min(len(t) - 1, n_fit)
        ax_b.axvspan(t[lo], t[hi], color="tab:green", alpha=0.12, label=f"window M = {window} of the model in use")
    ax_b.set_ylabel("force (N)")
    ax_b.set_title("(b) sliding window, prediction and 99 % band")
    ax_c.plot(t, result.z, lw=0.6, color="k", label="z")
    ax_c.axhline(result.threshold, color="tab:orange", ls="--", label=f"z̄ = {result.threshold:.2f}")
    ax_c.set_ylabel("z-score")
    ax_c.set_xlabel("time (s)")
    ax_c.set_title("(c) z-score")
    for ax in (ax_a, ax_b, ax_c):
        if stop is not None:
            ax.axvline(t[stop], color="tab:green", lw=1.2, label="stop")
        if getattr(log, "contact_index", None) is not None:
            ax.axvline(t[log.contact_index], color="tab:purple", lw=1.2, ls=":", label="contact")
        ax.legend(loc="upper left", fontsize=7)
    plot_top_view(log, ax=ax_d, title="(d) top view")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path, dpi=110)


def plot_log(
    log_path: str | os.PathLike[str], out: str | os.PathLike[str] | None = None, *, calibration: Any = None
) -> Path:
    """Plots a saved ProbeLog: replays its force through the detector of ``calibration`` (a
    path or :class:`grains.Calibration`; default: the log's material's shipped one) for the
    prediction band, and draws :func:`plot_run`."""
    log = ProbeLog.load(log_path)
    if calibration is None:
        cal = Calibration.for_material(log.meta["material"]["name"])
    elif isinstance(calibration, Calibration):
        cal = calibration
    else:
        cal = Calibration.load(calibration)
    result = replay(log.t_s, log.force_xy_n, cal.detector())
    target = Path(out) if out else Path(log_path).with_suffix(".png")
    sr = log.sensing_range_m
    title = (
        f"{log.meta['material']['name']}: "
        + (f"stop with ζ = {100 * sr:.1f} cm" if sr is not None else "no stop")
        + (", collided" if log.collided else "")
        + (
            ", then on to contact"
            if log.stop_index is not None and log.contact_index is not None and not log.collided
            else ""
        )
    )
    return plot_run(log, result, target, window=cal.window, horizon=cal.horizon, title=title)


def plot_top_view(
    log: ProbeLog | None = None,
    *,
    bed: Any = None,
    path: str | os.PathLike[str] | None = None,
    ax: Any = None,
    title: str | None = None,
) -> Any:
    """Draws the bed (box), the buried objects, the planned and travelled path, the stop point
    and the contact point, seen from above. Writes a PNG to ``path`` if given. Returns the
    matplotlib Axes. Needs matplotlib (``pip install grains[plot]``).
    """
    plt = _pyplot(backend_agg=ax is None and path is not None)
    from matplotlib import patches

    if bed is not None:
        size = bed.size_m
        objects = [o._spec() for o in bed.objects]
        material = bed.material.name
    elif log is not None:
        size = log.meta["size_m"]
        objects = list(log.meta["objects"])
        material = log.meta["material"]["name"]
    else:
        raise InvalidInputError("give a ProbeLog or a bed")
    fig = None
    if ax is None:
        w = 8.0
        fig, ax = plt.subplots(figsize=(w, max(2.5, w * size[1] / size[0] + 0.8)))
    ax.add_patch(patches.Rectangle((0, 0), size[0], size[1], fill=True, fc="#e8d9b0", ec="k", lw=1.5))
    for o in objects:  # the objects' specs, as a ProbeLog's meta holds them
        if o["kind"] in ("cylinder", "sphere"):
            ax.add_patch(patches.Circle(tuple(o["center_xy_m"]), o["radius_m"], fc="#8b5a2b", ec="k", alpha=0.8))
        elif o["kind"] == "box":
            hx, hy = o["size_m"][0] / 2, o["size_m"][1] / 2
            c, s = np.cos(o["yaw_rad"]), np.sin(o["yaw_rad"])
            corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ np.array([[c, s], [-s, c]])
            ax.add_patch(patches.Polygon(corners + np.array(o["center_xy_m"]), fc="#8b5a2b", ec="k", alpha=0.8))
    if log is not None:
        planned = log.meta.get("planned_path_xy_m")
        if planned:
            p = np.asarray(planned)
            ax.plot(p[:, 0], p[:, 1], color="0.6", lw=0.6, ls="--", label="planned path")
        ax.plot(log.xy_m[:, 0], log.xy_m[:, 1], color="tab:blue", lw=0.9, label="probe path")
        ax.plot(*log.xy_m[0], "o", color="tab:blue", ms=5, label="start")
        r = log.probe_radius_m
        if log.stop_index is not None:
            xy = log.xy_m[log.stop_index]
            ax.add_patch(patches.Circle(xy, r, fc="tab:red", ec="k", zorder=5))
            lab = "stop (alarm)"
            if log.sensing_range_m is not None:
                lab += f", ζ = {100 * log.sensing_range_m:.1f} cm"
            ax.plot([], [], "o", color="tab:red", label=lab)
        if log.contact_index is not None:
            xy = log.xy_m[log.contact_index]
            lab = "contact (collision)" if log.collided else "contact, after the stop"
            ax.plot(*xy, "X", color="k", ms=9, zorder=6, label=lab)
    ax.set_xlim(-0.01, size[0] + 0.01)
    ax.set_ylim(-0.01, size[1] + 0.01)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"GRAINS test bed, {material}: top view")
    ax.legend(loc="upper left", fontsize=7, framealpha=0.9)
    if path is not None:
        (fig or ax.figure).savefig(path, dpi=130, bbox_inches="tight")
    return ax


def plot_threshold_sweep(sweep: dict[str, list[dict[str, Any]]], path: str | os.PathLike[str]) -> Path:
    """ζ (median and quartiles), collisions and false alarms against the threshold factor
    (threshold / calibrated z̄), one column per group."""
    plt = _pyplot()
    keys = list(sweep)
    fig, axes = plt.subplots(
        2,
        max(1, len(keys)),
        figsize=(3.2 * max(1, len(keys)), 5.5),
        squeeze=False,
        sharex=True,
        constrained_layout=True,
    )
    for j, k in enumerate(keys):
        rows = sweep[k]
        f = np.array([r["factor"] for r in rows])
        med = np.array([np.nan if r["zeta_median_m"] is None else 100 * r["zeta_median_m"] for r in rows])
        lo = np.array([np.nan if r["zeta_q25_m"] is None else 100 * r["zeta_q25_m"] for r in rows])
        hi = np.array([np.nan if r["zeta_q75_m"] is None else 100 * r["zeta_q75_m"] for r in rows])
        ax = axes[0, j]
        ax.fill_between(f, lo, hi, color="tab:blue", alpha=0.2, label="quartiles")
        ax.plot(f, med, "o-", color="tab:blue", ms=3, label="median ζ")
        ax.axvline(1.0, color="tab:orange", ls="--", lw=1, label="calibrated z̄")
        ax.set_title(k.replace("@", " "))
        ax.set_ylim(bottom=0)
        if j == 0:
            ax.set_ylabel("ζ (cm)")
            ax.legend(fontsize=7)
        ax = axes[1, j]
        n = max(1, rows[0]["trials"])
        ne = rows[0]["empty_runs"]
        ax.plot(f, [r["collisions"] / n for r in rows], "s-", color="tab:red", ms=3, label="collisions / trials")
        if ne:
            ax.plot(f, [r["false_alarms"] / ne for r in rows], "^-", color="k", ms=3, label="false alarms / empty runs")
        ax.axvline(1.0, color="tab:orange", ls="--", lw=1)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("threshold / z̄")
        ax.legend(fontsize=6)
        if j == 0:
            ax.set_ylabel("fraction")
    fig.suptitle("The same runs at other thresholds")
    return save_figure(fig, path, dpi=110)


def plot_zeta_boxplot(
    groups: dict[str, dict[str, Any]], path: str | os.PathLike[str], *, reference_cm: dict[str, float] | None = None
) -> Path:
    """Box plot of ζ per material (and non-optimal MV), like the paper's Fig. 7(a); collisions
    and false alarms are counted under each box; ``reference_cm`` (e.g. the paper's medians,
    ``grains.experiments.paper.MEDIAN_ZETA_CM``) is drawn beside them."""
    plt = _pyplot()
    keys = [k for k, g in groups.items() if g["detector"] == "grains" and g["trials"]]
    fig, ax = plt.subplots(figsize=(1.8 * max(3, len(keys)) + 1, 4.5), constrained_layout=True)
    data = [np.asarray(groups[k]["zeta_m"]) * 100 for k in keys]
    ax.boxplot([d if len(d) else [np.nan] for d in data], tick_labels=[k.replace("@", " ") for k in keys])
    for i, k in enumerate(keys, 1):
        g = groups[k]
        ax.scatter(np.full(len(data[i - 1]), i), data[i - 1], s=10, color="tab:blue", alpha=0.6, zorder=3)
        ax.annotate(
            f"{g['collisions']}/{g['trials']} collided\n"
            + (f"{g['false_alarms']}/{g['empty_runs']} false alarms" if g["empty_runs"] else "no empty runs"),
            (i, 0),
            xytext=(0, -38),
            textcoords="offset points",
            ha="center",
            fontsize=7,
            annotation_clip=False,
        )
    ref = reference_cm or {}
    paper = [(i, ref[k]) for i, k in enumerate(keys, 1) if k in ref]
    if paper:
        ax.scatter(*zip(*paper, strict=True), marker="D", s=40, color="tab:red", zorder=4, label="paper's median")
        ax.legend(fontsize=8, loc="upper right")
    ax.set_ylabel("sensing range ζ (cm)")
    ax.set_title("GRAINS on the test bed: proximity sensing range per material")
    ax.set_ylim(bottom=0)
    return save_figure(fig, path, dpi=120)
