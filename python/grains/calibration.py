"""Autonomous calibration (the paper's *Generalization to Various GMs*): D = {MV*, T*, z̄}.

For a granular material and a spiral (CR, AV), :func:`calibrate` probes an empty container once
per speed fraction MV_i (default 0.2, 0.3, ..., 0.7) for 20 cm of advance. For each MV_i it takes
the force period T_i of eq:T_equation (``SpiralTrajectory.period_samples``), cuts the force
magnitude stream into consecutive patterns of the same number of loops, fits a GP with the
ESS + White kernel (period initialised at T_i, tuned within ±10 %) on pattern k, z-scores
pattern k+1 with it, and takes the RMSE of all those z-scores. MV* is the speed with the
smallest RMSE and T* = T(MV*).

z̄ is chosen, by default, for a stated false-alarm rate (``threshold_rule``, default
``"gumbel_block_maxima"`` at 1 false alarm per hour of probing): the calibrated detector scores
the MV* spiral in 6 further empty packings, and an extreme-value fit of those scores gives the
level they cross at that rate, with 95 % confidence (:meth:`Calibration.with_threshold`,
:mod:`grains.threshold`). The paper's rule, ``threshold_rule="paper_max"``, takes the largest
z-score seen at MV* in the sweep; it states no rate, and a later run as long as the
calibration's exceeds it about every other time.

The pattern length is the one choice the paper leaves open. Here it is ``pattern_loops`` loops
of the spiral (default 2), the same number of loops for every MV_i, so each pattern holds the
same stretch of path and the same phases of the force pattern whatever the speed; 20 loops of
advance give 10 patterns and 9 scored ones per speed. The detector that uses the calibration
fits a window of one pattern (M = 2 loops) and predicts half a pattern ahead (M* = M/2, the
paper's ratio), so its z-scores are drawn from the same distribution the threshold was taken
from, over a horizon no longer than the calibrated one.

The fitting and scoring are exactly the detector's: a :class:`grains.ProximityDetector` with
window = horizon = stride = one pattern replays each stream, so fit k and score k+1 is its
refit schedule.

A :class:`Calibration` is saved as TOML with its context (material, trajectory, Vmax, fs,
window, horizon, the kernel's fitted hyperparameters, the sweep, the software version), a
schema version and a SHA-256 checksum; :meth:`Calibration.load` refuses a file that is
corrupt, of another schema, edited, or made for another trajectory, sample rate or material,
and any value outside its plausible range (:data:`PLAUSIBLE`). The checksum is an unkeyed hash:
it detects accidental damage (a truncated copy, a stray edit), not tampering — anyone who edits
a file can recompute it. Treat a calibration file like code: load only files you trust, from
folders you name, or sign them: ``save(path, key=KEY)`` adds an HMAC-SHA256 signature that
``load(path, key=KEY)`` requires and verifies. Calibrations of the four test-bed presets ship with the package
(:meth:`Calibration.for_material`); a material name is an identifier, never a path.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as _dt
import hashlib
import hmac
import io
import json
import math
import os
import re
import sys
import time
import warnings
import zipfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from grains import _grains
from grains._errors import NOT_A_NUMBER, CalibrationError, CalibrationWarning, GrainsError, InvalidInputError
from grains._version import TESTBED_MODEL, __version__
from grains.gp import GaussianProcess

__all__ = [
    "Calibration",
    "CalibrationReport",
    "SweepRow",
    "calibrate",
    "score_stream",
    "pattern_samples",
    "operating_point",
    "DEFAULT_SPEED_FRACTIONS",
    "DEFAULT_THRESHOLD_RULE",
    "DEFAULT_FALSE_ALARMS_PER_HOUR",
    "DEFAULT_NULL_PACKINGS",
    "THRESHOLD_RULES",
    "score_operating",
    "selection_test",
    "SCHEMA",
    "SCHEMA_VERSION",
    "MATERIAL_NAME",
    "PLAUSIBLE",
]

#: The paper's sweep MV_1..MV_6.
DEFAULT_SPEED_FRACTIONS = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7)
#: Written into every calibration file; :meth:`Calibration.load` refuses other schemas.
SCHEMA = "grains.Calibration"
#: Version 2 adds the ``[threshold]`` table (the rule z̄ was chosen by and the fit it rests on);
#: version 1 files load, their z̄ read as the paper's rule.
SCHEMA_VERSION = 2
_READS_SCHEMA_VERSIONS = (1, 2)
#: How z̄ is chosen (:func:`calibrate`'s ``threshold_rule``). The first four choose it for a stated
#: false-alarm rate λ* from the detector's own z-scores on empty packings
#: (:mod:`grains.threshold`); ``"paper_max"`` is the paper's rule, the largest z-score of the
#: calibration's pattern-to-pattern scores at MV*, which states no rate.
THRESHOLD_RULES = ("gumbel_block_maxima", "gev_block_maxima", "gpd_pot", "exponential_pot", "paper_max")
DEFAULT_THRESHOLD_RULE = "gumbel_block_maxima"
#: λ*, false alarms per hour of probing, that :func:`calibrate` chooses z̄ for by default.
DEFAULT_FALSE_ALARMS_PER_HOUR = 1.0
#: Empty packings whose z-scores a rate rule's fit rests on, by default (issue 14: K >= 5). Six,
#: not five: one 20 cm spiral at MV 0.7 holds 35.9 s of armed probing (2 507 samples less the
#: window and the lead-in), so five give 2.99 min, just short of the 3 min (1 h / 20) a rate of
#: one an hour may be extrapolated from; six give 3.6 min.
DEFAULT_NULL_PACKINGS = 6
_KERNEL_NAMES = ("variance", "length_scale", "periodicity", "noise_level")
_SHIPPED = Path(__file__).with_name("calibrations")
# Relative tolerance when comparing a file's trajectory and sample rate with the caller's.
_MATCH_RTOL = 1e-9
#: A material name: an identifier (letters, digits, ``_``; a letter first). Never a path: it is
#: only ever joined to a folder as ``NAME.toml``.
MATERIAL_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
_MATERIAL_NAME_MAX = 64

# The core's largest window M (grains_core::detector::MAX_WINDOW).
_MAX_WINDOW = 100_000

#: Plausible ranges of a loaded calibration's values; anything outside is a CalibrationError.
#:
#: * z̄ in [1, 50]: z̄ is the largest z-score of thousands of empty-container samples, so it is
#:   at least the bulk of a unit Gaussian (the shipped ones are 3.6 to 4.1; the max of 10⁴
#:   Gaussian samples is about 4). Below 1 a third of normal samples would alarm (P(|z| > 1) =
#:   0.32); above 50 a normal sample never gets there (P < 10⁻⁵⁰⁰), so such a threshold can
#:   only come from an edit or a broken fit, and it makes the detector blind.
#: * the window M at least two force periods, the paper's (``pattern_loops = 2``): a periodic
#:   kernel fitted on one period has seen each phase of the pattern once, and cannot tell the
#:   pattern's repeat from its noise (M is rounded to a sample, so half a sample short of it is
#:   allowed); at most the core's MAX_WINDOW; the horizon M* in [1, M].
#: * the period T equal to the trajectory's T (eq:T_equation for its CR, AV, Vmax, MV*, fs)
#:   within the trajectory tolerance.
#: * the speed fraction MV* in (0, 1]; the kernel values, the trajectory's lengths and speeds and
#:   the sample rate positive and finite.
PLAUSIBLE = {"threshold": (1.0, 50.0), "window_periods": 2.0, "max_window": _MAX_WINDOW}


# ---------------------------------------------------------------------------------------------
# Scoring one stream


@dataclass(frozen=True)
class SweepRow:
    """One speed of the sweep: a column of the paper's Table 1."""

    speed_fraction: float
    period_samples: float
    pattern_samples: int
    rmse: float
    max_z: float
    n_scored: int
    n_samples: int
    hyperparameters: dict[str, float]
    best: bool = False
    #: The spread of the RMSE over the scored patterns: the standard deviation of the
    #: patterns' own RMSEs (None with fewer than two patterns, or in files made before it was kept).
    rmse_sd: float | None = None
    #: The scored patterns (0 in files made before it was kept).
    n_patterns: int = 0

    @property
    def rmse_se(self) -> float:
        """The standard error of :attr:`rmse` over the patterns: ``rmse_sd / sqrt(n_patterns)``."""
        if self.rmse_sd is None or self.n_patterns < 2:
            return float("nan")
        return self.rmse_sd / math.sqrt(self.n_patterns)

    def as_dict(self) -> dict[str, Any]:
        return {
            "speed_fraction": self.speed_fraction,
            "period_samples": self.period_samples,
            "pattern_samples": self.pattern_samples,
            "rmse": self.rmse,
            "max_z": self.max_z,
            "n_scored": self.n_scored,
            "n_samples": self.n_samples,
            "best": self.best,
            "rmse_sd": self.rmse_sd,
            "n_patterns": self.n_patterns,
            **{f"kernel_{k}": v for k, v in self.hyperparameters.items()},
        }


def _lead_in(period: float) -> int:
    """The calibrated detector's lead-in for a period T (see :attr:`Calibration.lead_in`)."""
    return max(1, math.ceil(period / 10))


def pattern_samples(period: float, pattern_loops: float) -> int:
    """Samples in one calibration pattern (and the detector's window M): ``pattern_loops`` loops
    of ``period`` samples, at least 8."""
    return max(8, int(round(pattern_loops * period)))


