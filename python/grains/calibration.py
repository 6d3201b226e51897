"""Autonomous calibration (the paper's *Generalization to Various GMs*): D = {MV*, T*, z̄}.

For a granular material and a spiral (CR, AV), :func:`calibrate` probes an empty container once
per speed fraction MV_i (default 0.2, 0.3, ..., 0.7) for 20 cm of advance. For each MV_i it takes
the force period T_i of eq:T_equation (``SpiralTrajectory.period_samples``), cuts the force
magnitude stream into consecutive patterns of the same number of loops, fits a GP with the
ESS + White kernel (period initialised at T_i, tuned within ±10 %) on pattern k, z-scores
pattern k+1 with it, and takes the RMSE of all those z-scores. MV* is the speed with the
smallest RMSE, T* = T(MV*), and z̄ is the largest z-score seen at MV*: with no object in the
container, nothing larger is normal.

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
from grains._errors import CalibrationError, CalibrationWarning, GrainsError, InvalidInputError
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
    "SCHEMA",
    "SCHEMA_VERSION",
    "MATERIAL_NAME",
    "PLAUSIBLE",
]

#: The paper's sweep MV_1..MV_6.
DEFAULT_SPEED_FRACTIONS = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7)
#: Written into every calibration file; :meth:`Calibration.load` refuses other schemas.
SCHEMA = "grains.Calibration"
SCHEMA_VERSION = 1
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
#: * the window M at least one force period (the least a periodic kernel can be fitted on: the
#:   whole pattern once; M is rounded to a sample, so half a sample short of it is allowed) and
#:   at most the core's MAX_WINDOW; the horizon M* in [1, M]. The paper's detector uses two
#:   periods (``pattern_loops = 2``); one is allowed because the small test-bed calibrations of
#:   the tests use one-loop patterns. Raise ``window_periods`` to 2 to insist on the paper's.
#: * the period T equal to the trajectory's T (eq:T_equation for its CR, AV, Vmax, MV*, fs)
#:   within the trajectory tolerance.
#: * the speed fraction MV* in (0, 1]; the kernel values, the trajectory's lengths and speeds and
#:   the sample rate positive and finite.
PLAUSIBLE = {"threshold": (1.0, 50.0), "window_periods": 1.0, "max_window": _MAX_WINDOW}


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
            **{f"kernel_{k}": v for k, v in self.hyperparameters.items()},
        }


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
            f"({pattern_loops} loops of T = {period_samples:.1f}); probe longer or use fewer loops"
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
    z = np.asarray(res.z, dtype=np.float64)
    z = z[np.isfinite(z)]
    if len(z) == 0:
        raise GrainsError("no sample was scored: every refit failed (see last_refit_error)")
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
    )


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
    for table in ("calibration", "trajectory", "detector", "kernel", "context"):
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
        z̄, the largest z-score seen at MV* in the empty container.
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
        return max(1, math.ceil(self.period_samples / 10))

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
                except (AttributeError, TypeError, ValueError):
                    raise InvalidInputError(
                        f"trajectory must be a grains.SpiralTrajectory, got {type(trajectory).__name__}"
                    ) from None
                mine = float(getattr(self, name))
                if not _close(mine, theirs):
                    problems.append(f"{name} {theirs} (calibrated for {mine})")
        if sample_rate_hz is not None:
            try:
                rate = float(sample_rate_hz)
            except (TypeError, ValueError):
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
            "sweep": [r.as_dict() for r in self.sweep],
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
        if version != SCHEMA_VERSION:
            raise CalibrationError(
                f"{where}: calibration schema version {version!r}; this GRAINS reads version {SCHEMA_VERSION}"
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
        for table in ("calibration", "trajectory", "detector", "kernel", "context"):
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
                )
                for r in content["sweep"]
            )
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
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
        if not (math.isfinite(self.pattern_loops) and self.pattern_loops > 0):
            bad.append(f"pattern_loops {self.pattern_loops} is not > 0")
        min_window = PLAUSIBLE["window_periods"] * self.period_samples - 0.5  # M is rounded to a sample
        if not (math.isfinite(min_window) and min_window <= self.window <= _MAX_WINDOW):
            bad.append(
                f"window {self.window} is not between {PLAUSIBLE['window_periods']:g} period(s) "
                f"({PLAUSIBLE['window_periods'] * self.period_samples:.1f} samples) and {_MAX_WINDOW}"
            )
        if not (1 <= self.horizon <= self.window):
            bad.append(f"horizon {self.horizon} is not in [1, window {self.window}]")
        for k, v in self.kernel.items():
            if not (math.isfinite(v) and v > 0):
                bad.append(f"kernel {k} {v} is not > 0 and finite")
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

    def table(self) -> str:
        """The table as text, like the paper's Table 1 (the winner marked with *)."""
        head = f"{'MV':>5} {'T (samples)':>12} {'pattern':>8} {'RMSE':>8} {'max z':>7} {'scored':>7}"
        lines = [f"calibration in {self.calibration.material} (source: {self.calibration.source})", head]
        for r in self.rows:
            mark = " *" if r.best else ""
            lines.append(
                f"{r.speed_fraction:>5.2f} {r.period_samples:>12.1f} {r.pattern_samples:>8d} "
                f"{r.rmse:>8.4f} {r.max_z:>7.2f} {r.n_scored:>7d}{mark}"
            )
        c = self.calibration
        lines.append(
            f"D = {{MV*: {c.speed_fraction:g}, T*: {c.period_samples:.0f}, z̄: {c.threshold:.2f}}}  "
            f"(window M = {c.window}, horizon M* = {c.horizon})"
        )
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
    except (TypeError, ValueError):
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
    cmd: list[str], jobs: list[tuple[float, Path]], n_parallel: int, on_done: Callable[[float], None]
) -> None:
    """Runs ``cmd JOB_FILE`` for the worker jobs (speed fraction, job file), ``n_parallel`` at
    once, each in a fresh interpreter (a user's script is never re-imported, unlike
    multiprocessing's spawn); calls ``on_done(mv)`` as each finishes. A failed worker stops the
    rest and raises."""
    import subprocess

    pending = list(jobs)
    running: dict[float, tuple[subprocess.Popen[bytes], Any]] = {}
    try:
        while pending or running:
            while pending and len(running) < n_parallel:
                mv, job = pending.pop(0)
                err = open(job.with_suffix(".err"), "w+b")  # noqa: SIM115 - closed when the worker ends
                running[mv] = (subprocess.Popen([*cmd, str(job)], stdout=subprocess.DEVNULL, stderr=err), err)
            for mv, (proc, err) in list(running.items()):
                if proc.poll() is None:
                    continue
                del running[mv]
                err.seek(0)
                tail = err.read()[-2000:].decode("utf-8", "replace").strip()
                err.close()
                if proc.returncode != 0:
                    raise CalibrationError(f"the test-bed worker for MV {mv:g} failed (exit {proc.returncode}): {tail}")
                on_done(mv)
            time.sleep(0.2)
    finally:
        for proc, err in running.values():
            proc.kill()
            proc.wait()
            err.close()


