"""The granular bed and its probe runs."""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import sys
import time
import zipfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from grains import _grains
from grains._errors import InvalidInputError, NotFittedError
from grains._lock import file_lock
from grains._version import TESTBED_MODEL
from grains.probelog import ProbeLog
from grains.testbed._objects import (
    MATERIALS,
    BuriedBox,
    BuriedCylinder,
    BuriedObject,
    BuriedSphere,
    Material,
    _float,
    _floats,
)

__all__ = ["GranularBed", "SlumpReport", "DEFAULT_SIZE_M", "DEFAULT_FILL_HEIGHT_M", "SAMPLE_RATE_HZ", "PROBE_RADIUS_M"]

_C = _grains.testbed_constants()
#: The F/T sample rate of the bed, Hz (62.5: two 8 ms physics steps of 32 substeps a sample).
SAMPLE_RATE_HZ: float = _C["sample_rate_hz"]
#: Probe radius, m (a 1 cm rod, 14 cm long).
PROBE_RADIUS_M: float = _C["probe_diameter_m"] / 2

#: Default box (x, y, z), m: room for the calibration's 20 cm spiral advance (24 cm of
#: footprint with CR = 2 cm) along x with 3 cm to the end walls, and for the ±2 cm circles
#: plus the failure wedge's reach across y. z is the wall height.
DEFAULT_SIZE_M = (0.30, 0.14, 0.09)
#: Default fill height, m: the probe's 4 cm plus 2.5 cm of grains below the tip.
DEFAULT_FILL_HEIGHT_M = 0.065
#: Longest a slump test flows by default, s, and in settling steps at most.
SLUMP_MAX_S = 10.0
SLUMP_MAX_STEPS = 1_000_000

#: The test bed's physics version: bumped (in ``grains._version``) when the grain model, the
#: settling, the contact settings or the probing (the simulated region) change. A calibration
#: made on the test bed records it (``source = "testbed sand seed 0, bed model 4"``), so a
#: calibration made on another model is told apart (:meth:`grains.Calibration.for_material`
#: warns), and a calibration's kept spirals of another model are probed again. Model 3: angular
#: clumps, soft-regime contacts, random sequential insertion; model 4: the same beds, probed
#: with a dynamic region of 2.5 depths ahead (1.5 depths + 2 grains before); model 5: stiffer
#: contacts, 500 Hz instead of 125 (0.25 ms substeps: ω·h stays 0.79), which settle new beds,
#: and two 8 ms probing steps a sample; model 6: settled (and slumped) in 1 ms steps instead of
#: 4 ms, so that grains landing from the pour no longer sink into each other between two
#: collision detections (the same 0.25 ms substeps and contacts; new beds).
BED_MODEL = TESTBED_MODEL
#: Version of the settled beds (the cache and the shipped files): bumped when the grain model or
#: the settling change, not the probing (a bed's key holds its settling settings too, so model
#: 5's contacts gave new keys). Model 4 probes the beds of model 3.
_CACHE_VERSION = 3
#: The engine settings a settled bed depends on (the probing step does not change it).
_SETTLE_KEYS = (
    "settle_dt_s",
    "settle_substeps",
    "settle_prediction_distance",
    "contact_hz",
    "static_contact_hz",
    "contact_damping_ratio",
    "max_corrective_velocity_m_s",
    "max_settle_steps",
    "settle_speed_m_s",
    "quench_every",
)
_MEMORY_CACHE: dict[str, Any] = {}


#: Settled beds shipped with the package (see :func:`shipped_beds`), named as in the cache: a
#: bed whose settings or physics changed has another name and is settled anew.
SHIPPED_BEDS_DIR = Path(__file__).resolve().parent / "beds"


def _write_bed_file(path: Path, bed: Any, *, compressed: bool) -> None:
    """Stores a settled bed's grains (float32: Rapier's own precision, so exact) atomically."""
    p, r, d = bed.grains()
    _write_bed_arrays(
        path,
        {
            "positions": p.astype(np.float32),
            "rotations": r.astype(np.float32),
            "diameters": d.astype(np.float32),
            "shapes": bed.shapes().astype(np.uint16),
            "settle_steps": bed.settle_steps,
            "final_max_speed_m_s": bed.final_max_speed_m_s,
        },
        compressed=compressed,
    )


