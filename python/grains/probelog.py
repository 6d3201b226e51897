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
import zipfile
import zlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grains._errors import InvalidInputError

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

#: The most samples :meth:`ProbeLog.load` reads: 10 M samples are 44 h at 62.5 Hz, far longer
#: than any probe run. Every member of the archive is bounded from it before it is decompressed.
MAX_SAMPLES = 10_000_000
#: The header (JSON: settings and the bed's objects), characters.
MAX_HEADER_CHARS = 1_000_000
#: The longest decision state stored ("warming_up" is 10).
_MAX_STATE_CHARS = 32
# Columns per sample, and the dtype kinds accepted, per array ("f" float, "iu" integer, "U" text).
_SHAPES = {"t_s": 1, "xy_m": 2, "force_xy_n": 2, "force_z_n": 1, "gap_m": 1, "state": 1, "z": 1, "dynamic_grains": 1}
_KINDS = {"state": "U", "dynamic_grains": "iu"}
_NPY_HEADER_MAX = 65_536
_CHUNK = 1 << 20


def _bad(where: str, what: str) -> InvalidInputError:
    return InvalidInputError(f"{where!r} is not a readable ProbeLog: {what}")


def _member_limit(name: str) -> int:
    """The largest uncompressed size of one member, bytes (npy header included)."""
    if name == "header":
        return 4 * MAX_HEADER_CHARS + _NPY_HEADER_MAX
    cols = _SHAPES.get(name, 2)
    itemsize = 4 * _MAX_STATE_CHARS if name == "state" else 8
    return MAX_SAMPLES * cols * itemsize + _NPY_HEADER_MAX


def _read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, name: str, where: str) -> np.ndarray:
    """One ``.npy`` member, without pickle, in bounded memory: its npy header is read and checked
    (a plain dtype, a shape within the limits, a size that matches the archive's directory)
    before the data is read, in chunks, into an array of exactly that size."""
    limit = _member_limit(name)
    if info.file_size > limit:
        raise _bad(where, f"member {info.filename} would decompress to {info.file_size} bytes (at most {limit})")
    with zf.open(info) as fp:
        try:
            major, minor = np.lib.format.read_magic(fp)
            if (major, minor) == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(fp, max_header_size=_NPY_HEADER_MAX)
            elif major in (2, 3):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(fp, max_header_size=_NPY_HEADER_MAX)
            else:
                raise ValueError(f"npy format version {major}.{minor}")
        except (ValueError, TypeError, SyntaxError, EOFError) as exc:
            raise _bad(where, f"member {info.filename} is not a NumPy array ({exc})") from None
        if dtype.hasobject or dtype.fields is not None or dtype.subdtype is not None or dtype.kind not in "fiuUb":
            raise _bad(where, f"member {info.filename} has dtype {dtype}, not a plain number or text array")
        if dtype.itemsize == 0 or any(d < 0 for d in shape):
            raise _bad(where, f"member {info.filename} has dtype {dtype} and shape {shape}")
        count = math.prod(shape)
        nbytes = count * dtype.itemsize
        if nbytes > limit or fp.tell() + nbytes != info.file_size:
            raise _bad(
                where,
                f"member {info.filename}: shape {shape} of {dtype} ({nbytes} bytes) does not fit its "
                f"{info.file_size}-byte entry (at most {limit})",
            )
        buf = bytearray(nbytes)
        view = memoryview(buf)
        got = 0
        while got < nbytes:
            n = fp.readinto(view[got : got + _CHUNK])
            if not n:
                raise _bad(where, f"member {info.filename} is truncated")
            got += n
        if fp.read(1):  # also makes zipfile check the CRC
            raise _bad(where, f"member {info.filename} is longer than its entry")
    arr = np.frombuffer(buf, dtype=dtype, count=count)
    return arr.reshape(shape, order="F" if fortran else "C")


def _read_npz(path: str | os.PathLike[str], where: str) -> dict[str, np.ndarray]:
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError) as exc:
        raise _bad(where, f"not an .npz archive ({exc})") from None
    except OSError as exc:
        raise InvalidInputError(f"cannot read a ProbeLog from {where!r}: {exc.strerror or exc}") from None
    with zf:
        infos = {}
        for info in zf.infolist():
            name = info.filename.removesuffix(".npy")
            if name not in _ARRAYS and name not in ("header", "force_n"):
                continue  # not ours: never read
            if name in infos:
                raise _bad(where, f"member {info.filename} appears twice")
            infos[name] = info
        total = sum(i.file_size for i in infos.values())
        cap = sum(_member_limit(n) for n in infos)
        if total > cap:
            raise _bad(where, f"its arrays would decompress to {total} bytes")
        if "header" not in infos:
            raise InvalidInputError(f"{where!r} is not a ProbeLog file (no header)")
        out = {}
        try:
            out["header"] = _read_member(zf, infos.pop("header"), "header", where)
            # Read the header first: a file of another schema or version is refused unread.
            out["header_json"] = _header(out["header"], where)
            for name, info in infos.items():
                out[name] = _read_member(zf, info, name, where)
        except (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError, RuntimeError) as exc:
            raise _bad(where, f"damaged archive ({exc})") from None
    return out