def _probe_bed_spirals(
    bed: Any, paths: dict[float, np.ndarray], *, depth_m: float, jobs: int, work_dir: Path | None, progress: bool
) -> dict[float, np.ndarray]:
    """The force stream of each spiral in ``paths`` on the settled test bed ``bed``: from
    ``work_dir`` where a stream of the same bed, path and depth is kept there, else probed
    (``jobs`` at once in worker processes) and kept there as each finishes."""
    digest = {}
    for mv, path in paths.items():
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
        digest[mv] = h.hexdigest()
    out: dict[float, np.ndarray] = {}
    if work_dir is not None:
        try:
            work_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InvalidInputError(f"work_dir {str(work_dir)!r}: {exc.strerror or exc}") from None
        for mv in paths:
            kept = _kept_stream(work_dir / f"mv-{mv:g}.npz", digest[mv], len(paths[mv]))
            if kept is not None:
                out[mv] = kept
        if progress and out:
            print(f"      resuming: MV {', '.join(f'{m:g}' for m in sorted(out))} kept in {work_dir}", file=sys.stderr)
    todo = [mv for mv in paths if mv not in out]
    # A bed that can be rebuilt in another process says how (grains.testbed.GranularBed).
    worker = getattr(bed, "_probe_worker", lambda: None)()
    if jobs > 1 and len(todo) > 1 and worker is not None:
        import tempfile

        command, recipe = worker
        # Longest spirals first, so the last ones to finish are short.
        todo.sort(key=lambda mv: -len(paths[mv]))
        with tempfile.TemporaryDirectory(prefix="grains-calibrate-") as tmp:
            where = work_dir if work_dir is not None else Path(tmp)
            jobs_list = []
            for mv in todo:
                job = Path(tmp) / f"mv-{mv:g}.json"
                np.save(Path(tmp) / f"mv-{mv:g}.npy", paths[mv])
                spec = {
                    "recipe": recipe,
                    "depth_m": depth_m,
                    "key": digest[mv],
                    "path": str(Path(tmp) / f"mv-{mv:g}.npy"),
                    "out": str(where / f"mv-{mv:g}.npz"),
                }
                job.write_text(json.dumps(spec), encoding="utf-8")
                jobs_list.append((mv, job))
                if progress:
                    print(f"      MV {mv:g}: {len(paths[mv])} samples to probe", file=sys.stderr)

            def done(mv: float) -> None:
                kept = _kept_stream(where / f"mv-{mv:g}.npz", digest[mv], len(paths[mv]))
                if kept is None:
                    raise CalibrationError(f"the test-bed worker for MV {mv:g} wrote no stream")
                out[mv] = kept
                if progress:
                    print(f"      MV {mv:g}: probed", file=sys.stderr)

            _run_workers(command, jobs_list, jobs, done)
    else:
        for mv in todo:
            if progress:
                print(f"      MV {mv:g}: probing {len(paths[mv])} samples", file=sys.stderr)
            force = bed.run_probe(paths[mv], depth_m=depth_m, progress=progress).force_xy_n
            out[mv] = force
            if work_dir is not None:
                try:
                    _keep_stream(work_dir / f"mv-{mv:g}.npz", force, digest[mv])
                except OSError as exc:
                    print(f"      could not keep MV {mv:g} in {work_dir}: {exc}", file=sys.stderr)
    return out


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
        trajectory or depth is probed again, never reused.

    Returns
    -------
    CalibrationReport
        ``.rows`` (the table), ``.calibration`` (D with its context), ``.table()``, ``.to_csv()``.
    """
    mvs = _check_fractions(speed_fractions)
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
            except (TypeError, ValueError):
                raise InvalidInputError(f"recorded streams must be keyed by speed fraction, got key {k!r}") from None
        missing = [mv for mv in mvs if mv not in recorded]
        if missing:
            raise InvalidInputError(f"no recorded stream for speed fraction(s) {missing}; have {sorted(recorded)}")
        source_name = "recorded streams"

        def probe(mv: float, path: np.ndarray) -> np.ndarray:
            return _recorded_stream(recorded[mv], mv)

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
            bed.settle()
            probed = _probe_bed_spirals(
                bed,
                planned_paths(),
                depth_m=float(depth_m),
                jobs=int(jobs),
                work_dir=None if work_dir is None else Path(work_dir),
                progress=bool(progress),
            )

            def probe(mv: float, path: np.ndarray) -> np.ndarray:
                return probed[mv]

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
    )
    return CalibrationReport(rows=rows, calibration=cal, streams=streams)