def _write_bed_arrays(path: Path, arrays: dict[str, Any], *, compressed: bool) -> None:
    """Writes a bed file's arrays to ``path`` atomically (a temporary file, then a rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{os.getpid()}.npz")
    (np.savez_compressed if compressed else np.savez)(tmp, **arrays)
    os.replace(tmp, path)


def shipped_beds() -> list[GranularBed]:
    """The beds shipped with the package, so that a first run loads them instead of settling
    for minutes: each preset's default bed (seed 0; the Quick start's and the study's first
    packing) and the bed of the validation's profiles (``grains validate-bed``; seed 0)."""
    from grains.testbed.validation import QUICK

    beds = []
    for m in MATERIALS:
        beds += [GranularBed(material=m), QUICK.bed(m)]
    return beds


def ship_bed(bed: GranularBed) -> Path:
    """Settles ``bed`` and writes it, compressed, into the package's ``beds/`` folder (for
    maintainers, after a change of the physics: ``./dev ship-beds`` ships :func:`shipped_beds`).
    Returns the file written."""
    settled = _grains.SettledBed.settle(**bed._spec_kwargs())
    path = SHIPPED_BEDS_DIR / bed._cache_file_name()
    _write_bed_file(path, settled, compressed=True)
    return path


class _Detector(Protocol):
    def push(self, t_s: float, fx: float, fy: float) -> Any: ...


def _cache_lock(path: Path | None) -> contextlib.AbstractContextManager[None]:
    """Holds an exclusive lock beside the cache file ``path`` (none for None), so that
    processes wanting the same bed settle it once: the others wait and then load it (unlocked
    where there is no locking: at worst settled twice)."""
    return file_lock(None if path is None else path.with_suffix(".lock"))


def _default_cache_dir() -> Path:
    env = os.environ.get("GRAINS_CACHE_DIR")
    if env:
        return Path(env) / "testbed"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "grains" / "testbed"


class _Progress:
    """On a terminal or in a notebook, tqdm if it is installed, else a line redrawn every 2 s;
    elsewhere (a log file, a pipe) a plain line every minute and one at the end, so that a long
    run leaves a readable trace. ``clock`` is for tests."""

    def __init__(self, total: int, enabled: bool, desc: str, clock: Callable[[], float] = time.monotonic) -> None:
        self.total, self.enabled, self.desc, self.clock = total, enabled, desc, clock
        self.t0 = clock()
        self.k = self.written = 0
        self.bar = None
        self.live = enabled and (sys.stderr.isatty() or "ipykernel" in sys.modules)
        self.last = self.t0 - 2.0 if self.live else self.t0  # a live line at once, a log's after a minute
        if self.live:
            try:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=total, desc=desc, unit="sample", file=sys.stderr)
            except ImportError:
                pass

    def _line(self, now: float, extra: str) -> str:
        el = now - self.t0
        eta = el / max(self.k, 1) * (self.total - self.k)
        return (
            f"{self.desc}: {self.k}/{self.total} samples ({100 * self.k / self.total:.0f} %), "
            f"{el:.0f} s elapsed, ETA {eta:.0f} s {extra}"
        ).rstrip()

    def update(self, k: int, extra: str = "") -> None:
        if not self.enabled:
            return
        self.k = k
        if self.bar is not None:
            self.bar.update(1)
            return
        now = self.clock()
        if now - self.last < (2.0 if self.live else 60.0) and not (self.live and k >= self.total):
            return
        self.last, self.written = now, k
        line = self._line(now, extra)
        sys.stderr.write(f"\r{line}   " if self.live else f"{line}\n")
        sys.stderr.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.enabled and self.live:
            sys.stderr.write("\n")
        elif self.enabled and self.written != self.k:
            sys.stderr.write(f"{self._line(self.clock(), '')}\n")
            sys.stderr.flush()


