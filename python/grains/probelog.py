"""The record of one probe run, its file format, and the two rules read from it: the sensing
range ζ (eq:sensing_range) and what counts as a collision.

A :class:`ProbeLog` is written by the test bed (:meth:`grains.testbed.GranularBed.run_probe`)
and read by ``grains plot``, ``grains replay`` and the experiments; a run on a real arm writes
the same schema (without ground-truth gaps).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grains._errors import GrainsError, InvalidInputError

__all__ = ["ProbeLog", "sensing_range_m", "is_collision", "SCHEMA", "SCHEMA_VERSION", "DEFAULT_PROBE_RADIUS_M"]

#: Written into every saved log; :meth:`ProbeLog.load` refuses other schemas and versions.
SCHEMA = "grains.testbed.ProbeLog"
#: 2: the (N, 2) force is ``force_xy_n`` (version 1 called it ``force_n``, and stored ζ and the
#: collision flag, which are now derived from the indices and gaps); version 1 files still load.
SCHEMA_VERSION = 2
_READABLE_VERSIONS = (1, 2)
#: The paper's probe: a 1 cm rod.
DEFAULT_PROBE_RADIUS_M = 0.005
_ARRAYS = ("t_s", "xy_m", "force_xy_n", "force_z_n", "gap_m", "state", "z", "dynamic_grains")


def sensing_range_m(gap_m: float, probe_radius_m: float) -> float | None:
    """ζ of eq:sensing_range: the plan distance from the probe's axis to the nearest object
    surface at the stop, i.e. the gap between the probe's surface and the object plus the
    probe's radius, m. None where the gap is not finite (no object at the probe's depths)."""
    g = float(gap_m)
    return g + float(probe_radius_m) if math.isfinite(g) else None


def is_collision(contact_index: int | None, stop_index: int | None) -> bool:
    """The one rule for a collision: the probe touched an object before any alarm (an alarm
    in the very sample of the contact is too late). A run that goes on past its alarm and then
    touches the object did not collide."""
    return contact_index is not None and (stop_index is None or contact_index <= stop_index)


@dataclass
class ProbeLog:
    """What the F/T sensor (virtual or real) and, on the test bed, the ground truth recorded
    along one probe run.

    One row a sample (62.5 Hz on the test bed). Sample ``k`` moved the probe from
    ``xy_m[k-1]`` to ``xy_m[k]`` (sample 0 holds it still at the insertion point) and the force
    is the mean over that sample's physics step (on the test bed: one 16 ms step of 16 solver
    substeps by default).

    Attributes
    ----------
    t_s : (N,) float64
        Sample times, s, from 0.
    xy_m : (N, 2) float64
        Probe axis position at the end of each sample, m.
    force_xy_n : (N, 2) float64
        Horizontal force (fx, fy) the grains and objects exert on the probe, N (with the
        sensor noise and offset of the run). Its magnitude is :attr:`force_magnitude_n`.
    force_z_n : (N,) float64
        Vertical force on the probe, N (no noise).
    gap_m : (N,) float64
        Horizontal gap between the probe surface and the nearest object surface, m (inf
        without an object at the probe's depths, or where no ground truth exists).
    state : (N,) str
        The detector's decision state per sample ("" without a detector).
    z : (N,) float64
        The detector's z-score per sample, if its decisions have a ``z`` (NaN otherwise).
    dynamic_grains : (N,) int64
        Grains simulated dynamically during each sample (0 off the test bed).
    contact_index : int or None
        First sample at which the probe touched an object (the run ends there).
    stop_index : int or None
        Sample at which the detector raised the alarm (the probe stopped there, unless the run
        was made with ``stop_on_alarm=False``).
    probe_radius_m : float
        The probe's radius, m.
    meta : dict
        Bed and run settings (material, size, seed, depth, objects, timings, ...).
    """

    t_s: np.ndarray
    xy_m: np.ndarray
    force_xy_n: np.ndarray
    force_z_n: np.ndarray
    gap_m: np.ndarray
    state: np.ndarray
    z: np.ndarray
    dynamic_grains: np.ndarray
    contact_index: int | None
    stop_index: int | None
    probe_radius_m: float = DEFAULT_PROBE_RADIUS_M
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def force_magnitude_n(self) -> np.ndarray:
        """|f| = sqrt(fx² + fy²) per sample, N (eq:force_pattern)."""
        return np.hypot(self.force_xy_n[:, 0], self.force_xy_n[:, 1])

    @property
    def sensing_range_m(self) -> float | None:
        """ζ of eq:sensing_range at the stop sample (:func:`sensing_range_m`), m; None without
        a stop or an object."""
        if self.stop_index is None:
            return None
        return sensing_range_m(self.gap_m[self.stop_index], self.probe_radius_m)

    @property
    def collided(self) -> bool:
        """Whether the probe touched an object before any alarm (:func:`is_collision`)."""
        return is_collision(self.contact_index, self.stop_index)

    def __repr__(self) -> str:
        sr = self.sensing_range_m
        return (
            f"ProbeLog(samples={len(self)}, material={self.meta.get('material', {}).get('name')!r}, "
            f"stop_index={self.stop_index}, contact_index={self.contact_index}, "
            f"sensing_range_m={'None' if sr is None else f'{sr:.4f}'}, collided={self.collided})"
        )

    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes the log as a NumPy ``.npz`` archive.

        Format (schema ``grains.testbed.ProbeLog``, version 2): arrays ``t_s`` (N,),
        ``xy_m`` (N, 2), ``force_xy_n`` (N, 2), ``force_z_n`` (N,), ``gap_m`` (N,), ``state``
        (N,) unicode, ``z`` (N,), ``dynamic_grains`` (N,) int64, and ``header``, a 0-d unicode
        array holding JSON: ``{"schema", "version", "contact_index", "stop_index",
        "probe_radius_m", "meta"}`` (null for None). No pickles: it loads with
        ``np.load(path, allow_pickle=False)``. Version 1 (``force_n`` for the (N, 2) force)
        is still read.
        """
        header = {
            "schema": SCHEMA,
            "version": SCHEMA_VERSION,
            "contact_index": self.contact_index,
            "stop_index": self.stop_index,
            "probe_radius_m": float(self.probe_radius_m),
            "meta": self.meta,
        }
        with open(path, "wb") as f:
            np.savez_compressed(
                f,
                header=np.array(json.dumps(header)),
                t_s=self.t_s,
                xy_m=self.xy_m,
                force_xy_n=self.force_xy_n,
                force_z_n=self.force_z_n,
                gap_m=self.gap_m,
                state=self.state.astype(str),
                z=self.z,
                dynamic_grains=self.dynamic_grains,
            )

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> ProbeLog:
        """Reads a log written by :meth:`save` (version 2, or version 1); a file of another
        schema or version is an :class:`~grains.InvalidInputError`."""
        where = os.fspath(path)
        try:
            z = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as e:
            raise InvalidInputError(f"cannot read a ProbeLog from {where!r}: {e}") from e
        with z:
            if "header" not in z.files:
                raise InvalidInputError(f"{where!r} is not a ProbeLog file (no header)")
            header = json.loads(str(z["header"][()]))
            if header.get("schema") != SCHEMA:
                raise InvalidInputError(f"{where!r} has schema {header.get('schema')!r}, not {SCHEMA!r}")
            version = header.get("version")
            if version not in _READABLE_VERSIONS:
                raise InvalidInputError(
                    f"{where!r} is ProbeLog version {version}; this GRAINS reads versions "
                    f"{', '.join(map(str, _READABLE_VERSIONS))}"
                )
            stored = {"force_xy_n": "force_n"} if version == 1 else {}
            arrays = {k: z[stored.get(k, k)] for k in _ARRAYS}
        n = len(arrays["t_s"])
        if any(len(a) != n for a in arrays.values()):
            raise GrainsError(f"{where!r} is corrupt: its arrays differ in length")
        meta = header["meta"]
        radius = header.get("probe_radius_m", meta.get("probe_radius_m", DEFAULT_PROBE_RADIUS_M))
        return cls(
            **arrays,
            contact_index=header["contact_index"],
            stop_index=header["stop_index"],
            probe_radius_m=float(radius),
            meta=meta,
        )