def score_stream(
    force_xy_n: Any,
    *,
    period_samples: float,
    pattern_loops: float = 2.0,
    sample_rate_hz: float = 62.5,
    speed_fraction: float = float("nan"),
    optimize: bool = True,
) -> SweepRow:
    """Fit pattern k, z-score pattern k+1 over one recorded empty-container stream.

    ``force_xy_n`` is (N, 2) (fx, fy), N, or (N,) force magnitudes, one row a sample. Returns the
    RMSE and the largest of the z-scores, and the kernel fitted last. Raises
    :class:`InvalidInputError` if the stream holds fewer than two patterns.
    """
    f = np.asarray(force_xy_n, dtype=np.float64)
    if f.ndim == 1:
        fx, fy = f, np.zeros_like(f)
    elif f.ndim == 2 and f.shape[1] == 2:
        fx, fy = f[:, 0], f[:, 1]
    else:
        raise InvalidInputError(f"force_xy_n must be (N, 2) or (N,), got shape {f.shape}")
    if not np.isfinite(f).all():
        raise InvalidInputError("force_xy_n holds NaN or Inf")
    if not (math.isfinite(period_samples) and period_samples > 1):
        raise InvalidInputError(f"period_samples must be > 1, got {period_samples}")
    if not (math.isfinite(pattern_loops) and pattern_loops > 0):
        raise InvalidInputError(f"pattern_loops must be > 0, got {pattern_loops}")
    p = pattern_samples(period_samples, pattern_loops)
    if len(f) < 2 * p:
        raise InvalidInputError(
            f"the stream has {len(f)} samples, fewer than two patterns of {p} samples "
            f"({pattern_loops} loops of T = {period_samples:.1f}); probe longer"
        )
    det = _grains.ProximityDetector(
        threshold=1e12,
        period_samples=float(period_samples),
        window=p,
        horizon=p,
        stride=p,
        optimize=optimize,
        max_gap_s=None,
        force_limit_n=None,
        # Scoring a recorded stream, not guarding a robot: its start-up ramp (the wedge forming
        # as the probe starts to move) is part of the data, not a fault to stop on.
        dead_samples=None,
        stuck_spread_n=None,
        unstable_window_mads=None,
    )
    t = np.arange(len(f)) / float(sample_rate_hz)
    res = det.run(t, np.ascontiguousarray(fx), np.ascontiguousarray(fy))
    z_all = np.asarray(res.z, dtype=np.float64)
    scored = np.isfinite(z_all)
    z = z_all[scored]
    if len(z) == 0:
        raise GrainsError("no sample was scored: every refit failed (see last_refit_error)")
    # The RMSE of each scored pattern (pattern k + 1 against the fit on pattern k).
    which = np.flatnonzero(scored) // p
    per_pattern = np.array([np.sqrt(np.mean(z[which == k] ** 2)) for k in np.unique(which)])
    fit = det.last_fit or {}
    hyper = {k: float(fit[k]) for k in _KERNEL_NAMES if k in fit}
    return SweepRow(
        speed_fraction=float(speed_fraction),
        period_samples=float(period_samples),
        pattern_samples=p,
        rmse=float(np.sqrt(np.mean(z**2))),
        max_z=float(z.max()),
        n_scored=int(len(z)),
        n_samples=int(len(f)),
        hyperparameters=hyper,
        rmse_sd=float(np.std(per_pattern, ddof=1)) if len(per_pattern) >= 2 else None,
        n_patterns=int(len(per_pattern)),
    )


def score_operating(calibration: Calibration, streams: Sequence[Any]) -> list[np.ndarray]:
    """The calibrated detector's own z-scores on empty-container streams, one array per stream.

    Each stream ((N, 2) fx, fy, or a ProbeLog, recorded along ``calibration``'s trajectory at
    MV* in an empty container) is replayed through ``calibration.detector()`` — its window M,
    horizon M*, stride, lead-in and health checks — with no z threshold, and the z of every
    scored sample is kept (the warm-up is not scored, so the arrays hold armed time only).
    These, not the calibration's pattern-to-pattern scores, are what a threshold is exceeded
    by in operation. Raises :class:`CalibrationError` if the detector stops on a fault in an
    empty stream: that stop would be a false alarm of its own.
    """
    if isinstance(streams, np.ndarray) or not isinstance(streams, Sequence):
        raise InvalidInputError("streams must be a list of recorded streams, one per empty packing")
    out = []
    fs = float(calibration.sample_rate_hz)
    for i, value in enumerate(streams):
        f = _recorded_stream(value, calibration.speed_fraction)
        if not np.isfinite(f).all():
            raise InvalidInputError(f"empty stream {i} holds NaN or Inf")
        det = calibration.detector(threshold=1e12)
        t = np.arange(len(f)) / fs
        res = det.run(t, np.ascontiguousarray(f[:, 0]), np.ascontiguousarray(f[:, 1]))
        if res.stop_reason is not None:
            raise CalibrationError(
                f"the calibrated detector stops on a fault ({res.stop_reason}) at sample {res.stop_index} of "
                f"empty stream {i}: that is a false stop of its own; fix the stream or the detector's settings"
            )
        z = np.asarray(res.z, dtype=np.float64)
        z = z[np.isfinite(z)]
        if z.size == 0:
            raise InvalidInputError(
                f"empty stream {i} has {len(f)} samples: too short for the detector to score any "
                f"(its window is {calibration.window} samples)"
            )
        out.append(z)
    return out


def _fit_record(fit: Any) -> dict[str, Any]:
    """A :class:`grains.threshold.ThresholdFit` as the scalars of a calibration's
    ``[threshold]`` table (non-finite values left out: TOML and the checksum hold none)."""
    d = fit.as_dict()
    rec: dict[str, Any] = {
        "target_rate_per_hour": d["target_rate_per_hour"],
        "confidence": d["confidence"],
        "z_point": d["z_point"],
        "z_interval_low": d["z_interval"][0],
        "z_interval_high": d["z_interval"][1],
        "n_packings": int(d["n_packings"]),
        "probing_hours": d["probing_hours"],
        "n_extremes": int(d["n_extremes"]),
        "block_samples": int(d["block_samples"]),
        "gof_test": d["gof_test"],
        "gof_pvalue": d["gof_pvalue"],
        "n_bootstrap": int(d["n_bootstrap"]),
        "domain": d["domain"],
        **{f"fit_{k}": float(v) for k, v in d["fit_params"].items()},
    }
    return {k: v for k, v in rec.items() if not (isinstance(v, float) and not math.isfinite(v))}


def selection_test(rows: Sequence[SweepRow]) -> dict[str, Any] | None:
    """Whether the sweep resolves MV*: Welch's t-test between the per-pattern RMSEs of the best
    two speeds (their RMSEs, spreads and pattern counts, :attr:`SweepRow.rmse_sd`; the pooled
    RMSE stands in for the mean of the patterns' RMSEs, which it equals up to second order for
    patterns of one length). Returns
    ``{"best", "runner_up", "difference", "pvalue", "resolved"}`` — ``resolved`` is p < 0.05;
    if not, the two are within the patterns' spread and the choice between them is noise —
    or None when there are fewer than two rows with a spread."""
    have = [r for r in rows if r.n_patterns >= 2 and r.rmse_sd is not None and math.isfinite(r.rmse_sd)]
    if len(have) < 2:
        return None
    a, b = sorted(have, key=lambda r: r.rmse)[:2]
    assert a.rmse_sd is not None and b.rmse_sd is not None
    from scipy import stats as _st

    if a.rmse_sd == 0 and b.rmse_sd == 0:  # no spread at all: any difference is resolved
        p = 0.0 if a.rmse != b.rmse else 1.0
    else:
        res = _st.ttest_ind_from_stats(
            a.rmse, a.rmse_sd, a.n_patterns, b.rmse, b.rmse_sd, b.n_patterns, equal_var=False
        )
        p = float(res.pvalue)
    return {
        "best": a.speed_fraction,
        "runner_up": b.speed_fraction,
        "difference": b.rmse - a.rmse,
        "pvalue": p,
        "resolved": bool(p < 0.05),
    }


# ---------------------------------------------------------------------------------------------
# The calibration file