def _header(arr: np.ndarray, where: str) -> dict[str, Any]:
    if arr.shape != () or arr.dtype.kind != "U":
        raise _bad(where, f"the header is {arr.dtype} of shape {arr.shape}, not a text scalar")
    try:
        header = json.loads(str(arr[()]))
    except (json.JSONDecodeError, RecursionError) as exc:
        raise _bad(where, f"the header is not JSON ({exc})") from None
    if not isinstance(header, dict):
        raise _bad(where, "the header is not a JSON object")
    if header.get("schema") != SCHEMA:
        raise InvalidInputError(f"{where!r} has schema {header.get('schema')!r}, not {SCHEMA!r}")
    version = header.get("version")
    if version not in _READABLE_VERSIONS or isinstance(version, bool):
        raise InvalidInputError(
            f"{where!r} is ProbeLog version {version}; this GRAINS reads versions "
            f"{', '.join(map(str, _READABLE_VERSIONS))}"
        )
    return header


def _index(header: dict[str, Any], key: str, n: int, where: str) -> int | None:
    if key not in header:
        raise _bad(where, f"the header has no {key}")
    v = header[key]
    if v is None:
        return None
    if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v < n:
        raise _bad(where, f"{key} {v!r} is not a sample index (0 to {n - 1}) or null")
    return v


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
        """Reads a log written by :meth:`save` (version 2, or version 1).

        The file is untrusted: it is read without pickle, each member's size is checked against
        :data:`MAX_SAMPLES` from the archive's directory and its npy header before anything is
        decompressed, and every malformed file (not a zip, truncated, damaged, bad header JSON,
        another schema or version, missing arrays, wrong dtypes or shapes, indices out of range)
        is an :class:`~grains.InvalidInputError`.
        """
        try:
            where = os.fspath(path)
        except TypeError:
            raise InvalidInputError(f"path must be a str or os.PathLike, got {type(path).__name__}") from None
        raw = _read_npz(path, where)
        header = raw.pop("header_json")
        stored = {"force_xy_n": "force_n"} if header["version"] == 1 else {}
        missing = [stored.get(k, k) for k in _ARRAYS if stored.get(k, k) not in raw]
        if missing:
            raise _bad(where, f"missing array(s) {', '.join(missing)}")
        arrays = {}
        n = len(raw["t_s"]) if raw["t_s"].ndim >= 1 else -1
        if not 0 <= n <= MAX_SAMPLES:
            raise _bad(where, f"t_s has shape {raw['t_s'].shape}")
        for k in _ARRAYS:
            a = raw[stored.get(k, k)]
            cols = _SHAPES[k]
            want = (n,) if cols == 1 else (n, cols)
            if a.shape != want:
                raise _bad(where, f"{k} has shape {a.shape}, expected {want}")
            kinds = _KINDS.get(k, "f")
            if a.dtype.kind not in kinds:
                raise _bad(where, f"{k} has dtype {a.dtype}")
            if kinds == "f":
                a = a.astype(np.float64, copy=False)
            elif kinds == "iu":
                a = a.astype(np.int64, copy=False)
            arrays[k] = a if a.flags.writeable else a.copy()
        meta = header.get("meta", {})
        if not isinstance(meta, dict):
            raise _bad(where, "the header's meta is not a JSON object")
        radius = header.get("probe_radius_m", meta.get("probe_radius_m", DEFAULT_PROBE_RADIUS_M))
        if not isinstance(radius, int | float) or isinstance(radius, bool) or not math.isfinite(radius) or radius < 0:
            raise _bad(where, f"probe_radius_m {radius!r} is not a length")
        return cls(
            **arrays,
            contact_index=_index(header, "contact_index", n, where),
            stop_index=_index(header, "stop_index", n, where),
            probe_radius_m=float(radius),
            meta=meta,
        )

    def material_name(self) -> str | None:
        """The material named in :attr:`meta` (``meta["material"]["name"]``), or None. Untrusted:
        it is a name, to be checked before use (:meth:`grains.Calibration.for_material` does)."""
        m = self.meta.get("material")
        name = m.get("name") if isinstance(m, dict) else None
        return name if isinstance(name, str) else None
