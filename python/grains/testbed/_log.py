"""The record of one probe run and its file format."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grains._errors import GrainsError, InvalidInputError

__all__ = ["ProbeLog"]

#: Written into every saved log; :meth:`ProbeLog.load` refuses other schemas and versions.
SCHEMA = "grains.testbed.ProbeLog"
SCHEMA_VERSION = 1


@dataclass
class ProbeLog:
    """What the virtual F/T sensor and the ground truth recorded along one probe run.

    One row a sample at 62.5 Hz. Sample ``k`` moved the probe from ``xy_m[k-1]`` to
    ``xy_m[k]`` (sample 0 holds it still at the insertion point) and the force is the mean
    over that sample's physics step (one 16 ms step of 16 solver substeps by default).

    Attributes
    ----------
    t_s : (N,) float64
        Sample times, s, from 0.
    xy_m : (N, 2) float64
        Probe axis position at the end of each sample, m.
    force_n : (N, 2) float64
        Horizontal force (fx, fy) the grains and objects exert on the probe, N (with the
        sensor noise and offset of the run).
    force_z_n : (N,) float64
        Vertical force on the probe, N (no noise).
    gap_m : (N,) float64
        Horizontal gap between the probe surface and the nearest object surface, m (inf
        without an object at the probe's depths).
    state : (N,) str
        The detector's decision state per sample ("" without a detector).
    z : (N,) float64
        The detector's z-score per sample, if its decisions have a ``z`` (NaN otherwise).
    dynamic_grains : (N,) int64
        Grains simulated dynamically during each sample.
    contact_index : int or None
        First sample at which the probe touched an object (the run ends there).
    stop_index : int or None
        Sample at which the detector raised the alarm (the probe stopped there, unless the run
        was made with ``stop_on_alarm=False``).
    sensing_range_m : float or None
        ζ of eq:sensing_range: plan distance from the probe axis at the stop sample to the
        nearest object surface (``gap_m + probe radius``); None without a stop or an object.
    collided : bool
        Whether the probe touched an object before any alarm (at or without one): a collision.
        A run that goes on past its alarm and then touches the object did not collide.
    meta : dict
        Bed and run settings (material, size, seed, depth, objects, timings, ...).
    """

    t_s: np.ndarray
    xy_m: np.ndarray
    force_n: np.ndarray
    force_z_n: np.ndarray
    gap_m: np.ndarray
    state: np.ndarray
    z: np.ndarray
    dynamic_grains: np.ndarray
    contact_index: int | None
    stop_index: int | None
    sensing_range_m: float | None
    collided: bool
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def force_magnitude_n(self) -> np.ndarray:
        """|f| = sqrt(fx² + fy²) per sample (eq:force_pattern)."""
        return np.hypot(self.force_n[:, 0], self.force_n[:, 1])

    def __repr__(self) -> str:
        sr = "None" if self.sensing_range_m is None else f"{self.sensing_range_m:.4f}"
        return (
            f"ProbeLog(samples={len(self)}, material={self.meta.get('material', {}).get('name')!r}, "
            f"stop_index={self.stop_index}, contact_index={self.contact_index}, "
            f"sensing_range_m={sr}, collided={self.collided})"
        )

    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes the log as a NumPy ``.npz`` archive.

        Format (schema ``grains.testbed.ProbeLog``, version 1): arrays ``t_s`` (N,),
        ``xy_m`` (N, 2), ``force_n`` (N, 2), ``force_z_n`` (N,), ``gap_m`` (N,), ``state``
        (N,) unicode, ``z`` (N,), ``dynamic_grains`` (N,) int64, and ``header``, a 0-d unicode array
        holding JSON: ``{"schema", "version", "contact_index", "stop_index",
        "sensing_range_m", "collided", "meta"}`` (null for None). No pickles: it loads with
        ``np.load(path, allow_pickle=False)``.
        """
        header = {
            "schema": SCHEMA,
            "version": SCHEMA_VERSION,
            "contact_index": self.contact_index,
            "stop_index": self.stop_index,
            "sensing_range_m": self.sensing_range_m,
            "collided": bool(self.collided),
            "meta": self.meta,
        }
        with open(path, "wb") as f:
            np.savez_compressed(
                f,
                header=np.array(json.dumps(header)),
                t_s=self.t_s,
                xy_m=self.xy_m,
                force_n=self.force_n,
                force_z_n=self.force_z_n,
                gap_m=self.gap_m,
                state=self.state.astype(str),
                z=self.z,
                dynamic_grains=self.dynamic_grains,
            )

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> ProbeLog:
        """Reads a log written by :meth:`save`; a file of another schema or version is an
        :class:`~grains.InvalidInputError`."""
        try:
            z = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as e:
            raise InvalidInputError(f"cannot read a ProbeLog from {os.fspath(path)!r}: {e}") from e
        with z:
            if "header" not in z.files:
                raise InvalidInputError(f"{os.fspath(path)!r} is not a ProbeLog file (no header)")
            header = json.loads(str(z["header"][()]))
            if header.get("schema") != SCHEMA:
                raise InvalidInputError(f"{os.fspath(path)!r} has schema {header.get('schema')!r}, not {SCHEMA!r}")
            if header.get("version") != SCHEMA_VERSION:
                raise InvalidInputError(
                    f"{os.fspath(path)!r} is ProbeLog version {header.get('version')}; this GRAINS reads "
                    f"version {SCHEMA_VERSION}"
                )
            arrays = {k: z[k] for k in ("t_s", "xy_m", "force_n", "force_z_n", "gap_m", "state", "z", "dynamic_grains")}
        n = len(arrays["t_s"])
        if any(len(a) != n for a in arrays.values()):
            raise GrainsError(f"{os.fspath(path)!r} is corrupt: its arrays differ in length")
        contact, stop = header["contact_index"], header["stop_index"]
        return cls(
            **arrays,
            contact_index=contact,
            stop_index=stop,
            sensing_range_m=header["sensing_range_m"],
            # From the indices (a log written before this rule counted any contact).
            collided=contact is not None and (stop is None or contact <= stop),
            meta=header["meta"],
        )