def _canonical(content: Mapping[str, Any]) -> bytes:
    return json.dumps(content, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def _checksum(content: Mapping[str, Any]) -> str:
    try:
        blob = _canonical(content)
    except ValueError:
        raise InvalidInputError("a calibration cannot hold non-finite numbers (NaN or Inf)") from None
    return "sha256:" + hashlib.sha256(blob).hexdigest()


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise InvalidInputError(f"cannot write a non-finite number ({v}) into a calibration file")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON's string escapes are valid TOML basic-string escapes
    raise TypeError(f"no TOML form for {type(v).__name__}")


def _signature(content: Mapping[str, Any], key: bytes) -> str:
    return "hmac-sha256:" + hmac.new(key, _canonical(content), hashlib.sha256).hexdigest()


def _check_key(key: Any) -> bytes:
    if not isinstance(key, bytes | bytearray) or len(key) < 16:
        raise InvalidInputError("a calibration key must be bytes, at least 16 of them (e.g. secrets.token_bytes(32))")
    return bytes(key)


def _to_toml(content: Mapping[str, Any], checksum: str, signature: str | None = None) -> str:
    out = io.StringIO()
    out.write("# GRAINS calibration D = {MV*, T*, z̄} for one granular material and spiral trajectory.\n")
    out.write("# Written by grains.calibrate; do not edit: the checksum covers every value.\n")
    for key in ("schema", "schema_version"):
        out.write(f"{key} = {_toml_value(content[key])}\n")
    out.write(f"checksum = {_toml_value(checksum)}\n")
    if signature is not None:
        out.write(f"signature = {_toml_value(signature)}\n")
    for table in ("calibration", "trajectory", "detector", "kernel", "context", "threshold"):
        if table not in content:
            continue
        out.write(f"\n[{table}]\n")
        for k, v in content[table].items():
            out.write(f"{k} = {_toml_value(v)}\n")
    for row in content["sweep"]:
        out.write("\n[[sweep]]\n")
        for k, v in row.items():
            out.write(f"{k} = {_toml_value(v)}\n")
    return out.getvalue()


def _get(d: Mapping[str, Any], table: str, key: str, kind: type | tuple[type, ...], where: str) -> Any:
    try:
        v = d[table][key] if table else d[key]
    except (KeyError, TypeError):
        raise CalibrationError(f"{where}: missing {table + '.' if table else ''}{key}") from None
    if kind is float and isinstance(v, int) and not isinstance(v, bool):
        try:
            v = float(v)
        except OverflowError:
            raise CalibrationError(f"{where}: {table + '.' if table else ''}{key} is out of range") from None
    if not isinstance(v, kind) or isinstance(v, bool) and kind is not bool:
        raise CalibrationError(f"{where}: {table + '.' if table else ''}{key} has the wrong type ({v!r})")
    return v


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= _MATCH_RTOL * max(abs(a), abs(b), 1e-300)


def _threshold_table(d: Mapping[str, Any], where: str) -> dict[str, Any]:
    """``threshold_rule`` and ``threshold_fit`` from a file's ``[threshold]`` table (a version 1
    file has none: its z̄ is the paper's rule)."""
    table = d.get("threshold")
    if d.get("schema_version") == 1:
        if table is not None:
            raise CalibrationError(f"{where}: a version 1 calibration has no [threshold] table")
        return {"threshold_rule": "paper_max", "threshold_fit": {}}
    if table is None:
        raise CalibrationError(f"{where}: missing the [threshold] table (how z̄ was chosen)")
    rule = _get(d, "threshold", "rule", str, where)
    fit: dict[str, Any] = {}
    for k, v in table.items():
        if k == "rule":
            continue
        if isinstance(v, bool) or not isinstance(v, int | float | str):
            raise CalibrationError(f"{where}: threshold.{k} has the wrong type ({v!r})")
        if isinstance(v, str) and len(v) > 1000:
            raise CalibrationError(f"{where}: threshold.{k} is too long")
        if k in _THRESHOLD_INTS and not isinstance(v, int):
            raise CalibrationError(f"{where}: threshold.{k} must be an integer ({str(v)[:40]})")
        try:
            fit[k] = float(v) if isinstance(v, int) and k not in _THRESHOLD_INTS else v
        except OverflowError:
            raise CalibrationError(f"{where}: threshold.{k} is out of range") from None
        if isinstance(fit[k], int) and abs(fit[k]) > 10**12:
            raise CalibrationError(f"{where}: threshold.{k} is out of range")
    return {"threshold_rule": rule, "threshold_fit": fit}


_THRESHOLD_INTS = ("n_packings", "n_extremes", "block_samples", "n_bootstrap")


def _sweep_number(r: Mapping[str, Any], key: str) -> float | None:
    """An optional number of a sweep row (None when absent: a file made before it was kept)."""
    if key not in r:
        return None
    v = r[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise TypeError(f"{key} is not a number")
    return float(v)


def _sweep_int(r: Mapping[str, Any], key: str) -> int:
    v = r.get(key, 0)
    if isinstance(v, bool) or not isinstance(v, int):
        raise TypeError(f"{key} is not an integer")
    return v


@dataclass(frozen=True)
class Calibration:
    """D = {MV*, T*, z̄} with its context, as calibrated for one material and spiral.

    Attributes
    ----------
    speed_fraction : float
        MV*, the speed fraction with the smallest z-score RMSE.
    period_samples : float
        T* = T(MV*) of eq:T_equation, samples: the detector's initial period.
    threshold : float
        z̄. With a rate rule (``threshold_rule`` other than ``"paper_max"``), the level the
        detector's own z-scores on empty packings exceed at :attr:`false_alarms_per_hour` (the
        upper confidence bound of an extreme-value fit, :attr:`threshold_fit`); with
        ``"paper_max"``, the largest z-score seen at MV* in the calibration's patterns.
    material : str
        The granular material it was calibrated in.
    circle_radius_m, advance_m, max_speed_m_s, sample_rate_hz : float
        The trajectory (CR, AV, Vmax) and the F/T sample rate fs it is valid for.
    window, horizon : int
        The detector's M (one calibration pattern at MV*) and M* (half of it).
    pattern_loops : float
        Loops of the spiral per calibration pattern.
    kernel : dict
        The kernel fitted last at MV* (variance, length_scale, periodicity, noise_level).
    sweep : tuple of SweepRow
        The table: RMSE and max z per MV_i.
    source, software_version, created_utc : str
        Where the streams came from, the GRAINS version, and when.
    threshold_rule : str
        How z̄ was chosen, one of :data:`THRESHOLD_RULES` (``"paper_max"`` for files made before
        the rule was kept).
    threshold_fit : dict
        What a rate rule's z̄ rests on (for ``"paper_max"`` from :func:`calibrate`: the one MV*
        stream, its armed hours and its source; empty in a version 1 file):
        ``target_rate_per_hour`` (λ*), ``confidence``, ``z_point`` and ``z_interval_low/high``
        (the fitted level and its bootstrap interval), ``n_packings``, ``probing_hours`` (of
        armed detection: the scored samples), ``n_extremes``, ``block_samples``, ``gof_test``
        and ``gof_pvalue``, ``n_bootstrap``, ``domain``, ``packings`` (which packings) and the
        law's parameters as ``fit_*`` (scipy's names).
    """

    speed_fraction: float
    period_samples: float
    threshold: float
    material: str
    circle_radius_m: float
    advance_m: float
    max_speed_m_s: float
    sample_rate_hz: float
    window: int
    horizon: int
    pattern_loops: float
    kernel: dict[str, float] = field(default_factory=dict)
    sweep: tuple[SweepRow, ...] = ()
    source: str = ""
    software_version: str = ""
    created_utc: str = ""
    threshold_rule: str = "paper_max"
    threshold_fit: dict[str, Any] = field(default_factory=dict)

    @property
    def false_alarms_per_hour(self) -> float | None:
        """λ*, the false-alarm rate per hour of probing z̄ was chosen for (at most, with the fit's
        confidence); None for the paper's rule, which states none."""
        if self.threshold_rule == "paper_max":
            return None
        return float(self.threshold_fit["target_rate_per_hour"])

    def with_threshold(
        self,
        null_streams: Sequence[Any],
        *,
        rule: str = DEFAULT_THRESHOLD_RULE,
        false_alarms_per_hour: float = DEFAULT_FALSE_ALARMS_PER_HOUR,
        confidence: float = 0.95,
        n_bootstrap: int = 200,
        seed: int = 0,
        packings: str = "",
        min_packings: int | None = None,
    ) -> tuple[Calibration, Any]:
        """This calibration with z̄ chosen by ``rule`` from empty-container streams recorded
        with its trajectory at MV* (one per packing, at least 5: (N, 2) fx, fy or a ProbeLog).

        The detector of :meth:`detector` scores each stream (:func:`score_operating`: its own
        window, horizon, stride and lead-in), and :mod:`grains.threshold` fits the scores' tail:
        ``"gumbel_block_maxima"`` (the default: maxima of one spiral loop, Gumbel law),
        ``"gev_block_maxima"``, ``"gpd_pot"`` or ``"exponential_pot"`` (declustered peaks over a
        threshold), or ``"paper_max"`` (the largest operating score of these streams: no rate). z̄ is the fit's upper
        ``confidence`` bound (a bootstrap over the packings), so the detector raises at most
        ``false_alarms_per_hour`` false alarms per hour of probing with that confidence.

        Returns the new calibration and the :class:`grains.threshold.ThresholdFit`. Raises
        :class:`grains.threshold.InsufficientDataError` when the streams are too few or too
        short for the rate (the return period may be at most 20 times the probing time),
        :class:`grains.threshold.PoorFitError` when the law does not fit, and
        :class:`CalibrationError` when the detector stops on a fault in an empty stream.
        """
        from grains import threshold as _th

        if rule not in THRESHOLD_RULES:
            raise InvalidInputError(f"threshold rule {rule!r} is not one of {', '.join(THRESHOLD_RULES)}")
        if not isinstance(packings, str):
            raise InvalidInputError(f"packings must be a str, got {type(packings).__name__}")
        zs = score_operating(self, null_streams)
        fs = self.sample_rate_hz
        kw: dict[str, Any] = {"sample_rate_hz": fs}
        if min_packings is not None:
            kw["min_packings"] = int(min_packings)
        if rule == "paper_max":
            fit = _th.paper_max(zs, sample_rate_hz=fs)
        else:
            kw.update(confidence=confidence, n_bootstrap=n_bootstrap, seed=seed)
            if rule in ("gumbel_block_maxima", "gev_block_maxima"):
                law = "gumbel_r" if rule == "gumbel_block_maxima" else "genextreme"
                block = max(1, int(round(self.period_samples)))  # one loop of the spiral
                fit = _th.block_maxima(zs, false_alarms_per_hour, block_samples=block, law=law, **kw)
            else:
                fit = _th.peaks_over_threshold(zs, false_alarms_per_hour, free_shape=rule == "gpd_pot", **kw)
        record = _fit_record(fit)
        if packings:
            record["packings"] = packings
        new = dataclasses.replace(self, threshold=float(fit.z_threshold), threshold_rule=rule, threshold_fit=record)
        new._validate("the new threshold")
        note = fit.tail_warning()
        if note is not None:
            warnings.warn(f"calibration of {self.material}: {note}", CalibrationWarning, stacklevel=2)
        return new, fit

    # -- use ----------------------------------------------------------------------------------

    def trajectory(self) -> Any:
        """The calibrated spiral: a :class:`grains.SpiralTrajectory` at MV*."""
        return _grains.SpiralTrajectory(
            circle_radius_m=self.circle_radius_m,
            advance_m=self.advance_m,
            speed_fraction=self.speed_fraction,
            max_speed_m_s=self.max_speed_m_s,
            sample_rate_hz=self.sample_rate_hz,
        )

    def gp(self) -> GaussianProcess | None:
        """The GP-settings template of the detector (:class:`grains.GaussianProcess`, unfitted,
        ``periodicity=None``): the kernel fitted last at MV* as its starting point, the
        detector's defaults otherwise. None when the file holds no fitted kernel."""
        if not all(k in self.kernel for k in ("variance", "length_scale", "noise_level")):
            return None
        return GaussianProcess(
            variance=self.kernel["variance"],
            length_scale=self.kernel["length_scale"],
            noise_level=self.kernel["noise_level"],
        )

    @property
    def lead_in(self) -> int:
        """Start-up samples the calibrated detector keeps out of its first window: a tenth of
        T*, 1.3 cm of the spiral's 12.6 cm loop of 2 cm radius. The drag of a probe that starts
        from rest ramps up over about 6 mm of travel, a probe diameter (in the test bed's sand
        at MV 0.7: from 0.02 N to 90 % of the steady drag in 6 samples, T/21); learnt, that
        ramp reads as an outlier to the first window's stationarity check. Twice it is kept
        out."""
        return _lead_in(self.period_samples)

    def detector(self, **overrides: Any) -> Any:
        """A :class:`grains.ProximityDetector` with z̄, T*, M and M* of this calibration (and the
        fitted kernel as its starting point, :meth:`gp`) and its :attr:`lead_in`; keyword
        arguments override any of its options."""
        kw: dict[str, Any] = {
            "threshold": self.threshold,
            "period_samples": self.period_samples,
            "window": self.window,
            "horizon": self.horizon,
            "gp": self.gp(),
            "lead_in": self.lead_in,
        }
        kw.update(overrides)
        return _grains.ProximityDetector(**kw)

    def check_compatible(
        self, trajectory: Any = None, *, sample_rate_hz: float | None = None, material: str | None = None
    ) -> None:
        """Raises :class:`CalibrationError` unless this calibration was made for ``trajectory``
        (CR, AV, Vmax, fs and MV*), ``sample_rate_hz`` and ``material``, where given."""
        problems = []
        if trajectory is not None:
            for name in ("circle_radius_m", "advance_m", "max_speed_m_s", "sample_rate_hz", "speed_fraction"):
                try:
                    theirs = float(getattr(trajectory, name))
                except (AttributeError, *NOT_A_NUMBER):
                    raise InvalidInputError(
                        f"trajectory must be a grains.SpiralTrajectory, got {type(trajectory).__name__}"
                    ) from None
                mine = float(getattr(self, name))
                if not _close(mine, theirs):
                    problems.append(f"{name} {theirs} (calibrated for {mine})")
        if sample_rate_hz is not None:
            try:
                rate = float(sample_rate_hz)
            except NOT_A_NUMBER:
                raise InvalidInputError(f"sample_rate_hz must be a number, got {sample_rate_hz!r}") from None
            if not _close(self.sample_rate_hz, rate):
                problems.append(f"sample rate {sample_rate_hz} Hz (calibrated for {self.sample_rate_hz} Hz)")
        if material is not None and not isinstance(material, str):
            raise InvalidInputError(f"material must be a string, got {type(material).__name__}")
        if material is not None and material != self.material:
            problems.append(f"material {material!r} (calibrated for {self.material!r})")
        if problems:
            raise CalibrationError("this calibration does not fit: " + "; ".join(problems))

    # -- files --------------------------------------------------------------------------------

    def _content(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "schema_version": SCHEMA_VERSION,
            "calibration": {
                "speed_fraction": float(self.speed_fraction),
                "period_samples": float(self.period_samples),
                "threshold": float(self.threshold),
            },
            "trajectory": {
                "circle_radius_m": float(self.circle_radius_m),
                "advance_m": float(self.advance_m),
                "max_speed_m_s": float(self.max_speed_m_s),
                "sample_rate_hz": float(self.sample_rate_hz),
            },
            "detector": {
                "window": int(self.window),
                "horizon": int(self.horizon),
                "pattern_loops": float(self.pattern_loops),
            },
            "kernel": {k: float(v) for k, v in self.kernel.items()},
            "context": {
                "material": str(self.material),
                "source": str(self.source),
                "software_version": str(self.software_version),
                "created_utc": str(self.created_utc),
            },
            "threshold": {"rule": str(self.threshold_rule), **self.threshold_fit},
            "sweep": [{k: v for k, v in r.as_dict().items() if v is not None} for r in self.sweep],
        }

    def to_toml(self, *, key: bytes | None = None) -> str:
        """The file's text (what :meth:`save` writes); with ``key``, signed (see :meth:`save`)."""
        content = self._content()
        signature = None if key is None else _signature(content, _check_key(key))
        return _to_toml(content, _checksum(content), signature)

    def save(self, path: str | os.PathLike[str], *, key: bytes | None = None) -> Path:
        """Writes the calibration as TOML (atomically: a temporary file, then a rename).

        With ``key`` (bytes, at least 16; keep it out of the folder of calibrations), the file
        also holds an HMAC-SHA256 ``signature`` of its content: unlike the checksum, it cannot be
        recomputed without the key, so ``load(path, key=key)`` refuses a tampered file."""
        p = Path(path)
        self._validate(str(p))  # never write a file load would refuse
        text = self.to_toml(key=key)
        tmp = p.with_name(f".{p.name}.tmp{os.getpid()}")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, p)
        return p

    @classmethod
    def from_toml(cls, text: str, *, where: str = "calibration", key: bytes | None = None) -> Calibration:
        """Parses and checks a calibration file's text (see :meth:`load`)."""
        import tomllib

        if key is not None:
            key = _check_key(key)
        if not isinstance(text, str):
            raise InvalidInputError(f"{where}: the text must be a str, got {type(text).__name__}")
        try:
            d = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise CalibrationError(f"{where}: not a valid TOML file ({exc})") from None
        except RecursionError:
            raise CalibrationError(f"{where}: not a calibration (nested too deeply)") from None
        schema = d.get("schema")
        if schema != SCHEMA:
            raise CalibrationError(f"{where}: not a GRAINS calibration (schema {schema!r}, expected {SCHEMA!r})")
        version = d.get("schema_version")
        if isinstance(version, bool) or version not in _READS_SCHEMA_VERSIONS:
            raise CalibrationError(
                f"{where}: calibration schema version {version!r}; this GRAINS reads versions "
                f"{', '.join(map(str, _READS_SCHEMA_VERSIONS))}"
            )
        stored = _get(d, "", "checksum", str, where)
        content = {k: v for k, v in d.items() if k not in ("checksum", "signature")}
        content.setdefault("sweep", [])
        try:
            actual = _checksum(content)
        except ValueError:
            raise CalibrationError(f"{where}: the file holds non-finite numbers") from None
        except (TypeError, RecursionError):
            # TOML dates and times have no place in a calibration (json cannot hash them).
            raise CalibrationError(
                f"{where}: the file holds a value that is not a number, string, boolean or table"
            ) from None
        if stored != actual:
            raise CalibrationError(f"{where}: checksum mismatch: the file was edited or damaged after it was written")
        if key is not None:
            signature = d.get("signature")
            if not isinstance(signature, str):
                raise CalibrationError(f"{where}: the file is not signed, and a key was given")
            if not hmac.compare_digest(signature, _signature(content, key)):
                raise CalibrationError(f"{where}: the signature does not verify: tampered with, or another key")
        f, i, s = float, int, str
        for table in ("calibration", "trajectory", "detector", "kernel", "context", "threshold"):
            if table in d and not isinstance(d[table], dict):
                raise CalibrationError(f"{where}: [{table}] must be a table, got {d[table]!r}")
        if not isinstance(content["sweep"], list) or not all(isinstance(r, dict) for r in content["sweep"]):
            raise CalibrationError(f"{where}: [[sweep]] must be an array of tables")
        kernel = {}
        for k in _KERNEL_NAMES:
            if k in d.get("kernel", {}):
                kernel[k] = _get(d, "kernel", k, f, where)
        try:
            sweep = tuple(
                SweepRow(
                    speed_fraction=float(r["speed_fraction"]),
                    period_samples=float(r["period_samples"]),
                    pattern_samples=int(r["pattern_samples"]),
                    rmse=float(r["rmse"]),
                    max_z=float(r["max_z"]),
                    n_scored=int(r["n_scored"]),
                    n_samples=int(r["n_samples"]),
                    best=bool(r["best"]),
                    hyperparameters={k: float(r[f"kernel_{k}"]) for k in _KERNEL_NAMES if f"kernel_{k}" in r},
                    rmse_sd=_sweep_number(r, "rmse_sd"),
                    n_patterns=_sweep_int(r, "n_patterns"),
                )
                for r in content["sweep"]
            )
        except (KeyError, *NOT_A_NUMBER) as exc:
            raise CalibrationError(f"{where}: a sweep row is incomplete or of the wrong type ({exc})") from None
        cal = cls(
            speed_fraction=_get(d, "calibration", "speed_fraction", f, where),
            period_samples=_get(d, "calibration", "period_samples", f, where),
            threshold=_get(d, "calibration", "threshold", f, where),
            circle_radius_m=_get(d, "trajectory", "circle_radius_m", f, where),
            advance_m=_get(d, "trajectory", "advance_m", f, where),
            max_speed_m_s=_get(d, "trajectory", "max_speed_m_s", f, where),
            sample_rate_hz=_get(d, "trajectory", "sample_rate_hz", f, where),
            window=_get(d, "detector", "window", i, where),
            horizon=_get(d, "detector", "horizon", i, where),
            pattern_loops=_get(d, "detector", "pattern_loops", f, where),
            material=_get(d, "context", "material", s, where),
            source=_get(d, "context", "source", s, where),
            software_version=_get(d, "context", "software_version", s, where),
            created_utc=_get(d, "context", "created_utc", s, where),
            kernel=kernel,
            sweep=sweep,
            **_threshold_table(d, where),
        )
        cal._validate(where)
        return cal

    def _validate(self, where: str) -> None:
        """Raises :class:`CalibrationError` listing every value outside :data:`PLAUSIBLE`."""
        bad = []
        if not (0.0 < self.speed_fraction <= 1.0):
            bad.append(f"speed_fraction {self.speed_fraction} is not in (0, 1]")
        for name in ("period_samples", "circle_radius_m", "advance_m", "max_speed_m_s", "sample_rate_hz"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                bad.append(f"{name} {v} is not > 0")
        lo, hi = PLAUSIBLE["threshold"]
        if not (math.isfinite(self.threshold) and lo <= self.threshold <= hi):
            bad.append(f"threshold z̄ {self.threshold} is not in [{lo:g}, {hi:g}]")
        if not (math.isfinite(self.pattern_loops) and self.pattern_loops >= PLAUSIBLE["window_periods"]):
            bad.append(f"pattern_loops {self.pattern_loops} is not >= {PLAUSIBLE['window_periods']:g}")
        min_window = PLAUSIBLE["window_periods"] * self.period_samples - 0.5  # M is rounded to a sample
        if not (math.isfinite(min_window) and min_window <= self.window <= _MAX_WINDOW):
            bad.append(
                f"window {self.window} is not between {PLAUSIBLE['window_periods']:g} period(s) "
                f"({PLAUSIBLE['window_periods'] * self.period_samples:.1f} samples) and {_MAX_WINDOW} "
                f"(calibrate again with pattern_loops >= {PLAUSIBLE['window_periods']:g})"
            )
        if not (1 <= self.horizon <= self.window):
            bad.append(f"horizon {self.horizon} is not in [1, window {self.window}]")
        for k, v in self.kernel.items():
            if not (math.isfinite(v) and v > 0):
                bad.append(f"kernel {k} {v} is not > 0 and finite")
        if self.threshold_rule not in THRESHOLD_RULES:
            bad.append(f"threshold rule {str(self.threshold_rule)[:80]!r} is not one of {', '.join(THRESHOLD_RULES)}")
        elif self.threshold_rule != "paper_max":
            fit = self.threshold_fit
            rate, n, hours = (fit.get(k) for k in ("target_rate_per_hour", "n_packings", "probing_hours"))
            if not (isinstance(rate, float) and math.isfinite(rate) and rate > 0):
                bad.append(f"threshold target_rate_per_hour {rate!r} is not > 0")
            if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
                bad.append(f"threshold n_packings {n!r} is not an integer >= 1")
            if not (isinstance(hours, float) and math.isfinite(hours) and hours > 0):
                bad.append(f"threshold probing_hours {hours!r} is not > 0")
            elif isinstance(rate, float) and math.isfinite(rate) and rate > 0:
                from grains.threshold import MAX_EXTRAPOLATION

                if 1.0 / rate > MAX_EXTRAPOLATION * hours * (1 + 1e-9):
                    bad.append(
                        f"threshold target rate {rate:g} per hour rests on {60 * hours:.2g} min of probing: more "
                        f"than {MAX_EXTRAPOLATION:g} times extrapolated"
                    )
            conf = fit.get("confidence")
            if not (isinstance(conf, float) and 0.5 <= conf < 1):
                bad.append(f"threshold confidence {conf!r} is not in [0.5, 1)")
            point, high = fit.get("z_point"), fit.get("z_interval_high")
            if not (isinstance(point, float) and math.isfinite(point) and point <= self.threshold * (1 + 1e-12)):
                bad.append(f"threshold z_point {point!r} is not a level at or below z̄ {self.threshold}")
            if high is not None and not (isinstance(high, float) and _close(high, self.threshold)):
                bad.append(f"threshold z_interval_high {high!r} is not z̄ {self.threshold} (its upper bound)")
        for r in self.sweep:
            if r.rmse_sd is not None and not (math.isfinite(r.rmse_sd) and r.rmse_sd >= 0):
                bad.append(f"sweep rmse_sd {r.rmse_sd} is not >= 0")
            if r.n_patterns < 0:
                bad.append(f"sweep n_patterns {r.n_patterns} is negative")
        if not MATERIAL_NAME.fullmatch(self.material) or len(self.material) > _MATERIAL_NAME_MAX:
            bad.append(f"material {self.material[:80]!r} is not a name (letters, digits, _)")
        if not bad:
            try:
                period = float(self.trajectory().period_samples)
            except GrainsError as exc:
                bad.append(f"the trajectory is not valid ({exc})")
            else:
                if not _close(period, self.period_samples):
                    bad.append(
                        f"period_samples {self.period_samples} is not the trajectory's T = {period} (eq:T_equation)"
                    )
        if bad:
            raise CalibrationError(f"{where}: implausible calibration: " + "; ".join(bad))

    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str],
        *,
        trajectory: Any = None,
        sample_rate_hz: float | None = None,
        material: str | None = None,
        key: bytes | None = None,
    ) -> Calibration:
        """Reads a calibration file written by :meth:`save`.

        Raises :class:`CalibrationError` (a :class:`grains.GrainsError` and a ``ValueError``)
        if the file is not valid TOML, is of another schema or schema version, fails its
        checksum, lacks a value, holds an implausible one (:data:`PLAUSIBLE`), or, where
        ``trajectory`` / ``sample_rate_hz`` / ``material`` are given, was made for other ones.
        Nothing falls back to defaults. The checksum catches accidental damage only; with
        ``key``, the file must also carry a valid HMAC signature made with it (:meth:`save`),
        which catches tampering.
        """
        try:
            p = Path(path)
        except TypeError:
            raise InvalidInputError(f"path must be a str or os.PathLike, got {type(path).__name__}") from None
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise CalibrationError(f"{p}: not a text file") from None
        except OSError as exc:
            raise CalibrationError(f"{p}: cannot read the calibration file ({exc.strerror or exc})") from None
        cal = cls.from_toml(text, where=str(p), key=key)
        cal.check_compatible(trajectory, sample_rate_hz=sample_rate_hz, material=material)
        return cal

    @staticmethod
    def check_material_name(name: Any) -> str:
        """Returns ``name`` if it is a material name (:data:`MATERIAL_NAME`: letters, digits and
        ``_``, a letter first, at most 64 characters), else raises :class:`CalibrationError`.
        A name read from a log is untrusted: this is what keeps it from naming a path."""
        if not isinstance(name, str):
            raise CalibrationError(f"a material name must be a string, got {type(name).__name__}")
        if len(name) > _MATERIAL_NAME_MAX or not MATERIAL_NAME.fullmatch(name):
            raise CalibrationError(
                f"{name[:80]!r} is not a material name (letters, digits and _, starting with a letter)"
            )
        return name

    @classmethod
    def for_material(
        cls, name: str, *, folder: str | os.PathLike[str] | None = None, key: bytes | None = None
    ) -> Calibration:
        """The calibration of material ``name``: ``NAME.toml`` in the folder of calibrations
        shipped with GRAINS for the test-bed presets (``grains.testbed.MATERIALS``, made by
        ``grains calibrate --material NAME`` on the default bed), or in ``folder`` when given.

        ``name`` must be an identifier (:meth:`check_material_name`), never a path, so a name
        taken from a log can choose a material but not a file; only the shipped folder is read
        unless the caller names another one; with ``key``, the file must be signed with it
        (:meth:`save`). Raises :class:`CalibrationError`."""
        cls.check_material_name(name)
        base = _SHIPPED if folder is None else Path(folder)
        path = base / f"{name}.toml"
        if not path.is_file():
            if folder is None:
                have = ", ".join(cls.shipped_materials())
                raise CalibrationError(f"no shipped calibration for material {name!r}; shipped: {have}")
            raise CalibrationError(f"no calibration for material {name!r} in {base}")
        cal = cls.load(path, material=name, key=key)
        if folder is None:
            _warn_if_other_bed_model(cal)
        return cal

    @classmethod
    def shipped_materials(cls) -> list[str]:
        """Materials with a shipped calibration."""
        return sorted(p.stem for p in _SHIPPED.glob("*.toml"))