@dataclass(frozen=True)
class SlumpReport:
    """What :meth:`GranularBed.slump_report` measured."""

    #: The grains' centres at the end, (N, 3), m.
    positions: np.ndarray
    #: Settling steps the slump ran.
    steps: int
    #: The 99.5th percentile grain speed at the end, m/s.
    final_speed_m_s: float
    #: Whether the grains came to rest before the step limit.
    rested: bool


class GranularBed:
    """A box of granules poured and settled under gravity, with buried objects: the test bed.

    The physics is Rapier's (rapier3d, pinned): grains are rigid spheres (or two-sphere
    clumps), the probe a kinematic 1 cm × 14 cm cylinder moved along a path, and the force
    it reports is the sum of the contact impulses (normal and friction) on it over each
    16 ms sample, divided by 16 ms. Nothing is computed from the distance to the object; the
    gap is only reported as ground truth.

    Parameters
    ----------
    material : str or Material, default "sand"
        A key of :data:`MATERIALS` or a :class:`Material`.
    size_m : (float, float, float), default ``DEFAULT_SIZE_M`` = (0.30, 0.14, 0.09)
        Inner size of the box: x and y from the corner (0, 0), z the wall height, m.
    fill_height_m : float, default 0.065
        Height of granules poured, m. The settled surface lands within a few mm of it
        (``surface_height_m_``, after :meth:`settle`); probe depths are below the settled surface, object depths
        below this nominal one.
    seed : int, default 0
        Seeds the grain sizes, the pour and the orientations. Same seed, same bed, bit for bit.
    objects : sequence of BuriedCylinder, BuriedBox, BuriedSphere
        Buried objects.
    sim : mapping or None
        Engine settings to change from the defaults (keys of
        ``grains._grains.testbed_constants()``: ``substeps``, ``contact_hz``, …), for settling
        and probing. The bed refuses contacts too stiff for the substep (2π f h > 0.8). To probe
        one packing with other settings, use :meth:`with_sim`.
    cache : bool, default True
        Keep settled beds in memory and on disk (``$GRAINS_CACHE_DIR/testbed`` or
        ``~/.cache/grains/testbed``), keyed by every setting above: settling takes tens of
        seconds, and a cached bed is the same grains bit for bit.

    Raises
    ------
    InvalidInputError (a ValueError)
        An unknown material, a bad size or fill, an object outside the bed or below the floor.

    Notes
    -----
    Speed: only the grains near the probe are simulated (``run_probe``'s ``active_radius_m``);
    the others are frozen in place as fixed bodies and turned dynamic as the probe comes.
    """

    def __init__(
        self,
        *,
        material: str | Material = "sand",
        size_m: Sequence[float] = DEFAULT_SIZE_M,
        fill_height_m: float = DEFAULT_FILL_HEIGHT_M,
        seed: int = 0,
        objects: Iterable[BuriedObject] = (),
        sim: Mapping[str, float] | None = None,
        cache: bool = True,
    ) -> None:
        if isinstance(material, Material):
            self.material = material
        elif isinstance(material, str) and material in MATERIALS:
            self.material = MATERIALS[material]
        else:
            raise InvalidInputError(
                f"unknown material {material!r}; choose one of {', '.join(map(repr, MATERIALS))} or pass a Material"
            )
        sx, sy, sz = _floats("size_m", size_m, 3, "(x, y, z)")
        self.size_m = (sx, sy, sz)
        self.fill_height_m = _float("fill_height_m", fill_height_m)
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= seed < 2**64:
            raise InvalidInputError(f"seed must be an integer from 0 to 2**64 - 1, got {seed!r:.80}")
        self.seed = int(seed)
        self.objects = tuple(objects)
        self._check_objects(self.objects)
        self.sim = dict(sim or {})
        self.cache = bool(cache)
        _grains.testbed_validate(**self._spec_kwargs())
        self._settled: Any = None
        #: The objects :meth:`bury` put into an already settled bed (empty for a bed settled
        #: around its objects).
        self.buried_: tuple[BuriedObject, ...] = ()
        #: The objects :meth:`sham_bury` dug for (and did not bury).
        self.sham_buried_: tuple[BuriedObject, ...] = ()

    def _spec_kwargs(self) -> dict[str, Any]:
        return {
            "material": self.material._spec(),
            "size_m": self.size_m,
            "fill_height_m": self.fill_height_m,
            "seed": self.seed,
            "objects": [o._spec() for o in self.objects],
            "sim": self.sim,
        }

    @property
    def bed_model(self) -> int:
        """The test bed's physics version (:data:`BED_MODEL`), which a calibration made on this
        bed records."""
        return BED_MODEL

    def _probe_worker(self) -> tuple[list[str], dict[str, Any]] | None:
        """How another process rebuilds this bed to probe it (``grains.calibrate(jobs=N)``):
        the command to run with a job file, and the bed's recipe; None for a bed that cannot
        be rebuilt from its settings (one an object was dug into or a sham burial dug)."""
        if type(self) is not GranularBed or self.buried_ or self.sham_buried_:
            return None
        recipe = {
            "material": self.material._spec(),
            "size_m": list(self.size_m),
            "fill_height_m": self.fill_height_m,
            "seed": self.seed,
            "sim": self.sim,
            "cache": self.cache,
        }
        return [
            sys.executable,
            "-c",
            "from grains.testbed._bed import _probe_worker_main; _probe_worker_main()",
        ], recipe

    def _key(self) -> str:
        settle = {k: self.sim.get(k, _C[k]) for k in _SETTLE_KEYS}
        spec = {k: v for k, v in self._spec_kwargs().items() if k != "sim"}
        blob = json.dumps({"v": _CACHE_VERSION, "c": settle, **spec}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:24]

    def __repr__(self) -> str:
        return (
            f"GranularBed(material={self.material.name!r}, size_m={self.size_m}, "
            f"fill_height_m={self.fill_height_m}, seed={self.seed}, objects={list(self.objects)}"
            + (f", buried after settling: {list(self.buried_)})" if self.buried_ else ")")
        )

    # -- settling ---------------------------------------------------------------------------

    def settle(self) -> GranularBed:
        """Pours and settles the bed now — tens of seconds the first time, then from the cache —
        (else the first ``run_probe``, ``start_run`` or ``bury`` does). Returns self. The
        attributes of the settled bed (``n_grains_``, ``surface_height_m_``, ``grains_()``) are
        read after it; before, they raise :class:`grains.NotFittedError`."""
        if self._settled is not None:
            return self
        key = self._key()
        if self.cache and key in _MEMORY_CACHE:
            self._settled = _MEMORY_CACHE[key]
            return self
        path = _default_cache_dir() / self._cache_file_name()
        with _cache_lock(path if self.cache else None):
            bed = self._load_or_settle(path)
        if self.cache:
            _MEMORY_CACHE[key] = bed
        self._settled = bed
        return self

    def bury(self, *objects: BuriedObject) -> GranularBed:
        """A new bed: this one (settled first if needed) with ``objects`` buried in it, as if
        dug in and covered again. The grains in their way are removed and the grains within 4
        grain diameters of them (across, at any height) settle again around them; the rest of
        the packing is this bed's, grain for grain. A burial takes a fraction of a second to a
        few seconds where settling a new bed around the objects takes tens of seconds, so many
        object positions can share one packing. The objects are placed as in a new bed (depths
        below the nominal fill height) and join any already in the bed.

        Raises InvalidInputError for an object outside the bed or below the floor."""
        self._check_objects(objects)
        new = self._sibling(self.objects + tuple(objects), self.sim, self.cache)
        self.settle()
        new._settled = self._settled.bury([o._spec() for o in objects])
        new.buried_ = self.buried_ + tuple(objects)
        return new

    @staticmethod
    def _check_objects(objects: Sequence[Any]) -> None:
        for i, o in enumerate(objects):
            if not isinstance(o, BuriedCylinder | BuriedBox | BuriedSphere):
                raise InvalidInputError(f"objects[{i}] must be a BuriedCylinder, BuriedBox or BuriedSphere, got {o!r}")

    def repacked(self, seed: int) -> GranularBed:
        """This bed with another packing: the same material, box, fill, objects and engine
        settings, poured and settled from ``seed`` (not yet settled). The null packings of a
        calibration's threshold (:func:`grains.calibrate`) are made this way."""
        return GranularBed(
            material=self.material,
            size_m=self.size_m,
            fill_height_m=self.fill_height_m,
            seed=seed,
            objects=self.objects,
            sim=dict(self.sim),
            cache=self.cache,
        )

    def _sibling(self, objects: tuple[BuriedObject, ...], sim: dict[str, Any], cache: bool) -> GranularBed:
        """A bed of this one's material, box, fill and seed with ``objects`` and ``sim``, not yet
        settled: the new bed of :meth:`bury`, :meth:`sham_bury` and :meth:`with_sim`."""
        return GranularBed(
            material=self.material,
            size_m=self.size_m,
            fill_height_m=self.fill_height_m,
            seed=self.seed,
            objects=objects,
            sim=sim,
            cache=cache,
        )

    def sham_bury(self, *objects: BuriedObject) -> GranularBed:
        """The control of :meth:`bury`: this bed dug as for ``objects`` and filled again with the
        grains taken out, without the objects (they are dropped back into the hole at random, then
        the grains within 4 grain diameters settle as in a burial). Compared with a burial it
        differs only by the object, so it is the empty run that matches a trial. The new bed has
        this one's objects; ``sham_buried_`` lists the objects it was dug for."""
        self._check_objects(objects)
        new = self._sibling(self.objects, self.sim, self.cache)
        self.settle()
        new._settled = self._settled.sham_bury([o._spec() for o in objects])
        new.buried_ = self.buried_
        new.sham_buried_ = self.sham_buried_ + tuple(objects)
        return new

    def _load_or_settle(self, path: Path) -> Any:
        """The settled bed shipped with the package for this spec, else the one in the disk
        cache at ``path``, else settled now (and stored in the cache)."""
        shipped = SHIPPED_BEDS_DIR / path.name
        for candidate in (shipped, path) if self.cache else (shipped,):
            if candidate.exists():
                bed = self._read_bed_file(candidate)
                if bed is not None:
                    return bed
        bed = _grains.SettledBed.settle(**self._spec_kwargs())
        if self.cache:
            try:
                _write_bed_file(path, bed, compressed=False)
            except OSError:
                pass  # an unwritable cache only costs time
        return bed

    def _read_bed_file(self, path: Path) -> Any:
        """The settled bed stored at ``path`` by :func:`_write_bed_file`, or None if the file is
        damaged (it is then settled again)."""
        try:
            with np.load(path, allow_pickle=False) as z:
                return _grains.SettledBed.from_grains(
                    **self._spec_kwargs(),
                    positions=z["positions"].astype(np.float64),
                    rotations=z["rotations"].astype(np.float64),
                    diameters=z["diameters"].astype(np.float64),
                    settle_steps=int(z["settle_steps"]),
                    final_max_speed_m_s=float(z["final_max_speed_m_s"]),
                    shapes=z["shapes"].astype(np.int64),
                )
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return None

    def _cache_file_name(self) -> str:
        return f"bed-{self._key()}.npz"

    def _require_settled(self, what: str) -> Any:
        if self._settled is None:
            raise NotFittedError(
                f"{what} is known once the bed is settled: call settle() first (it takes tens of seconds)"
            )
        return self._settled

    @property
    def surface_height_m_(self) -> float:
        """Height of the settled surface, m (after :meth:`settle`)."""
        return self._require_settled("surface_height_m_").surface_height_m

    @property
    def n_grains_(self) -> int:
        """Number of grains (after :meth:`settle`)."""
        return self._require_settled("n_grains_").n_grains

    def grains_(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Settled grains: centres (N, 3), quaternions (N, 4) as (x, y, z, w), diameters (N,)
        (after :meth:`settle`)."""
        return self._require_settled("grains_()").grains()

    def grain_volumes_(self) -> np.ndarray:
        """Solid volume of each settled grain (N,), m³ (after :meth:`settle`)."""
        return self._require_settled("grain_volumes_()").grain_volumes()

    def grain_shapes_(self) -> np.ndarray:
        """Index of each settled grain's shape in the material's shape library (N,) (after
        :meth:`settle`)."""
        return self._require_settled("grain_shapes_()").shapes()

    def with_sim(self, **sim: float) -> GranularBed:
        """This bed, grain for grain (settled first if needed), probed with other engine
        settings: ``bed.with_sim(substeps=32)`` doubles the substep rate of its probe runs. For
        convergence checks on one packing; the settling settings it reports no longer say how
        the grains were settled."""
        self.settle()
        new = self._sibling(self.objects, {**self.sim, **sim}, cache=False)
        new._settled = self._settled.with_sim({**self.sim, **sim})
        new.buried_ = self.buried_
        return new

    def slump(self, run_out_m: float = 0.15, max_steps: int | None = None) -> np.ndarray:
        """The slump test (dam break): the settled bed's +x wall is taken away and the grains
        flow out over a rough floor ``run_out_m`` long, between the side walls, until they rest
        (or ``max_steps`` steps of the bed's ``settle_dt_s``, 1 ms by default, a whole number:
        by default 10 s of them; before bed model 6 a step was 4 ms). Returns their centres (N, 3),
        m; the final slope is the angle of repose
        (:func:`grains.testbed.validation.repose_angle_deg`). Whether they came to rest:
        :meth:`slump_report`."""
        return self.slump_report(run_out_m, max_steps).positions

    def slump_report(self, run_out_m: float = 0.15, max_steps: int | None = None) -> SlumpReport:
        """:meth:`slump`, with whether the grains came to rest: a slope left by grains still
        moving at the step limit is no angle of repose."""
        if max_steps is None:
            steps = math.ceil(SLUMP_MAX_S / float(self.sim.get("settle_dt_s", _C["settle_dt_s"])))
            max_steps = min(steps, SLUMP_MAX_STEPS)
        if (
            isinstance(max_steps, bool)
            or not isinstance(max_steps, int | np.integer)
            or not 1 <= max_steps <= SLUMP_MAX_STEPS
        ):
            raise InvalidInputError(
                f"max_steps must be a whole number of settling steps from 1 to {SLUMP_MAX_STEPS}, got {max_steps!r}"
            )
        settled = self.settle()._settled
        limit = int(max_steps)
        p, steps, vmax = settled.slump(float(run_out_m), limit)
        return SlumpReport(positions=p, steps=int(steps), final_speed_m_s=float(vmax), rested=int(steps) < limit)

    # -- probing ----------------------------------------------------------------------------

    def start_run(
        self,
        start_xy_m: Sequence[float],
        *,
        depth_m: float = 0.04,
        noise_std_n: float = 0.0,
        zero_offset_n: Sequence[float] = (0.0, 0.0),
        noise_seed: int = 0,
        active_radius_m: float | None = None,
        active_behind_m: float | None = None,
    ) -> Any:
        """A low-level run (``grains._grains.ProbeRun``): the probe pushed in at ``start_xy_m``;
        ``run.advance(x, y)`` moves it one sample and returns ``(fx, fy, fz, gap_m, touching,
        dynamic_grains)``. ``run_probe`` is built on it."""
        self.settle()
        x, y = (float(c) for c in start_xy_m)
        return _grains.ProbeRun(
            self._settled,
            depth_m=float(depth_m),
            start_xy_m=(x, y),
            noise_std_n=float(noise_std_n),
            zero_offset_n=tuple(float(v) for v in zero_offset_n),
            noise_seed=int(noise_seed),
            active_radius_m=active_radius_m,
            active_behind_m=active_behind_m,
        )

    def run_probe(
        self,
        path_xy: np.ndarray | Sequence[Sequence[float]],
        *,
        depth_m: float = 0.04,
        detector: _Detector | None = None,
        stop_on_alarm: bool = True,
        stop_on_contact: bool = True,
        noise_std_n: float = 0.0,
        zero_offset_n: Sequence[float] = (0.0, 0.0),
        noise_seed: int = 0,
        active_radius_m: float | None = None,
        active_behind_m: float | None = None,
        progress: bool | None = None,
    ) -> ProbeLog:
        """Pushes the probe in at ``path_xy[0]`` and drags it along the path, one row a sample.

        Parameters
        ----------
        path_xy : (N, 2) array
            Probe positions at 62.5 Hz, m, e.g. ``SpiralTrajectory.sample_positions``.
        depth_m : float, default 0.04
            Tip depth below the settled surface, m.
        detector : object with ``push(t_s, fx, fy)``, optional
            Gets every sample; its result's ``.state == "proximity"`` is an alarm (e.g.
            :class:`grains.ProximityDetector`, :class:`grains.ForceThresholdDetector`).
        stop_on_alarm : bool, default True
            Stop the probe at the alarm sample, as the arm would.
        stop_on_contact : bool, default True
            End the run at the first sample the probe touches an object (a real probe
            would break or shove it; the bed's fixed objects do not push back on the
            kinematic probe).
        noise_std_n, zero_offset_n, noise_seed
            Gaussian sensor noise (σ per axis, N), a constant offset (N), and its seed.
        active_radius_m, active_behind_m : float, optional
            Reach of the simulated region ahead of / behind the probe (defaults: 2.5·depth,
            beyond every preset's failure front, and depth/4 + 2 grains). Grains outside are
            frozen (fixed bodies) once at rest; grains inside are dynamic.
        progress : bool, optional
            Progress on stderr (tqdm if installed). Default: when stderr is a terminal.

        Returns
        -------
        ProbeLog
            Rows up to and including the stop (or contact) sample.

        Raises
        ------
        InvalidInputError (a ValueError)
            A path with NaN/Inf or outside the bed, a probe deeper than the bed, bad options.
        KeyboardInterrupt
            Ctrl-C is honoured between samples.
        """
        path = np.asarray(path_xy, dtype=np.float64)
        if path.ndim != 2 or path.shape[1] != 2 or path.shape[0] < 1:
            raise InvalidInputError(f"path_xy must be an (N, 2) array with N >= 1, got shape {path.shape}")
        bad = ~np.isfinite(path).all(axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            raise InvalidInputError(f"path_xy[{i}] = {path[i].tolist()} is not finite (NaN or Inf)")
        lo = PROBE_RADIUS_M
        outside = (path < lo).any(axis=1) | (path[:, 0] > self.size_m[0] - lo) | (path[:, 1] > self.size_m[1] - lo)
        if outside.any():
            i = int(np.argmax(outside))
            raise InvalidInputError(
                f"path_xy[{i}] = {path[i].tolist()} puts the probe outside the bed "
                f"x in [0, {self.size_m[0]}], y in [0, {self.size_m[1]}] m"
            )
        if detector is not None and not callable(getattr(detector, "push", None)):
            raise InvalidInputError("detector must have a push(t_s, fx, fy) method")
        t_wall0 = time.monotonic()
        run = self.start_run(
            path[0],
            depth_m=depth_m,
            noise_std_n=noise_std_n,
            zero_offset_n=zero_offset_n,
            noise_seed=noise_seed,
            active_radius_m=active_radius_m,
            active_behind_m=active_behind_m,
        )
        t_insert = time.monotonic() - t_wall0
        n = len(path)
        force = np.zeros((n, 2))
        fz = np.zeros(n)
        gap = np.full(n, np.inf)
        dyn = np.zeros(n, dtype=np.int64)
        states = [""] * n
        zs = np.full(n, np.nan)
        contact_index = stop_index = None
        if progress is None:
            progress = sys.stderr.isatty()
        bar = _Progress(n, bool(progress), f"grains.testbed {self.material.name}")
        t_run0 = time.monotonic()
        k_end = n
        try:
            for k in range(n):
                fx, fy, fzk, g, touching, nd = run.advance(path[k, 0], path[k, 1])
                force[k] = (fx, fy)
                fz[k], gap[k], dyn[k] = fzk, g, nd
                if detector is not None:
                    decision = detector.push(k / SAMPLE_RATE_HZ, fx, fy)
                    state = str(getattr(decision, "state", ""))
                    states[k] = state
                    z = getattr(decision, "z", None)
                    if isinstance(z, int | float):
                        zs[k] = z
                    if state == "proximity" and stop_index is None:
                        stop_index = k
                if touching and contact_index is None:
                    contact_index = k
                bar.update(k + 1)
                if (stop_on_alarm and stop_index is not None) or (stop_on_contact and contact_index is not None):
                    k_end = k + 1
                    break
        finally:
            bar.close()
        wall = time.monotonic() - t_run0
        sl = slice(0, k_end)
        meta = {
            "material": self.material._spec(),
            "size_m": list(self.size_m),
            "fill_height_m": self.fill_height_m,
            "surface_height_m": run.surface_height_m,
            "seed": self.seed,
            "objects": [o._spec() for o in self.objects],
            "buried_after_settling": [o._spec() for o in self.buried_],
            "depth_m": float(depth_m),
            "noise_std_n": float(noise_std_n),
            "zero_offset_n": [float(v) for v in zero_offset_n],
            "noise_seed": int(noise_seed),
            "active_radius_m": run.active_radius_m,
            "probe_radius_m": PROBE_RADIUS_M,
            "sample_rate_hz": SAMPLE_RATE_HZ,
            "n_grains": self.n_grains_,
            "max_dynamic_grains": run.max_dynamic_grains,
            "physics_steps": run.steps,
            "insert_wall_s": t_insert,
            "run_wall_s": wall,
            "planned_path_xy_m": path.tolist() if n <= 20000 else None,
            "detector": type(detector).__name__ if detector is not None else None,
        }
        meta = json.loads(json.dumps(meta))  # plain JSON types: what save/load round-trips
        return ProbeLog(
            t_s=np.arange(k_end) / SAMPLE_RATE_HZ,
            xy_m=path[sl].copy(),
            force_xy_n=force[sl],
            force_z_n=fz[sl],
            gap_m=gap[sl],
            state=np.array(states[:k_end], dtype=str),
            z=zs[sl],
            dynamic_grains=dyn[sl],
            contact_index=contact_index,
            stop_index=stop_index,
            probe_radius_m=PROBE_RADIUS_M,
            meta=meta,
        )


def spiral_towards(
    start_xy_m: Sequence[float], end_xy_m: Sequence[float], *, duration_s: float | None = None, **spiral_kw: Any
) -> np.ndarray:
    """Spiral path positions from ``start_xy_m`` towards ``end_xy_m`` (``grains.SpiralTrajectory``
    with ``spiral_kw``, defaults CR 0.02, AV 0.01, MV 0.2), cut to ``duration_s``."""
    kw = {"circle_radius_m": 0.02, "advance_m": 0.01, "speed_fraction": 0.2, **spiral_kw}
    p = np.asarray(_grains.SpiralTrajectory(**kw).sample_positions(tuple(start_xy_m), tuple(end_xy_m)))
    if duration_s is not None:
        p = p[: max(1, int(math.ceil(duration_s * SAMPLE_RATE_HZ)))]
    return p


def _probe_worker_main() -> None:
    """A worker process of ``grains.calibrate(jobs=N)`` (``python -c``): argv[1] is the JSON job
    the calibration wrote (the bed's recipe from :meth:`GranularBed._probe_worker`, the depth,
    the stream's key, the files to read the path from and to write the stream to). Settles (or
    loads) the bed, probes one spiral and keeps its stream."""
    from grains.calibration import _keep_stream

    with open(sys.argv[1], encoding="utf-8") as f:
        job = json.load(f)
    recipe = dict(job["recipe"])
    recipe["material"] = Material(**recipe["material"])
    path = np.load(job["path"], allow_pickle=False)
    force = GranularBed(**recipe).run_probe(path, depth_m=float(job["depth_m"]), progress=False).force_xy_n
    _keep_stream(Path(job["out"]), force, job["key"])
