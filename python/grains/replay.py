"""Replaying recorded force logs through a detector, and the figure of a detection run.

A recorded log is either a CSV file or a saved :class:`grains.testbed.ProbeLog` (``.npz``).

CSV format: a header row, then one row per F/T sample, comma-separated, with the columns

* ``t_s`` — sample time, s (increasing; 62.5 Hz in the paper's setup),
* ``fx_n``, ``fy_n`` — horizontal force on the probe, N.

Other columns are ignored. Lines starting with ``#`` are comments; a comment line
``# material: NAME`` names the granular material (then ``grains replay`` picks that
material's shipped calibration).
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grains._errors import InvalidInputError
from grains.plots import save_figure

__all__ = ["read_force_log", "write_force_csv", "replay", "ReplayResult", "plot_run", "plot_log"]

CSV_COLUMNS = ("t_s", "fx_n", "fy_n")


def write_force_csv(path: str | os.PathLike[str], t_s: Any, force_n: Any, *, material: str | None = None) -> Path:
    """Writes a force log in the CSV format above."""
    p = Path(path)
    t = np.asarray(t_s, dtype=np.float64)
    f = np.asarray(force_n, dtype=np.float64)
    with p.open("w", newline="", encoding="utf-8") as fh:
        if material:
            fh.write(f"# material: {material}\n")
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for k in range(len(t)):
            w.writerow([repr(float(t[k])), repr(float(f[k, 0])), repr(float(f[k, 1]))])
    return p


def _read_csv(p: Path) -> tuple[np.ndarray, np.ndarray, str | None]:
    material = None
    rows: list[list[str]] = []
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            lines = []
            for line in fh:
                if line.lstrip().startswith("#"):
                    body = line.lstrip()[1:].strip()
                    if body.lower().startswith("material:"):
                        material = body.split(":", 1)[1].strip() or None
                    continue
                lines.append(line)
            rows = list(csv.reader(lines))
    except UnicodeDecodeError:
        raise InvalidInputError(f"{p}: not a text CSV file") from None
    if not rows:
        raise InvalidInputError(f"{p}: empty CSV (expected a header {', '.join(CSV_COLUMNS)})")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise InvalidInputError(f"{p}: missing column(s) {', '.join(missing)}; the header is {header}")
    idx = [header.index(c) for c in CSV_COLUMNS]
    data = np.empty((len(rows) - 1, 3))
    for r, row in enumerate(rows[1:]):
        try:
            data[r] = [float(row[i]) for i in idx]
        except (ValueError, IndexError):
            raise InvalidInputError(f"{p}: line {r + 2} is not {', '.join(CSV_COLUMNS)} numbers: {row}") from None
    if len(data) == 0:
        raise InvalidInputError(f"{p}: no samples after the header")
    return data[:, 0], data[:, 1:], material


def read_force_log(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray, str | None]:
    """Reads a recorded log: returns ``(t_s (N,), force_n (N, 2), material or None)``.

    ``.npz`` files are read as :class:`grains.testbed.ProbeLog`; anything else as CSV. Bad
    files raise :class:`grains.InvalidInputError` naming the file and the line.
    """
    p = Path(path)
    if not p.exists():
        raise InvalidInputError(f"{p}: no such file")
    if p.suffix == ".npz":
        from grains.testbed._log import ProbeLog

        log = ProbeLog.load(p)
        material = (log.meta.get("material") or {}).get("name")
        return np.asarray(log.t_s, dtype=np.float64), np.asarray(log.force_n, dtype=np.float64), material
    return _read_csv(p)


@dataclass
class ReplayResult:
    """The detector's decisions over a recorded log, one entry per sample."""

    t_s: np.ndarray
    force_n: np.ndarray  # |f| per sample
    z: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    state: list[str]
    stop_index: int | None
    stop_reason: str | None
    threshold: float

    def summary(self) -> str:
        n = len(self.t_s)
        scored = np.isfinite(self.z)
        head = f"{n} samples, {int(scored.sum())} scored, max z {np.nanmax(self.z) if scored.any() else math.nan:.2f}"
        if self.stop_index is None:
            return f"{head}; no alarm (z̄ = {self.threshold:.2f})"
        return (
            f"{head}; alarm ({self.stop_reason}) at sample {self.stop_index}, "
            f"t = {self.t_s[self.stop_index]:.3f} s (z̄ = {self.threshold:.2f})"
        )

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Writes t_s, force_n (|f|), mean, std, z, state per sample."""
        p = Path(path)
        with p.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s", "force_n", "mean_n", "std_n", "z", "state"])
            for k in range(len(self.t_s)):
                w.writerow([self.t_s[k], self.force_n[k], self.mean[k], self.std[k], self.z[k], self.state[k]])
        return p


def replay(t_s: Any, force_n: Any, detector: Any) -> ReplayResult:
    """Pushes every sample of a recorded stream into ``detector`` (a fresh
    :class:`grains.ProximityDetector`, or anything with the same ``push``), sample by sample as
    a live run does, and collects its decisions. The decisions equal the live run's, bit for
    bit, for the same detector settings."""
    t = np.asarray(t_s, dtype=np.float64)
    f = np.asarray(force_n, dtype=np.float64)
    if f.ndim != 2 or f.shape[1] != 2 or len(f) != len(t):
        raise InvalidInputError(f"force_n must be (N, 2) with N = len(t_s) = {len(t)}, got shape {f.shape}")
    n = len(t)
    mag, z, mean, std = np.empty(n), np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    states: list[str] = []
    stop = reason = None
    for k in range(n):
        d = detector.push(float(t[k]), float(f[k, 0]), float(f[k, 1]))
        mag[k], z[k], mean[k], std[k] = d.force_n, d.z, d.mean, d.std
        states.append(d.state)
        if stop is None and d.state == "proximity":
            stop, reason = k, getattr(d, "alarm_reason", None)
    return ReplayResult(
        t_s=t,
        force_n=mag,
        z=z,
        mean=mean,
        std=std,
        state=states,
        stop_index=stop,
        stop_reason=reason,
        threshold=float(getattr(detector, "threshold", math.nan)),
    )


# -- figures ----------------------------------------------------------------------------------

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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from grains.testbed._plot import plot_top_view

    t = result.t_s
    fig = plt.figure(figsize=(12, 9), constrained_layout=True)
    gs = fig.add_gridspec(3, 2, width_ratios=[1.6, 1])
    ax_a = fig.add_subplot(gs[0, 0])
    ax_b = fig.add_subplot(gs[1, 0], sharex=ax_a)
    ax_c = fig.add_subplot(gs[2, 0], sharex=ax_a)
    ax_d = fig.add_subplot(gs[:, 1])
    ax_a.plot(t, result.force_n, lw=0.6, color="tab:red", label="|f| measured")
    if force_threshold_n is not None:
        ax_a.axhline(force_threshold_n, color="k", ls="--", lw=1, label=f"fixed threshold {force_threshold_n:g} N")
    ax_a.set_ylabel("force (N)")
    ax_a.set_title("(a) force on the probe")
    stop = result.stop_index
    ax_b.plot(t, result.force_n, lw=0.6, color="tab:red", label="measured")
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
    from grains.calibration import Calibration
    from grains.testbed._log import ProbeLog

    log = ProbeLog.load(log_path)
    if calibration is None:
        cal = Calibration.for_material(log.meta["material"]["name"])
    elif isinstance(calibration, Calibration):
        cal = calibration
    else:
        cal = Calibration.load(calibration)
    result = replay(log.t_s, log.force_n, cal.detector())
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