def _warn_if_other_bed_model(cal: Calibration) -> None:
    """Warns (:class:`CalibrationWarning`) when a shipped calibration made on the test bed
    names another bed model than the installed test bed's (or none: made before models were
    recorded)."""
    if not cal.source.startswith("testbed "):
        return
    m = re.search(r"bed model (\d+)", cal.source)
    made = int(m.group(1)) if m else None
    if made != TESTBED_MODEL:
        warnings.warn(
            f"the shipped calibration of {cal.material} was made on "
            f"{'an earlier test bed' if made is None else f'test bed model {made}'}, not on the installed "
            f"model {TESTBED_MODEL}: its z̄ and MV* are not this bed's; make one with "
            f"`grains calibrate --material {cal.material}`",
            CalibrationWarning,
            stacklevel=3,
        )


# ---------------------------------------------------------------------------------------------
# The sweep


@dataclass
class CalibrationReport:
    """What :func:`calibrate` measured: the table (one :class:`SweepRow` per MV_i), the winning
    :class:`Calibration`, and the streams probed (speed fraction -> (N, 2) force, N)."""

    rows: list[SweepRow]
    calibration: Calibration
    streams: dict[float, np.ndarray] = field(default_factory=dict, repr=False)
    #: The rate rule's fit (a :class:`grains.threshold.ThresholdFit`), None for the paper's rule.
    threshold_fit: Any = None
    #: The empty packings' streams at MV* the threshold's fit rests on.
    null_streams: list[Any] = field(default_factory=list, repr=False)
    #: :func:`selection_test` of the sweep: whether MV* is resolved from the runner-up.
    selection: dict[str, Any] | None = None

    def table(self) -> str:
        """The table as text, like the paper's Table 1 (the winner marked with *)."""
        head = f"{'MV':>5} {'T (samples)':>12} {'pattern':>8} {'RMSE':>8} {'± sd':>7} {'max z':>7} {'scored':>7}"
        lines = [f"calibration in {self.calibration.material} (source: {self.calibration.source})", head]
        for r in self.rows:
            mark = " *" if r.best else ""
            lines.append(
                f"{r.speed_fraction:>5.2f} {r.period_samples:>12.1f} {r.pattern_samples:>8d} "
                f"{r.rmse:>8.4f} {'-' if r.rmse_sd is None else format(r.rmse_sd, '.3f'):>7} {r.max_z:>7.2f} "
                f"{r.n_scored:>7d}{mark}"
            )
        sel = self.selection
        if sel is not None:
            verdict = "resolved" if sel["resolved"] else "NOT resolved: the best two are within the patterns' spread"
            lines.append(
                f"MV* {sel['best']:g} against MV {sel['runner_up']:g}: RMSE {sel['difference']:+.4f}, "
                f"Welch p = {sel['pvalue']:.2g} ({verdict})"
            )
        c = self.calibration
        lines.append(
            f"D = {{MV*: {c.speed_fraction:g}, T*: {c.period_samples:.0f}, z̄: {c.threshold:.2f}}}  "
            f"(window M = {c.window}, horizon M* = {c.horizon})"
        )
        fit, nan = c.threshold_fit, float("nan")
        if c.threshold_rule == "paper_max":
            lines.append("z̄ by the paper's rule (the largest z at MV*): no stated false-alarm rate")
        else:
            lines.append(
                f"z̄ by {c.threshold_rule} for {fit['target_rate_per_hour']:g} false alarm(s) per hour "
                f"({100 * fit.get('confidence', nan):.0f} % upper bound; point {fit.get('z_point', nan):.2f}), "
                f"from {fit['n_packings']} empty packings, {60 * fit['probing_hours']:.1f} min of armed probing, "
                f"KS p = {fit.get('gof_pvalue', nan):.2g}"
            )
            from grains.threshold import tail_warning

            note = tail_warning(fit)
            if note is not None:
                lines.append(f"warning: {note}")
        return "\n".join(lines)

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Writes the table as CSV (one row per MV_i; ``best`` marks MV*)."""
        p = Path(path)
        rows = [r.as_dict() for r in self.rows]
        with p.open("w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        return p


def operating_point(rows: Sequence[SweepRow]) -> int:
    """The paper's choice of D from the sweep (*Generalization to Various GMs*): the index of the
    row with the smallest z-score RMSE. Its speed fraction is MV*, its period T*, and its
    largest z-score z̄ (nothing larger is normal in the empty container)."""
    if not rows:
        raise InvalidInputError("the sweep is empty")
    return min(range(len(rows)), key=lambda k: rows[k].rmse)


def _check_fractions(speed_fractions: Iterable[float]) -> list[float]:
    try:
        mvs = [float(v) for v in speed_fractions]
    except NOT_A_NUMBER:
        raise InvalidInputError(f"speed_fractions must be numbers, got {speed_fractions!r}") from None
    if not mvs:
        raise InvalidInputError("speed_fractions is empty")
    for v in mvs:
        if not (math.isfinite(v) and 0.0 < v <= 1.0):
            raise InvalidInputError(f"speed fraction {v} is not in (0, 1]")
    if len(set(mvs)) != len(mvs):
        raise InvalidInputError(f"speed_fractions has duplicates: {mvs}")
    return mvs


def _recorded_stream(value: Any, mv: float) -> np.ndarray:
    f = getattr(value, "force_xy_n", value)
    arr = np.asarray(f, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InvalidInputError(f"the recorded stream at MV {mv} must be (N, 2) (fx, fy), got shape {arr.shape}")
    return arr


def _keep_stream(f: Path, force: np.ndarray, key: str) -> None:
    """Writes one probed stream with its key, atomically (a cut-off write leaves no file)."""
    tmp = f.with_name(f".{f.name}.{os.getpid()}.tmp.npz")
    np.savez(tmp, force=force, key=np.array(key))
    os.replace(tmp, f)


def _kept_stream(f: Path, key: str, n: int) -> np.ndarray | None:
    """The stream kept in ``f`` if it has ``key`` and ``n`` samples, else None."""
    try:
        with np.load(f, allow_pickle=False) as z:
            if str(z["key"]) == key and z["force"].shape == (n, 2):
                return np.array(z["force"], dtype=np.float64)
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        pass  # absent, damaged or another run's: probed again
    return None


def _run_workers(
    cmd: list[str],
    jobs: list[tuple[str, Path]],
    n_parallel: int,
    on_done: Callable[[str], None],
    heartbeat: Callable[[list[str], float], None] | None = None,
    heartbeat_s: float = 60.0,
) -> None:
    """Runs ``cmd JOB_FILE`` for the worker jobs (run name, job file), ``n_parallel`` at
    once, each in a fresh interpreter (a user's script is never re-imported, unlike
    multiprocessing's spawn); calls ``on_done(mv)`` as each finishes, and
    ``heartbeat(running names, s elapsed)`` every ``heartbeat_s`` while any runs. A failed
    worker stops the rest and raises."""
    import subprocess

    from grains._threads import THREADS_ENV, share_of_cores

    # Each worker steps its bed on its share of the cores (the physics is the same on any number).
    env = {**os.environ, THREADS_ENV: str(share_of_cores(n_parallel))}
    pending = list(jobs)
    running: dict[str, tuple[subprocess.Popen[bytes], Any]] = {}
    t0 = last = time.monotonic()
    try:
        while pending or running:
            while pending and len(running) < n_parallel:
                name, job = pending.pop(0)
                err = open(job.with_suffix(".err"), "w+b")  # noqa: SIM115 - closed when the worker ends
                running[name] = (
                    subprocess.Popen([*cmd, str(job)], stdout=subprocess.DEVNULL, stderr=err, env=env),
                    err,
                )
            for name, (proc, err) in list(running.items()):
                if proc.poll() is None:
                    continue
                del running[name]
                err.seek(0)
                tail = err.read()[-2000:].decode("utf-8", "replace").strip()
                err.close()
                if proc.returncode != 0:
                    raise CalibrationError(f"the test-bed worker for {name} failed (exit {proc.returncode}): {tail}")
                on_done(name)
            now = time.monotonic()
            if heartbeat is not None and running and now - last >= heartbeat_s:
                last = now
                heartbeat(sorted(running), now - t0)
            time.sleep(0.2)
    finally:
        for proc, err in running.values():
            proc.kill()
            proc.wait()
            err.close()


def _probe_bed_runs(
    runs: dict[str, tuple[Any, np.ndarray]], *, depth_m: float, jobs: int, work_dir: Path | None, progress: bool
) -> dict[str, np.ndarray]:
    """The force stream of each run ``name -> (settled-able test bed, planned path)``: from
    ``work_dir/NAME.npz`` where a stream of the same bed, path and depth is kept there, else
    probed (``jobs`` at once in worker processes) and kept there as each finishes."""
    digest = {}
    for name, (bed, path) in runs.items():
        h = hashlib.sha256(np.ascontiguousarray(path, dtype=np.float64).tobytes())
        context = {
            "bed": repr(bed),
            "key": getattr(bed, "_key", lambda: "")(),
            "sim": getattr(bed, "sim", {}),
            "bed_model": getattr(bed, "bed_model", None),
            "depth": depth_m,
            "version": __version__,
        }
        h.update(json.dumps(context, sort_keys=True, default=str).encode())
        digest[name] = h.hexdigest()
    out: dict[str, np.ndarray] = {}
    if work_dir is not None:
        try:
            work_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InvalidInputError(f"work_dir {str(work_dir)!r}: {exc.strerror or exc}") from None
        for name, (_, path) in runs.items():
            kept = _kept_stream(work_dir / f"{name}.npz", digest[name], len(path))
            if kept is not None:
                out[name] = kept
        if progress and out:
            print(f"      resuming: {', '.join(sorted(out))} kept in {work_dir}", file=sys.stderr)
    todo = [name for name in runs if name not in out]
    # A bed that can be rebuilt in another process says how (grains.testbed.GranularBed).
    workers = {name: getattr(runs[name][0], "_probe_worker", lambda: None)() for name in todo}
    if jobs > 1 and len(todo) > 1 and all(w is not None for w in workers.values()):
        import tempfile

        # Longest spirals first, so the last ones to finish are short.
        todo.sort(key=lambda name: -len(runs[name][1]))
        with tempfile.TemporaryDirectory(prefix="grains-calibrate-") as tmp:
            where = work_dir if work_dir is not None else Path(tmp)
            jobs_list = []
            command = None
            for name in todo:
                command, recipe = workers[name]  # type: ignore[misc]
                job = Path(tmp) / f"{name}.json"
                np.save(Path(tmp) / f"{name}.npy", runs[name][1])
                spec = {
                    "recipe": recipe,
                    "depth_m": depth_m,
                    "key": digest[name],
                    "path": str(Path(tmp) / f"{name}.npy"),
                    "out": str(where / f"{name}.npz"),
                }
                job.write_text(json.dumps(spec), encoding="utf-8")
                jobs_list.append((name, job))
                if progress:
                    print(f"      {name}: {len(runs[name][1])} samples to probe", file=sys.stderr)

            def done(name: str) -> None:
                kept = _kept_stream(where / f"{name}.npz", digest[name], len(runs[name][1]))
                if kept is None:
                    raise CalibrationError(f"the test-bed worker for {name} wrote no stream")
                out[name] = kept
                if progress:
                    print(f"      {name}: probed", file=sys.stderr)

            def beat(names: list[str], elapsed_s: float) -> None:
                print(
                    f"      probing {', '.join(names)} ({elapsed_s / 60:.0f} min so far)", file=sys.stderr, flush=True
                )

            assert command is not None
            _run_workers(command, jobs_list, jobs, done, heartbeat=beat if progress else None)
    else:
        for name in todo:
            bed, path = runs[name]
            if progress:
                print(f"      {name}: probing {len(path)} samples", file=sys.stderr)
            force = bed.run_probe(path, depth_m=depth_m, progress=progress).force_xy_n
            out[name] = force
            if work_dir is not None:
                try:
                    _keep_stream(work_dir / f"{name}.npz", force, digest[name])
                except OSError as exc:
                    print(f"      could not keep {name} in {work_dir}: {exc}", file=sys.stderr)
    return out


def _check_null_streams(null_streams: Any) -> list[Any] | dict[float, list[Any]]:
    """``null_streams`` as a list of streams, or ``{speed fraction: [streams]}``."""
    if isinstance(null_streams, Mapping):
        out: dict[float, list[Any]] = {}
        for k, v in null_streams.items():
            try:
                mv = float(k)
            except NOT_A_NUMBER:
                raise InvalidInputError(f"null_streams must be keyed by speed fraction, got key {k!r}") from None
            if isinstance(v, np.ndarray) or not isinstance(v, Sequence):
                raise InvalidInputError(f"null_streams[{k!r}] must be a list of streams, one per packing")
            out[mv] = list(v)
        return out
    if isinstance(null_streams, np.ndarray) or not isinstance(null_streams, Sequence):
        raise InvalidInputError("null_streams must be a list of streams (one per packing) or a mapping MV -> list")
    return list(null_streams)


def _check_null_time(
    paths: Mapping[float, np.ndarray], trajs: Mapping[float, Any], pattern_loops: float, fs: float, k: int, rate: float
) -> None:
    """Refuses, before anything is probed, a rate that ``k`` null packings of the planned spirals
    could not support at some MV_i (any may be chosen): their armed probing (the spiral less the
    detector's window and lead-in) must be at least 1/λ* over the allowed extrapolation."""
    from grains.threshold import MAX_EXTRAPOLATION, InsufficientDataError

    for mv, path in paths.items():
        period = float(trajs[mv].period_samples)
        armed = len(path) - pattern_samples(period, pattern_loops) - _lead_in(period)
        hours = k * max(armed, 0) / fs / 3600
        if 1.0 / rate > MAX_EXTRAPOLATION * hours:
            need = math.ceil(1.0 / rate / MAX_EXTRAPOLATION / (max(armed, 1) / fs / 3600))
            raise InsufficientDataError(
                f"{k} null packings of the MV {mv:g} spiral hold {60 * hours:.2f} min of armed probing; "
                f"{rate:g} false alarm(s) per hour needs at least {60 / rate / MAX_EXTRAPOLATION:.2f} min "
                f"(the fit may extrapolate {MAX_EXTRAPOLATION:g}-fold): use null_packings >= {need}, a longer "
                "spiral (advance_total_m), or a higher rate"
            )


def calibrate(
    source: Any,
    *,
    speed_fractions: Sequence[float] = DEFAULT_SPEED_FRACTIONS,
    circle_radius_m: float = 0.02,
    advance_m: float = 0.01,
    advance_total_m: float = 0.20,
    pattern_loops: float = 2.0,
    depth_m: float = 0.04,
    max_speed_m_s: float | None = None,
    sample_rate_hz: float | None = None,
    material: str | None = None,
    optimize: bool = True,
    progress: bool | None = None,
    jobs: int = 1,
    work_dir: str | os.PathLike[str] | None = None,
    threshold_rule: str = DEFAULT_THRESHOLD_RULE,
    false_alarms_per_hour: float = DEFAULT_FALSE_ALARMS_PER_HOUR,
    null_packings: int = DEFAULT_NULL_PACKINGS,
    null_streams: Sequence[Any] | Mapping[float, Sequence[Any]] | None = None,
    confidence: float = 0.95,
) -> CalibrationReport:
    """Calibrates D = {MV*, T*, z̄} for one material (see the module's docs for the method).

    Parameters
    ----------
    source
        Where the empty-container force streams come from:

        * a test bed without objects (a :class:`grains.testbed.GranularBed`, e.g.
          ``GranularBed(material="sand", seed=0)``; ``grains calibrate --material sand`` makes
          it), or anything with its ``size_m``, ``objects``, ``material``, ``seed``, ``settle()``
          and ``run_probe(path, depth_m=...)``;
        * a callable ``source(path_xy) -> (N, 2) force`` that drives a real probe along the
          planned (N, 2) path at ``sample_rate_hz`` and returns fx, fy (N) per sample;
        * a mapping ``{speed_fraction: (N, 2) force or ProbeLog}`` of recorded streams (one per
          speed fraction, each from a spiral of this trajectory).
    speed_fractions : sequence of float, default 0.2, 0.3, ..., 0.7
        MV_i to sweep.
    circle_radius_m, advance_m : float, default 0.02, 0.01
        The spiral's CR and AV, m.
    advance_total_m : float, default 0.20
        How far each calibration spiral advances, m (the paper's 20 cm = 20 loops at AV 1 cm).
    pattern_loops : float, default 2
        Loops of the spiral per force pattern (the same for every MV_i). The detector's window
        M is one pattern at MV*, its horizon M/2.
    depth_m : float, default 0.04
        Probe depth in a test bed, m.
    max_speed_m_s, sample_rate_hz : float, optional
        Vmax and fs of eq:T_equation (defaults: the paper's 0.08968 m/s and 62.5 Hz).
    material : str, optional
        Name recorded in the calibration (default: the test bed's material, else "unknown").
    optimize : bool, default True
        Tune the kernel at each fit (warm-started), as the detector does.
    progress : bool, optional
        Progress on stderr. Default: when stderr is a terminal.
    jobs : int, default 1
        Test-bed spirals probed at once, each in its own process (a test bed only; the MV_i
        are independent runs on the same settled bed, so ``jobs=2`` halves the time on two
        cores and gives the same streams).
    work_dir : path, optional
        Folder where each test-bed spiral's force stream is kept as it finishes
        (``mv-0.2.npz``, ...): a calibration that was cut off resumes from the finished
        spirals when it is run again with the same folder. A stream made with another bed,
        trajectory or depth is probed again, never reused. The null packings are kept there too.
    threshold_rule : str, default "gumbel_block_maxima"
        How z̄ is chosen, one of :data:`THRESHOLD_RULES`. A rate rule (the default) chooses it for
        ``false_alarms_per_hour`` from the calibrated detector's own z-scores on
        ``null_packings`` further empty packings probed along the MV* spiral
        (:meth:`Calibration.with_threshold`); ``"paper_max"`` takes the largest z-score of the
        sweep at MV*, the paper's rule, which states no rate (a later run as long as the
        calibration's exceeds it about every other time).
    false_alarms_per_hour : float, default 1
        λ*: the detector raises at most this many false alarms per hour of probing, with
        ``confidence``.
    null_packings : int, default 6
        Empty packings the rate rule's fit rests on (at least 5). On a test bed they are the
        bed repacked with seeds ``seed + 1 ... seed + null_packings``
        (:meth:`grains.testbed.GranularBed.repacked`); a callable source is called once more
        per packing with the MV* spiral (re-pack the container between calls).
    null_streams : sequence or mapping, optional
        Recorded empty-container streams for the rate rule instead of probing: a sequence of
        streams at MV* ((N, 2) or ProbeLog, one per packing), or ``{speed_fraction: [streams]}``
        from which MV*'s are taken. Needed when ``source`` is a mapping of recorded streams.
    confidence : float, default 0.95
        The confidence of the rate rule's bound.

    Returns
    -------
    CalibrationReport
        ``.rows`` (the table), ``.calibration`` (D with its context), ``.threshold_fit``,
        ``.selection`` (whether MV* is resolved), ``.table()``, ``.to_csv()``.

    Raises
    ------
    grains.threshold.InsufficientDataError, grains.threshold.PoorFitError
        The rate rule refuses: too few or too short null packings for ``false_alarms_per_hour``
        (the target return period may be at most 20 times their probing time: 5 packings of
        one 20 cm spiral support about 1 per hour at MV 0.7), or a law that does not fit.
    """
    mvs = _check_fractions(speed_fractions)
    if threshold_rule not in THRESHOLD_RULES:
        raise InvalidInputError(f"threshold_rule {threshold_rule!r} is not one of {', '.join(THRESHOLD_RULES)}")
    if (
        isinstance(null_packings, bool)
        or not isinstance(null_packings, int | np.integer)
        or not 1 <= null_packings <= 999
    ):
        raise InvalidInputError(f"null_packings must be an integer in [1, 999], got {null_packings!r}")
    rate = false_alarms_per_hour
    if isinstance(rate, bool) or not (isinstance(rate, int | float) and math.isfinite(rate) and rate > 0):
        raise InvalidInputError(f"false_alarms_per_hour must be > 0, got {false_alarms_per_hour!r}")
    from grains.threshold import MIN_PACKINGS

    if threshold_rule != "paper_max" and null_streams is None and null_packings < MIN_PACKINGS:
        raise InvalidInputError(f"a rate rule needs at least {MIN_PACKINGS} null packings, got {null_packings}")
    if threshold_rule == "paper_max" and null_streams is not None:
        raise InvalidInputError("null_streams are for a rate rule; the paper's rule takes the sweep's largest z")
    if null_streams is not None:
        null_streams = _check_null_streams(null_streams)
    if material is not None:
        Calibration.check_material_name(material)
    for name, v in (
        ("circle_radius_m", circle_radius_m),
        ("advance_m", advance_m),
        ("advance_total_m", advance_total_m),
    ):
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise InvalidInputError(f"{name} must be > 0 m, got {v!r}")
    if not (isinstance(pattern_loops, int | float) and math.isfinite(pattern_loops) and pattern_loops > 0):
        raise InvalidInputError(f"pattern_loops must be > 0, got {pattern_loops!r}")
    if pattern_loops < PLAUSIBLE["window_periods"]:  # refused now, not after hours of probing
        raise InvalidInputError(
            f"pattern_loops must be at least {PLAUSIBLE['window_periods']:g}, got {pattern_loops!r}: the "
            "detector's window is one pattern, and a calibration file needs a window of two periods"
        )
    if isinstance(jobs, bool) or not isinstance(jobs, int | np.integer) or not 1 <= jobs <= 64:
        raise InvalidInputError(f"jobs must be an integer in [1, 64], got {jobs!r}")
    if progress is None:
        progress = sys.stderr.isatty()
    traj_kw: dict[str, Any] = {"circle_radius_m": float(circle_radius_m), "advance_m": float(advance_m)}
    if max_speed_m_s is not None:
        traj_kw["max_speed_m_s"] = float(max_speed_m_s)
    if sample_rate_hz is not None:
        traj_kw["sample_rate_hz"] = float(sample_rate_hz)
    trajs = {mv: _grains.SpiralTrajectory(speed_fraction=mv, **traj_kw) for mv in mvs}
    fs = float(trajs[mvs[0]].sample_rate_hz)

    probe: Callable[[float, np.ndarray], np.ndarray]
    # The null packings of a rate rule: (MV*, its path) -> (streams, which packings they are).
    probe_nulls: Callable[[float, np.ndarray], tuple[list[Any], str]] | None = None
    planned_start = planned_end = None
    paths: dict[float, np.ndarray] = {}

    def planned_paths() -> dict[float, np.ndarray]:
        """Each MV_i's planned spiral from planned_start to planned_end, computed once."""
        if not paths:
            paths.update({mv: np.asarray(trajs[mv].sample_positions(planned_start, planned_end)) for mv in mvs})
        return paths

    if isinstance(source, Mapping):
        recorded = {}
        for k, v in source.items():
            try:
                recorded[float(k)] = v
            except NOT_A_NUMBER:
                raise InvalidInputError(f"recorded streams must be keyed by speed fraction, got key {k!r}") from None
        missing = [mv for mv in mvs if mv not in recorded]
        if missing:
            raise InvalidInputError(f"no recorded stream for speed fraction(s) {missing}; have {sorted(recorded)}")
        source_name = "recorded streams"

        def probe(mv: float, path: np.ndarray) -> np.ndarray:
            return _recorded_stream(recorded[mv], mv)

        if null_streams is None and threshold_rule != "paper_max":
            raise InvalidInputError(
                f"the threshold rule {threshold_rule!r} needs the detector's z-scores on at least "
                f"{DEFAULT_NULL_PACKINGS} further empty packings at MV*: pass null_streams=[...] "
                "(recorded like the others), or threshold_rule='paper_max' for the paper's rule"
            )

    else:
        bed = source if hasattr(source, "run_probe") and hasattr(source, "size_m") else None
        if isinstance(source, str):
            raise InvalidInputError(
                f"source {source!r}: a test-bed material is calibrated on a bed: "
                f"calibrate(grains.testbed.GranularBed(material={source!r}, seed=0)), "
                f"or `grains calibrate --material {source}`"
            )
        if bed is not None:
            if bed.objects:
                raise InvalidInputError("calibration needs an empty container: the bed has buried objects")
            material = material or bed.material.name
            source_name = f"testbed {bed.material.name} seed {bed.seed}"
            if getattr(bed, "bed_model", None) is not None:
                source_name += f", bed model {bed.bed_model}"
            # The spiral starts on its first circle and covers advance + 2 CR along x: centred.
            sx, sy = bed.size_m[0], bed.size_m[1]
            x0 = 0.5 * (sx - advance_total_m - 2 * circle_radius_m)
            planned_start, planned_end = (x0, 0.5 * sy), (x0 + advance_total_m, 0.5 * sy)
            if x0 < 0.02:
                raise InvalidInputError(
                    f"the bed is {sx} m long: too short for {advance_total_m} m of advance with CR "
                    f"{circle_radius_m} m and 2 cm to the end walls"
                )
            if threshold_rule != "paper_max":
                _check_null_time(planned_paths(), trajs, pattern_loops, fs, int(null_packings), float(rate))
            bed.settle()
            probed = _probe_bed_runs(
                {f"mv-{mv:g}": (bed, path) for mv, path in planned_paths().items()},
                depth_m=float(depth_m),
                jobs=int(jobs),
                work_dir=None if work_dir is None else Path(work_dir),
                progress=bool(progress),
            )

            def probe(mv: float, path: np.ndarray) -> np.ndarray:
                return probed[f"mv-{mv:g}"]

            if hasattr(bed, "repacked"):
                seeds = [int(bed.seed) + 1 + k for k in range(int(null_packings))]

                def probe_nulls(mv: float, path: np.ndarray) -> tuple[list[Any], str]:
                    runs = {f"null-seed-{sd}-mv-{mv:g}": (bed.repacked(sd), path) for sd in seeds}
                    got = _probe_bed_runs(
                        runs,
                        depth_m=float(depth_m),
                        jobs=int(jobs),
                        work_dir=None if work_dir is None else Path(work_dir),
                        progress=bool(progress),
                    )
                    return [got[name] for name in runs], f"testbed {bed.material.name} seeds {seeds[0]}-{seeds[-1]}"

        elif callable(source):
            source_name = getattr(source, "__name__", type(source).__name__)
            planned_start, planned_end = (0.0, 0.0), (float(advance_total_m), 0.0)

            def probe(mv: float, path: np.ndarray) -> np.ndarray:
                out = np.asarray(source(path), dtype=np.float64)
                if out.shape != path.shape:
                    raise InvalidInputError(
                        f"the source returned shape {out.shape} for a path of shape {path.shape}; expected (N, 2)"
                    )
                return out

            def probe_nulls(mv: float, path: np.ndarray) -> tuple[list[Any], str]:
                return [probe(mv, path) for _ in range(int(null_packings))], f"{source_name}, {null_packings} calls"

            if threshold_rule != "paper_max" and null_streams is None:
                _check_null_time(planned_paths(), trajs, pattern_loops, fs, int(null_packings), float(rate))

        else:
            raise InvalidInputError(
                "source must be a GranularBed, a callable path -> force, or a mapping "
                f"{{speed_fraction: force}}; got {type(source).__name__}"
            )

    rows: list[SweepRow] = []
    streams: dict[float, np.ndarray] = {}
    for i, mv in enumerate(mvs):
        traj = trajs[mv]
        path = planned_paths()[mv] if planned_start is not None else np.empty((0, 2))
        if progress:
            print(
                f"[{i + 1}/{len(mvs)}] MV {mv:g}: T = {traj.period_samples:.1f} samples, "
                f"{len(path) / fs if len(path) else 0:.0f} s of probing",
                file=sys.stderr,
            )
        force = probe(mv, path)
        streams[mv] = force
        row = score_stream(
            force,
            period_samples=traj.period_samples,
            pattern_loops=pattern_loops,
            sample_rate_hz=fs,
            speed_fraction=mv,
            optimize=optimize,
        )
        rows.append(row)
        if progress:
            print(
                f"      RMSE {row.rmse:.4f}, max z {row.max_z:.2f} over {row.n_scored} scored samples", file=sys.stderr
            )
    best = operating_point(rows)
    rows = [SweepRow(**{**r.__dict__, "best": k == best}) for k, r in enumerate(rows)]
    win = rows[best]
    t_best = trajs[win.speed_fraction]
    selection = selection_test(rows)
    if progress and selection is not None and not selection["resolved"]:
        print(
            f"      MV* {selection['best']:g} and MV {selection['runner_up']:g} are within the patterns' spread "
            f"(Welch p = {selection['pvalue']:.2f}): the choice between them is noise",
            file=sys.stderr,
        )
    cal = Calibration(
        speed_fraction=win.speed_fraction,
        period_samples=float(t_best.period_samples),
        threshold=win.max_z,  # z̄ of operating_point
        material=material or "unknown",
        circle_radius_m=float(t_best.circle_radius_m),
        advance_m=float(t_best.advance_m),
        max_speed_m_s=float(t_best.max_speed_m_s),
        sample_rate_hz=float(t_best.sample_rate_hz),
        window=win.pattern_samples,
        horizon=max(1, win.pattern_samples // 2),
        pattern_loops=float(pattern_loops),
        kernel=dict(win.hyperparameters),
        sweep=tuple(rows),
        source=source_name,
        software_version=__version__,
        created_utc=_dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat(),
        threshold_rule="paper_max",
        threshold_fit={"n_packings": 1, "probing_hours": win.n_scored / fs / 3600, "packings": source_name},
    )
    fit = None
    nulls: list[Any] = []
    if threshold_rule != "paper_max":
        mv_best = win.speed_fraction
        if null_streams is not None:
            if isinstance(null_streams, dict):
                picked = null_streams.get(mv_best)
                if picked is None:
                    raise InvalidInputError(f"null_streams holds no streams at MV* = {mv_best:g}")
                nulls, which = list(picked), "recorded null streams"
            else:
                nulls, which = list(null_streams), "recorded null streams"
        elif probe_nulls is not None:
            if progress:
                print(f"[null] {null_packings} empty packings at MV* {mv_best:g} for the threshold", file=sys.stderr)
            nulls, which = probe_nulls(mv_best, planned_paths()[mv_best] if planned_start is not None else np.empty(0))
        else:
            raise InvalidInputError(
                f"this source cannot make further empty packings for the rule {threshold_rule!r}: pass null_streams, "
                "or threshold_rule='paper_max'"
            )
        cal, fit = cal.with_threshold(
            nulls,
            rule=threshold_rule,
            false_alarms_per_hour=float(false_alarms_per_hour),
            confidence=confidence,
            packings=which,
        )
        if progress:
            print(f"      z̄ = {cal.threshold:.2f} by {threshold_rule}", file=sys.stderr)
    return CalibrationReport(
        rows=rows, calibration=cal, streams=streams, threshold_fit=fit, null_streams=nulls, selection=selection
    )
