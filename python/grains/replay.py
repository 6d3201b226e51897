"""Replaying recorded force logs through a detector (the figures of a run are in :mod:`grains.plots`).

A recorded log is either a CSV file or a saved :class:`grains.testbed.ProbeLog` (``.npz``).

CSV format: a header row, then one row per F/T sample, comma-separated, with the columns

* ``t_s`` — sample time, s (increasing; 62.5 Hz in the paper's setup),
* ``fx_n``, ``fy_n`` — horizontal force on the probe, N.

Other columns are ignored. Lines starting with ``#`` are comments; a comment line
``# material: NAME`` before the header names the granular material (then ``grains replay``
picks that material's shipped calibration; a name, never a path). Lines are at most
:data:`MAX_LINE_CHARS` characters.

Files are untrusted and may be large: they are read in chunks of :data:`CHUNK_ROWS` rows
(:func:`iter_force_log`), so :func:`replay_stream` runs in memory bounded by the chunk whatever
the file's length, and the recording's sample rate (the median interval of its timestamps) is
checked against the calibration's (:func:`check_sample_rate`, :func:`match_sample_rate`).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grains._errors import InvalidInputError
from grains.probelog import ProbeLog

__all__ = [
    "read_force_log",
    "iter_force_log",
    "write_force_csv",
    "replay",
    "replay_stream",
    "ReplayResult",
    "ReplaySummary",
    "estimate_sample_rate",
    "check_sample_rate",
    "match_sample_rate",
]

CSV_COLUMNS = ("t_s", "fx_n", "fy_n")
#: The longest CSV line read, characters (a row of three numbers needs under 100).
MAX_LINE_CHARS = 4096
#: Rows per chunk of :func:`iter_force_log`.
CHUNK_ROWS = 65_536
#: How far a recording's sample rate may be from the calibration's, relative: 2 % moves the
#: force period by 2 %, within the ±10 % the detector's kernel may tune it, and is far outside
#: the jitter of a real F/T stream's clock (well under 0.1 %).
RATE_RTOL = 0.02

Chunk = tuple[np.ndarray, np.ndarray]  # (t_s (n,), force_xy_n (n, 2))


def write_force_csv(path: str | os.PathLike[str], t_s: Any, force_xy_n: Any, *, material: str | None = None) -> Path:
    """Writes a force log — times ``t_s`` (N,) and the horizontal force ``force_xy_n`` (N, 2) —
    in the CSV format above."""
    p = Path(path)
    t = np.asarray(t_s, dtype=np.float64)
    f = np.asarray(force_xy_n, dtype=np.float64)
    if material is not None and (not isinstance(material, str) or "\n" in material or "\r" in material):
        raise InvalidInputError(f"material must be a one-line name, got {material!r}")
    with p.open("w", newline="", encoding="utf-8") as fh:
        if material:
            fh.write(f"# material: {material}\n")
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for k in range(len(t)):
            w.writerow([repr(float(t[k])), repr(float(f[k, 0])), repr(float(f[k, 1]))])
    return p


class _Lines:
    """The data lines of a CSV file, each at most MAX_LINE_CHARS, comments and blank lines
    skipped; ``lineno`` is the 1-based number of the last line returned."""

    def __init__(self, fh: Any, p: Path) -> None:
        self.fh, self.p, self.lineno = fh, p, 0
        self.material: str | None = None
        self.in_record = 0  # data lines handed to csv for the record being read

    def raw(self) -> str:
        try:
            line = self.fh.readline(MAX_LINE_CHARS + 2)
        except UnicodeDecodeError:
            raise InvalidInputError(f"{self.p}: line {self.lineno + 1} is not UTF-8 text") from None
        if line:
            self.lineno += 1
            if len(line.rstrip("\r\n")) > MAX_LINE_CHARS:
                raise InvalidInputError(f"{self.p}: line {self.lineno} is longer than {MAX_LINE_CHARS} characters")
        return line

    def __iter__(self) -> Iterator[str]:
        return self

    def __next__(self) -> str:
        while True:
            line = self.raw()
            if not line:
                raise StopIteration
            body = line.strip()
            if not body:
                continue
            if body.startswith("#"):
                text = body[1:].strip()
                if text.lower().startswith("material:"):
                    self.material = text.split(":", 1)[1].strip() or None
                continue
            self.in_record += 1
            if self.in_record > 1:  # csv asks for more: a quoted field goes on past the line
                raise InvalidInputError(f"{self.p}: line {self.lineno}: a quoted field spans lines")
            return line


def _csv_chunks(p: Path, chunk_rows: int) -> tuple[str | None, Iterator[Chunk]]:
    try:
        fh = p.open(newline="", encoding="utf-8")
    except OSError as exc:
        raise InvalidInputError(f"{p}: cannot read ({exc.strerror or exc})") from None
    lines = _Lines(fh, p)
    # csv's own field limit (csv.field_size_limit) is process-wide state, so it is deliberately
    # left alone: every line is bounded (MAX_LINE_CHARS) before csv sees it, and a record may
    # not span lines (refused as csv asks for the second one), so no field can grow past one
    # line whatever the limit; csv.Error (a NUL byte, a bad quote) is a typed error.
    reader = csv.reader(lines)

    def row() -> list[str] | None:
        lines.in_record = 0
        try:
            r = next(reader)
        except StopIteration:
            return None
        except csv.Error as exc:
            raise InvalidInputError(f"{p}: line {lines.lineno} is not CSV ({exc})") from None
        if _multiline(r):
            raise InvalidInputError(f"{p}: line {lines.lineno}: a quoted field spans lines")
        return r

    try:
        first = row()
    except BaseException:
        fh.close()
        raise
    if first is None:
        fh.close()
        raise InvalidInputError(f"{p}: empty CSV (expected a header {', '.join(CSV_COLUMNS)})")
    header = [h.strip() for h in first]
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        fh.close()
        raise InvalidInputError(f"{p}: missing column(s) {', '.join(missing)}; the header is {header[:10]}")
    idx = [header.index(c) for c in CSV_COLUMNS]
    material = lines.material

    def chunks() -> Iterator[Chunk]:
        with fh:
            buf = np.empty((chunk_rows, 3))
            n = total = 0
            while True:
                r = row()
                if r is None:
                    break
                try:
                    buf[n] = [float(r[i]) for i in idx]
                except (ValueError, IndexError):
                    raise InvalidInputError(
                        f"{p}: line {lines.lineno} is not {', '.join(CSV_COLUMNS)} numbers: {r[:10]}"
                    ) from None
                n += 1
                if n == chunk_rows:
                    yield buf[:, 0].copy(), buf[:, 1:].copy()
                    total, n = total + n, 0
            if n:
                yield buf[:n, 0].copy(), buf[:n, 1:].copy()
            elif total == 0:
                raise InvalidInputError(f"{p}: no samples after the header")

    return material, chunks()


def _multiline(r: list[str]) -> bool:
    return any("\n" in v or "\r" in v for v in r)


def iter_force_log(path: str | os.PathLike[str], *, chunk_rows: int = CHUNK_ROWS) -> tuple[str | None, Iterator[Chunk]]:
    """Opens a recorded log for streaming: returns ``(material or None, chunks)``, where
    ``chunks`` yields ``(t_s (n,), force_xy_n (n, 2))`` of at most ``chunk_rows`` samples.

    A CSV file is read as the chunks are taken (its header at once); a ``.npz``
    :class:`grains.testbed.ProbeLog` is loaded (bounded by its size checks) and sliced. Bad
    files raise :class:`grains.InvalidInputError` naming the file and the line. The material is
    the log's claim, untrusted: a name for :meth:`grains.Calibration.for_material`, which
    checks it, never a path.
    """
    try:
        p = Path(path)
    except TypeError:
        raise InvalidInputError(f"path must be a str or os.PathLike, got {type(path).__name__}") from None
    if not (isinstance(chunk_rows, int) and 1 <= chunk_rows <= 10_000_000):
        raise InvalidInputError(f"chunk_rows must be in [1, 10 000 000], got {chunk_rows!r}")
    if not p.exists():
        raise InvalidInputError(f"{p}: no such file")
    if p.is_dir():
        raise InvalidInputError(f"{p}: a folder, not a log file")
    if p.suffix == ".npz":
        log = ProbeLog.load(p)
        t, f = np.asarray(log.t_s, dtype=np.float64), np.asarray(log.force_xy_n, dtype=np.float64)
        if len(t) == 0:
            raise InvalidInputError(f"{p}: no samples")

        def sliced() -> Iterator[Chunk]:
            for k in range(0, len(t), chunk_rows):
                yield t[k : k + chunk_rows], f[k : k + chunk_rows]

        return log.material_name(), sliced()
    return _csv_chunks(p, chunk_rows)


def read_force_log(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray, str | None]:
    """Reads a whole recorded log: returns ``(t_s (N,), force_xy_n (N, 2), material or None)``
    (see :func:`iter_force_log`; for large files stream with it instead)."""
    material, chunks = iter_force_log(path)
    parts = list(chunks)
    t = np.concatenate([c[0] for c in parts])
    f = np.concatenate([c[1] for c in parts]).reshape(-1, 2)
    return t, f, material


# ---------------------------------------------------------------------------------------------
# The sample rate


def estimate_sample_rate(t_s: Any) -> float:
    """The sample rate of a recording, Hz: 1 / the median interval of its timestamps (robust to
    a few gaps or jittered samples). Raises :class:`InvalidInputError` for fewer than two
    samples or timestamps that do not increase."""
    t = np.asarray(t_s, dtype=np.float64)
    if t.ndim != 1 or len(t) < 2:
        raise InvalidInputError("the sample rate needs at least two timestamps")
    dt = np.diff(t)
    med = float(np.median(dt))
    if not (math.isfinite(med) and med > 0):
        raise InvalidInputError(f"the timestamps do not increase (median interval {med} s)")
    return 1.0 / med


def check_sample_rate(
    t_s: Any, sample_rate_hz: float, *, rtol: float = RATE_RTOL, where: str = "the recording"
) -> float:
    """Raises :class:`InvalidInputError` unless the rate of ``t_s`` (:func:`estimate_sample_rate`)
    is within ``rtol`` of ``sample_rate_hz``; returns the estimate."""
    fs = estimate_sample_rate(t_s)
    if abs(fs - sample_rate_hz) > rtol * sample_rate_hz:
        raise InvalidInputError(
            f"{where} is sampled at {fs:.4g} Hz (the median interval of its timestamps), the calibration "
            f"at {sample_rate_hz:g} Hz: replayed as it is, its force period would be {fs / sample_rate_hz:.3g} "
            f"times the calibrated one. Record at {sample_rate_hz:g} Hz, or resample (grains replay --resample)"
        )
    return fs


def match_sample_rate(
    chunks: Iterator[Chunk], sample_rate_hz: float, *, resample: bool = False, where: str = "the recording"
) -> Iterator[Chunk]:
    """The chunks of a recording at ``sample_rate_hz``.

    The rate is estimated on the first chunk and checked on every chunk of at least 16 samples
    (:func:`check_sample_rate`). A mismatch is an :class:`InvalidInputError` unless ``resample``:
    then a faster recording is low-passed (a causal 4th-order :class:`grains.ButterworthLowPass`
    per axis at 0.4 × ``sample_rate_hz``, below the new Nyquist frequency) and linearly
    interpolated at ``sample_rate_hz`` (no sample is made inside a gap of the recording, so the
    detector still sees it). A recording slower than ``sample_rate_hz`` is refused: resampling
    cannot restore what was never sampled.
    """
    fs_cal = float(sample_rate_hz)
    if not (math.isfinite(fs_cal) and fs_cal > 0):
        raise InvalidInputError(f"sample_rate_hz must be > 0, got {sample_rate_hz!r}")
    it = iter(chunks)
    try:
        first = next(it)
    except StopIteration:
        return
    fs = estimate_sample_rate(first[0])
    if abs(fs - fs_cal) <= RATE_RTOL * fs_cal:
        yield first
        for c in it:
            if len(c[0]) >= 16:
                check_sample_rate(c[0], fs_cal, where=where)
            yield c
        return
    if not resample:
        check_sample_rate(first[0], fs_cal, where=where)  # raises
    if fs < fs_cal:
        raise InvalidInputError(
            f"{where} is sampled at {fs:.4g} Hz, slower than the calibration's {fs_cal:g} Hz: resampling "
            "cannot make the samples that were never taken; record at the calibration's rate"
        )
    yield from _resample(first, it, fs, fs_cal, where)


def _resample(first: Chunk, rest: Iterator[Chunk], fs: float, fs_out: float, where: str) -> Iterator[Chunk]:
    from grains.preprocess import ButterworthLowPass

    lps = [
        ButterworthLowPass(order=4, cutoff_hz=0.4 * fs_out, sample_rate_hz=fs, steady_state_start=True) for _ in "xy"
    ]
    max_dt = 2.0 / fs  # a longer interval is a gap: no samples are made in it
    t0 = float(first[0][0])  # output sample k is at t0 + k / fs_out
    k_out = 0  # the next output sample
    prev: tuple[float, float, float] | None = None  # the last filtered source sample

    def chunks() -> Iterator[Chunk]:
        yield first
        for c in rest:
            if len(c[0]) >= 16:
                f = estimate_sample_rate(c[0])
                if abs(f - fs) > RATE_RTOL * fs:
                    raise InvalidInputError(f"{where}: the sample rate changes from {fs:.4g} to {f:.4g} Hz")
            yield c

    for t, f in chunks():
        fx, fy = lps[0].filter(f[:, 0]), lps[1].filter(f[:, 1])
        if prev is not None:
            t = np.concatenate([[prev[0]], t])
            fx, fy = np.concatenate([[prev[1]], fx]), np.concatenate([[prev[2]], fy])
        prev = (float(t[-1]), float(fx[-1]), float(fy[-1]))
        if len(t) < 2 or np.any(np.diff(t) <= 0):
            if len(t) >= 2:
                raise InvalidInputError(f"{where}: the timestamps do not increase")
            continue
        # output times t0 + k / fs_out in [t[0], t[-1]]
        k_end = math.floor((t[-1] - t0) * fs_out + 1e-9)
        ks = np.arange(k_out, k_end + 1)
        k_out = k_end + 1
        if len(ks) == 0:
            continue
        tt = t0 + ks / fs_out
        j = np.clip(np.searchsorted(t, tt, side="right") - 1, 0, len(t) - 2)
        ok = (t[j + 1] - t[j] <= max_dt) | (tt == t[j])
        tt, j = tt[ok], j[ok]
        if len(tt) == 0:
            continue
        w = (tt - t[j]) / (t[j + 1] - t[j])
        ox = fx[j] + w * (fx[j + 1] - fx[j])
        oy = fy[j] + w * (fy[j + 1] - fy[j])
        yield tt, np.column_stack([ox, oy])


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


@dataclass
class ReplaySummary:
    """What :func:`replay_stream` keeps of a replay: counts, the largest z and the alarm."""

    n_samples: int
    n_scored: int
    max_z: float
    stop_index: int | None
    stop_t_s: float | None
    stop_reason: str | None
    threshold: float

    def summary(self) -> str:
        head = f"{self.n_samples} samples, {self.n_scored} scored, max z {self.max_z:.2f}"
        if self.stop_index is None:
            return f"{head}; no alarm (z̄ = {self.threshold:.2f})"
        return (
            f"{head}; alarm ({self.stop_reason}) at sample {self.stop_index}, "
            f"t = {self.stop_t_s:.3f} s (z̄ = {self.threshold:.2f})"
        )


def replay_stream(
    chunks: Iterator[Chunk], detector: Any, *, out: str | os.PathLike[str] | None = None
) -> ReplaySummary:
    """Pushes every sample of a chunked recording (:func:`iter_force_log`) into ``detector``,
    as :func:`replay` does, keeping only a summary; with ``out``, writes each decision as a CSV
    row (the columns of :meth:`ReplayResult.to_csv`) as it goes. Memory stays bounded by one
    chunk whatever the recording's length."""
    fh = None
    w = None
    if out is not None:
        fh = Path(out).open("w", newline="", encoding="utf-8")
        w = csv.writer(fh)
        w.writerow(["t_s", "force_magnitude_n", "mean_n", "std_n", "z", "state"])
    n = scored = 0
    max_z = -math.inf
    stop = stop_t = reason = None
    try:
        for t, f in chunks:
            for k in range(len(t)):
                tk = float(t[k])
                d = detector.push(tk, float(f[k, 0]), float(f[k, 1]))
                z = d.z
                if z == z:  # not NaN
                    scored += 1
                    max_z = max(max_z, z)
                if stop is None and d.state == "proximity":
                    stop, stop_t, reason = n, tk, getattr(d, "alarm_reason", None)
                if w is not None:
                    w.writerow([tk, d.force_magnitude_n, d.mean, d.std, z, d.state])
                n += 1
    finally:
        if fh is not None:
            fh.close()
    return ReplaySummary(
        n_samples=n,
        n_scored=scored,
        max_z=max_z if scored else math.nan,
        stop_index=stop,
        stop_t_s=stop_t,
        stop_reason=reason,
        threshold=float(getattr(detector, "threshold", math.nan)),
    )
