"""Replaying recorded force logs through a detector (the figures of a run are in :mod:`grains.plots`).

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
from grains.probelog import ProbeLog

__all__ = ["read_force_log", "write_force_csv", "replay", "ReplayResult"]

CSV_COLUMNS = ("t_s", "fx_n", "fy_n")


def write_force_csv(path: str | os.PathLike[str], t_s: Any, force_xy_n: Any, *, material: str | None = None) -> Path:
    """Writes a force log — times ``t_s`` (N,) and the horizontal force ``force_xy_n`` (N, 2) —
    in the CSV format above."""
    p = Path(path)
    t = np.asarray(t_s, dtype=np.float64)
    f = np.asarray(force_xy_n, dtype=np.float64)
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
    """Reads a recorded log: returns ``(t_s (N,), force_xy_n (N, 2), material or None)``.

    ``.npz`` files are read as :class:`grains.testbed.ProbeLog`; anything else as CSV. Bad
    files raise :class:`grains.InvalidInputError` naming the file and the line.
    """
    p = Path(path)
    if not p.exists():
        raise InvalidInputError(f"{p}: no such file")
    if p.suffix == ".npz":
        log = ProbeLog.load(p)
        material = (log.meta.get("material") or {}).get("name")
        return np.asarray(log.t_s, dtype=np.float64), np.asarray(log.force_xy_n, dtype=np.float64), material
    return _read_csv(p)


@dataclass
class ReplayResult:
    """The detector's decisions over a recorded log, one entry per sample."""

    t_s: np.ndarray
    force_magnitude_n: np.ndarray  # |f| per sample, N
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
        """Writes t_s, force_magnitude_n (|f|), mean_n, std_n, z, state per sample."""
        p = Path(path)
        with p.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s", "force_magnitude_n", "mean_n", "std_n", "z", "state"])
            for k in range(len(self.t_s)):
                w.writerow(
                    [self.t_s[k], self.force_magnitude_n[k], self.mean[k], self.std[k], self.z[k], self.state[k]]
                )
        return p


def replay(t_s: Any, force_xy_n: Any, detector: Any) -> ReplayResult:
    """Pushes every sample of a recorded stream into ``detector`` (a fresh
    :class:`grains.ProximityDetector`, or anything with the same ``push``), sample by sample as
    a live run does, and collects its decisions. The decisions equal the live run's, bit for
    bit, for the same detector settings."""
    t = np.asarray(t_s, dtype=np.float64)
    f = np.asarray(force_xy_n, dtype=np.float64)
    if f.ndim != 2 or f.shape[1] != 2 or len(f) != len(t):
        raise InvalidInputError(f"force_xy_n must be (N, 2) with N = len(t_s) = {len(t)}, got shape {f.shape}")
    n = len(t)
    mag, z, mean, std = np.empty(n), np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    states: list[str] = []
    stop = reason = None
    for k in range(n):
        d = detector.push(float(t[k]), float(f[k, 0]), float(f[k, 1]))
        mag[k], z[k], mean[k], std[k] = d.force_magnitude_n, d.z, d.mean, d.std
        states.append(d.state)
        if stop is None and d.state == "proximity":
            stop, reason = k, getattr(d, "alarm_reason", None)
    return ReplayResult(
        t_s=t,
        force_magnitude_n=mag,
        z=z,
        mean=mean,
        std=std,
        state=states,
        stop_index=stop,
        stop_reason=reason,
        threshold=float(getattr(detector, "threshold", math.nan)),
    )
