"""The paper's experiments on the test bed: detection trials, baselines, and studies over
materials, run in parallel and resumable.

A *trial* is one probe run in a settled bed (its seed: its packing) with a buried cylinder
(the paper's wooden cylinder: radius 2 cm, top 1 cm below the surface, fixed) dug into it
(:meth:`GranularBed.bury`), or the empty bed over the same path (a false-alarm control). The
probe spirals (CR 2 cm, AV 1 cm, MV* of the material's calibration) from ``start_gap_m``
before the cylinder's surface straight at it, with the calibrated
:class:`grains.ProximityDetector` (or the fixed-force baseline) on the virtual F/T sensor. The
arm's stop is the first alarm; the probe then runs on to contact or the end of the path, so the
same run also gives the outcome at any other threshold (:func:`outcome_at`). A *collision* is
contact before any alarm.

A *study* is a list of trials. :func:`run_study` runs them through a ``concurrent.futures``
executor — a process pool with one worker per core by default, or a Dask cluster given its
scheduler address — writes each trial's result (JSON) as it finishes, and skips the trials whose
result is already on disk, so an interrupted study resumes where it stopped.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import itertools
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import grains
from grains._errors import InvalidInputError
from grains.calibration import pattern_samples
from grains.plots import save_figure

__all__ = ["TrialSpec", "run_trial", "run_study", "material_trials", "make_executor", "summarize"]

#: The paper's wooden cylinder (stand-in): radius and burial depth of its top, m.
CYLINDER_RADIUS_M = 0.02
CYLINDER_TOP_DEPTH_M = 0.01
PROBE_DEPTH_M = 0.04
#: How far the path advances beyond the point where its front meets the cylinder, m.
PATH_OVERSHOOT_M = 0.01


@dataclass(frozen=True)
class TrialSpec:
    """One trial. Lengths in metres.

    ``trial_id`` names its result file. ``object_x_m`` / ``object_dy_m``: the cylinder's centre
    along the bed and its offset across from the bed's mid-line (the path runs along the mid-
    line). ``empty``: the same path with no cylinder (a false-alarm control). ``detector``:
    ``"grains"`` (the calibrated ProximityDetector) or ``"force"`` (the fixed threshold
    ``force_threshold_n``). ``speed_fraction``: None = the calibration's MV*; another value
    runs the detector at that MV with T from eq:T_equation and the calibration's z̄ (the paper's
    non-optimal-MV test). ``bed_size_m`` / ``fill_height_m``: None = the test bed's defaults;
    ``depth_m``: the probe tip's depth.
    """

    material: str
    seed: int = 0
    trial_id: str = ""
    object_x_m: float = 0.20
    object_dy_m: float = 0.0
    start_gap_m: float = 0.10
    empty: bool = False
    detector: str = "grains"
    force_threshold_n: float = 15.0
    speed_fraction: float | None = None
    bed_size_m: tuple[float, float, float] | None = None
    fill_height_m: float | None = None
    depth_m: float = PROBE_DEPTH_M

    def __post_init__(self) -> None:
        if self.bed_size_m is not None:
            object.__setattr__(self, "bed_size_m", tuple(float(v) for v in self.bed_size_m))
        if self.detector not in ("grains", "force"):
            raise InvalidInputError(f"detector must be 'grains' or 'force', got {self.detector!r}")
        for name in ("object_x_m", "start_gap_m", "force_threshold_n"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InvalidInputError(f"{name} must be > 0, got {v!r}")
        if self.speed_fraction is not None and not (0 < self.speed_fraction <= 1):
            raise InvalidInputError(f"speed_fraction must be in (0, 1], got {self.speed_fraction}")

    def name(self) -> str:
        return self.trial_id or (
            f"{self.material}-{'empty' if self.empty else 'object'}-{self.detector}-seed{self.seed}"
        )


def _detector_for(spec: TrialSpec, cal: grains.Calibration) -> tuple[Any, float, float]:
    """The detector, its speed fraction, and the threshold it alarms at."""
    mv = cal.speed_fraction if spec.speed_fraction is None else float(spec.speed_fraction)
    if spec.detector == "force":
        return grains.ForceThresholdDetector(threshold_n=spec.force_threshold_n), mv, spec.force_threshold_n
    if mv == cal.speed_fraction:
        return cal.detector(), mv, cal.threshold
    traj = dataclasses.replace(cal, speed_fraction=mv).trajectory()
    window = pattern_samples(traj.period_samples, cal.pattern_loops)
    det = cal.detector(periodicity=traj.period_samples, window=window, horizon=max(1, window // 2))
    return det, mv, cal.threshold


def _episodes(above: np.ndarray) -> int:
    """How many separate runs of True ``above`` holds (alarm episodes of a stream)."""
    a = np.asarray(above, dtype=bool)
    return int(a[0]) + int((a[1:] & ~a[:-1]).sum()) if len(a) else 0


def _records(values: np.ndarray, gap_m: np.ndarray) -> list[list[float | None]]:
    """The running-maximum records of ``values``: ``[index, value, gap]`` at each sample that
    exceeds every earlier one. The first sample where ``values >= t`` is the first record
    ``>= t``, so a stream's alarm for any threshold ``t`` follows from these alone."""
    v = np.asarray(values, dtype=float)
    out: list[list[float | None]] = []
    best = -np.inf
    for i in np.flatnonzero(~np.isnan(v) & (v > -np.inf)):
        if v[i] > best:
            best = v[i]
            g = float(gap_m[i])
            out.append([int(i), float(v[i]), g if math.isfinite(g) else None])
    return out


def outcome_at(result: dict[str, Any], threshold: float, *, signal: str = "z") -> dict[str, Any]:
    """What a trial's run does with another alarm threshold on the same run: ``signal`` ``"z"``
    (GRAINS at z̄ = ``threshold``) or ``"force"`` (the fixed force threshold, N). Returns
    ``{"stop_index", "sensing_range_m", "collided", "alarm"}``: the first sample at or over the
    threshold before contact (or the run's alarm that no z crossing explains, if earlier), ζ
    there (object runs), whether the probe reached the object
    first, and whether it alarmed at all (a false alarm in an empty run)."""
    from grains.testbed import PROBE_RADIUS_M

    recs = result[f"{signal}_records"]
    hit = next((r for r in recs if r[1] >= threshold), None)
    fixed = result.get("fixed_alarm") if signal == "z" else None
    if fixed is not None and (hit is None or fixed[0] < hit[0]):
        hit = [fixed[0], None, fixed[1]]
    empty = result["spec"]["empty"]
    contact = result["contact_index"]
    sr = None
    if hit is not None and not empty and hit[2] is not None:
        sr = hit[2] + PROBE_RADIUS_M
    return {
        "stop_index": None if hit is None else hit[0],
        "sensing_range_m": sr,
        "collided": hit is None and contact is not None,
        "alarm": hit is not None,
    }


def run_trial(
    spec: TrialSpec,
    calibration: grains.Calibration,
    *,
    out_dir: str | os.PathLike[str] | None = None,
    figure: bool = False,
    progress: bool | None = None,
) -> dict[str, Any]:
    """Runs one trial; returns its result (plain JSON types): ``sensing_range_m`` (ζ, None
    without a stop), ``collided``, ``false_alarm`` (an alarm in an empty bed), ``stop_index``,
    ``stop_t_s``, ``contact_index``, ``max_z``, ``gap_at_stop_m``, samples and wall times. With
    ``out_dir`` it also saves the run's ProbeLog, and with ``figure`` a Fig. 6-like PNG."""
    from grains.testbed import PROBE_RADIUS_M, BuriedCylinder, GranularBed

    calibration.check_compatible(material=spec.material)
    t0 = time.monotonic()
    bed_kw: dict[str, Any] = {"material": spec.material, "seed": spec.seed}
    if spec.bed_size_m is not None:
        bed_kw["size_m"] = spec.bed_size_m
    if spec.fill_height_m is not None:
        bed_kw["fill_height_m"] = spec.fill_height_m
    empty_bed = GranularBed(**bed_kw)
    sx, sy, _ = empty_bed.size_m
    y = 0.5 * sy
    cyl = BuriedCylinder(
        center_xy_m=(spec.object_x_m, y + spec.object_dy_m),
        radius_m=CYLINDER_RADIUS_M,
        top_depth_m=CYLINDER_TOP_DEPTH_M,
    )
    # The cylinder is dug into the settled packing (one settle per packing, shared by its
    # empty runs and its object positions), not settled around.
    bed = empty_bed if spec.empty else empty_bed.bury(cyl)
    detector, mv, threshold = _detector_for(spec, calibration)
    cr = calibration.circle_radius_m
    # The spiral starts on the near side of its first circle; its front is 2 CR ahead.
    x_start = spec.object_x_m - CYLINDER_RADIUS_M - spec.start_gap_m - 2 * cr
    if x_start < 0.02:
        raise InvalidInputError(
            f"start_gap_m {spec.start_gap_m} puts the start of the spiral at x = {x_start:.3f} m, outside the bed"
        )
    traj = dataclasses.replace(calibration, speed_fraction=mv).trajectory()
    # The spiral's front reaches the cylinder's near surface after start_gap of advance; the
    # path goes 1 cm further so an undetected cylinder is hit. An empty run takes the same path.
    x_end = x_start + spec.start_gap_m + PATH_OVERSHOOT_M
    path = np.asarray(traj.sample_positions((x_start, y), (x_end, y)))
    # The probe runs on past the alarm to contact or the end of the path: the detector is
    # deterministic and the alarm does not act on the physics before it, so the stop the arm
    # would make is the first alarm, and the rest of the run gives the outcome at any other
    # threshold (z or force) from the same run.
    log = bed.run_probe(path, depth_m=spec.depth_m, detector=detector, stop_on_alarm=False, progress=progress)
    wall = time.monotonic() - t0
    z = np.asarray(log.z)
    contact = log.contact_index
    first = log.stop_index
    stop = first if first is not None and (contact is None or first < contact) else None
    end = len(log) if contact is None else contact
    gap = np.asarray(log.gap_m)
    fmag = np.asarray(log.force_magnitude_n)
    zz = np.where(np.isnan(z), -np.inf, z)  # NaN: not scored yet; +inf is a score (and alarms)
    # An alarm that no z crossing explains (the detector's hard force limit, a sample no model
    # covered) stops the probe at any z̄: kept apart from the z records.
    fixed = None if stop is None or zz[stop] >= threshold else [int(stop), float(gap[stop])]
    result: dict[str, Any] = {
        "trial": spec.name(),
        "spec": dataclasses.asdict(spec),
        "speed_fraction": mv,
        "threshold": threshold,
        "sensing_range_m": None if stop is None or spec.empty else float(gap[stop] + PROBE_RADIUS_M),
        "collided": contact is not None and stop is None,
        "false_alarm": bool(spec.empty and stop is not None),
        "stop_index": stop,
        "stop_t_s": None if stop is None else float(log.t_s[stop]),
        "contact_index": contact,
        "gap_at_stop_m": None if stop is None or not np.isfinite(gap[stop]) else float(gap[stop]),
        "alarm_episodes": _episodes(zz[:end] >= threshold),
        "scored_samples": int((~np.isnan(z[:end])).sum()),
        "max_z": float(zz[:end].max()) if (~np.isnan(z[:end])).any() else None,
        "fixed_alarm": fixed,
        "max_force_n": float(fmag[:end].max()) if end else 0.0,
        "z_records": _records(zz[:end], gap[:end]),
        "force_records": _records(fmag[:end], gap[:end]),
        "samples": len(log),
        "planned_samples": int(len(path)),
        "wall_s": wall,
        "run_wall_s": float(log.meta["run_wall_s"]),
        "software_version": grains.__version__,
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        log_path = out / f"{spec.name()}.npz"
        log.save(log_path)
        result["log"] = str(log_path)
        if figure:
            from grains.replay import plot_run, replay

            det2, _, _ = _detector_for(spec, calibration)
            rr = replay(log.t_s, log.force_n, det2)
            sr = log.sensing_range_m
            title = (
                f"GRAINS on the test bed ({spec.material}, MV {mv:g}, z̄ = {threshold:.2f}): "
                + (f"stop with ζ = {100 * sr:.1f} cm" if sr is not None else "no stop")
                + (", collided" if log.collided else "")
            )
            if spec.detector == "force":
                rr.threshold = float("nan")
            png = plot_run(
                log,
                rr,
                out / f"{spec.name()}.png",
                window=getattr(det2, "window", None),
                horizon=getattr(det2, "horizon", None),
                stride=getattr(det2, "stride", None),
                force_threshold_n=spec.force_threshold_n,
                title=title,
            )
            result["figure"] = str(png)
    return json.loads(json.dumps(result))  # plain JSON types: what is stored is what is returned


# -- studies ----------------------------------------------------------------------------------


def material_trials(
    material: str,
    *,
    n: int = 20,
    packings: int | None = None,
    n_empty: int | None = None,
    start_gap_m: float = 0.10,
    seed0: int = 1000,
    speed_fraction: float | None = None,
    tag: str = "",
) -> list[TrialSpec]:
    """``n`` trials in ``material`` with seeded variation: the bed packing (``packings``
    seeds, default one per trial; trial ``i`` uses packing ``i % packings``) and the
    cylinder's position (±1 cm along and across the path, drawn per trial); and ``n_empty``
    (default ``n``) empty-bed runs of the same paths on the same packings (false-alarm
    controls). A study with ``tag`` and the same ``seed0`` repeats the same packings and
    positions (the non-optimal-MV trials)."""
    packings = n if packings is None else packings
    n_empty = n if n_empty is None else n_empty
    for name, v in (("n", n), ("packings", packings)):
        if not (isinstance(v, int) and v >= 1):
            raise InvalidInputError(f"{name} must be an integer >= 1, got {v!r}")
    if not (isinstance(n_empty, int) and 0 <= n_empty <= n):
        raise InvalidInputError(f"n_empty must be an integer in [0, n = {n}], got {n_empty!r}")
    rng = np.random.default_rng(seed0)
    out = []
    for i in range(n):
        dx, dy = rng.uniform(-0.01, 0.01, size=2)
        base = f"{material}{tag}-{i:02d}"
        common: dict[str, Any] = dict(
            material=material, seed=seed0 + i % packings, start_gap_m=start_gap_m, speed_fraction=speed_fraction
        )
        out.append(TrialSpec(trial_id=f"{base}-object", object_x_m=0.20 + dx, object_dy_m=dy, **common))
        if i < n_empty:
            out.append(TrialSpec(trial_id=f"{base}-empty", object_x_m=0.20 + dx, empty=True, **common))
    return out


def _job(spec_dict: dict[str, Any], calibration_toml: str, log_dir: str | None = None) -> dict[str, Any]:
    """What a worker runs (module-level, picklable; the calibration travels as its file text)."""
    spec = TrialSpec(**spec_dict)
    cal = grains.Calibration.from_toml(calibration_toml, where=f"calibration of {spec.material}")
    return run_trial(spec, cal, out_dir=log_dir, progress=False)


def _verdict(res: dict[str, Any]) -> str:
    """One trial's outcome in words."""
    if res["spec"]["empty"]:
        return "no alarm" if res["stop_index"] is None else f"false alarm at {res['stop_t_s']:.1f} s"
    if res["collided"]:
        return "collided"
    zeta = res["sensing_range_m"]
    return f"stop, ζ = {100 * zeta:.1f} cm" if zeta is not None else "no stop"


def make_executor(workers: int | None = None, scheduler: str | None = None) -> tuple[cf.Executor, Callable[[], None]]:
    """A ``concurrent.futures`` executor and its closer: a process pool of ``workers``
    (default: one per core), or, given a Dask ``scheduler`` address (``tcp://host:8786``), that
    cluster's executor (needs ``dask.distributed``)."""
    if scheduler:
        try:
            from dask.distributed import Client
        except ImportError:
            raise InvalidInputError("--scheduler needs dask.distributed: pip install 'dask[distributed]'") from None
        client = Client(scheduler)
        ex = client.get_executor(pure=False)
        return ex, client.close
    n = workers or os.cpu_count() or 1
    if n < 1:
        raise InvalidInputError(f"workers must be >= 1, got {workers}")
    ex = cf.ProcessPoolExecutor(max_workers=n)
    return ex, lambda: ex.shutdown(wait=True, cancel_futures=True)


def run_study(
    trials: Sequence[TrialSpec],
    calibrations: dict[str, grains.Calibration],
    out_dir: str | os.PathLike[str],
    *,
    executor: cf.Executor | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool | None = None,
    log_dir: str | os.PathLike[str] | None = None,
    on_result: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Runs ``trials`` in parallel; each result is written to ``out_dir/<trial>.json`` as it
    finishes. Trials whose file exists are not run again (their stored result is returned).
    With ``log_dir`` (a folder the workers can write to) each run's ProbeLog is saved there.
    Returns the results in the order of ``trials``."""
    names = [t.name() for t in trials]
    if len(set(names)) != len(names):
        raise InvalidInputError("trial names must be unique")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict[str, Any]] = {}
    todo = []
    for t in trials:
        f = out / f"{t.name()}.json"
        if f.exists():
            try:
                stored = json.loads(f.read_text())
            except (OSError, ValueError):
                stored = None  # a damaged result is run again
            # A result of another spec of the same name, or from before the runs kept their
            # records, is stale: run again.
            if stored is not None and stored.get("spec") == json.loads(json.dumps(dataclasses.asdict(t))):
                if "z_records" in stored:
                    results[t.name()] = stored
                    continue
        if t.material not in calibrations:
            raise InvalidInputError(f"no calibration given for material {t.material!r}")
        todo.append(t)
    if progress is None:
        progress = sys.stderr.isatty()
    print(f"{len(trials)} trials: {len(results)} done before, {len(todo)} to run", file=sys.stderr)
    if todo:
        close: Callable[[], None] = lambda: None  # noqa: E731
        if executor is None:
            executor, close = make_executor(workers, scheduler)
        t0 = time.monotonic()
        try:
            futures = {
                executor.submit(
                    _job,
                    dataclasses.asdict(t),
                    calibrations[t.material].to_toml(),
                    None if log_dir is None else str(log_dir),
                ): t
                for t in todo
            }
            for k, fut in enumerate(cf.as_completed(futures), 1):
                t = futures[fut]
                res = fut.result()
                tmp = out / f".{t.name()}.json.tmp"
                tmp.write_text(json.dumps(res, indent=1))
                os.replace(tmp, out / f"{t.name()}.json")
                results[t.name()] = res
                if on_result is not None:
                    on_result(res)
                elapsed = time.monotonic() - t0
                print(f"[{k}/{len(todo)}] {t.name()}: {_verdict(res)}, {elapsed:.0f} s elapsed", file=sys.stderr)
        finally:
            close()
    return [results[n] for n in names]


def _group(material: str, speed_fraction: float, threshold: float, detector: str) -> dict[str, Any]:
    return {
        "material": material,
        "speed_fraction": speed_fraction,
        "threshold": threshold,
        "detector": detector,
        "zeta_m": [],
        "stop_t_s": [],
        "trials": 0,
        "collisions": 0,
        "no_stop": 0,
        "empty_runs": 0,
        "false_alarms": 0,
        "empty_scored_s": 0.0,
        "empty_alarm_episodes": 0,
    }


def summarize(
    results: Iterable[dict[str, Any]],
    *,
    force_thresholds: Sequence[float] = (),
    baseline_materials: Sequence[str] = ("sand",),
) -> dict[str, dict[str, Any]]:
    """Per material (and speed fraction): ζ of every object trial, collisions (the probe
    reached the cylinder before any alarm), runs without a stop, and false alarms in the empty
    runs. With ``force_thresholds`` (N), also the fixed-force baseline on the same runs in
    ``baseline_materials``: groups ``"<material>@force<F>N"``."""
    results = list(results)
    groups: dict[str, dict[str, Any]] = {}
    force_thresholds = list(dict.fromkeys(float(f"{float(f):g}") for f in force_thresholds))  # one group each

    def add(g: dict[str, Any], r: dict[str, Any], o: dict[str, Any]) -> None:
        fs = 62.5
        if r["spec"]["empty"]:
            g["empty_runs"] += 1
            g["false_alarms"] += int(o["alarm"])
            g["empty_scored_s"] += r.get("scored_samples", r["samples"]) / fs
            if g["detector"] == "grains":
                g["empty_alarm_episodes"] += r.get("alarm_episodes", int(o["alarm"]))
            return
        g["trials"] += 1
        g["collisions"] += int(o["collided"])
        if o["sensing_range_m"] is not None:
            g["zeta_m"].append(o["sensing_range_m"])
            g["stop_t_s"].append(o["stop_index"] / fs)
        elif not o["collided"]:
            g["no_stop"] += 1

    for r in results:
        spec = r["spec"]
        key = spec["material"] + ("" if spec.get("speed_fraction") is None else f"@MV{r['speed_fraction']:g}")
        if spec["detector"] == "force":
            key += f"@force{spec['force_threshold_n']:g}N-own-run"
        g = groups.setdefault(key, _group(spec["material"], r["speed_fraction"], r["threshold"], spec["detector"]))
        stored = {
            "stop_index": r["stop_index"],
            "sensing_range_m": r["sensing_range_m"],
            "collided": r["collided"],
            "alarm": r["stop_index"] is not None,
        }
        add(g, r, stored)
        at_mv_star = spec["detector"] == "grains" and spec.get("speed_fraction") is None
        if at_mv_star and spec["material"] in baseline_materials:
            for f in force_thresholds:
                if "force_records" not in r:
                    continue
                k = f"{spec['material']}@force{f:g}N"
                gf = groups.setdefault(k, _group(spec["material"], r["speed_fraction"], float(f), "force"))
                add(gf, r, outcome_at(r, f, signal="force"))
    for g in groups.values():
        z = np.asarray(g["zeta_m"])
        g["zeta_median_m"] = float(np.median(z)) if len(z) else None
    return groups


def tuned_force_threshold(results: Iterable[dict[str, Any]], material: str) -> float | None:
    """The fixed force threshold tuned on ``material``: 1.1 × the largest force of its empty
    runs (the smallest threshold with a margin that raises no alarm in them); None without
    empty runs there."""
    forces = [r["max_force_n"] for r in results if r["spec"]["material"] == material and r["spec"]["empty"]]
    return round(1.1 * max(forces), 3) if forces else None


# -- the paper's studies ------------------------------------------------------------------------


@dataclass(frozen=True)
class Profile:
    """How big a study is. ``full``: the paper's 20 trials per material on 10 packings (two
    cylinder positions each), 5 empty runs per material, 10 trials of cat litter at the
    non-optimal MV 0.5, a 10 cm approach. ``quick``: a smoke run for CI (one trial and one
    empty run in sand, 6 cm approach)."""

    trials: int
    start_gap_m: float
    materials: tuple[str, ...]
    packings: int
    empty_runs: int
    off_optimal_trials: int = 0

    @classmethod
    def named(cls, quick: bool) -> Profile:
        if quick:
            return cls(trials=1, start_gap_m=0.06, materials=("sand",), packings=1, empty_runs=1, off_optimal_trials=1)
        return cls(
            trials=20,
            start_gap_m=0.10,
            materials=("sand", "cat_litter", "cassia_seed", "soybean"),
            packings=10,
            empty_runs=5,
            off_optimal_trials=10,
        )

    def with_trials(self, trials: int) -> Profile:
        """This profile with ``trials`` trials per material; packings, empty runs and the
        non-optimal-MV trials are capped at ``trials``."""
        if not (isinstance(trials, int) and trials >= 1):
            raise InvalidInputError(f"trials must be an integer >= 1, got {trials!r}")
        return dataclasses.replace(
            self,
            trials=trials,
            packings=min(self.packings, trials),
            empty_runs=min(self.empty_runs, trials),
            off_optimal_trials=min(self.off_optimal_trials, trials),
        )


def study_trials(profile: Profile, *, tune_on: str | None = None) -> list[TrialSpec]:
    """The trials of the paper's experiments for ``profile``: per material ``trials`` object
    runs on ``packings`` packings and ``empty_runs`` empty runs; in cat litter also the first
    ``off_optimal_trials`` of them at the non-optimal MV = 0.5. The fixed-force baselines need no runs of their
    own (:func:`summarize` applies them to the same runs); the threshold tuned on ``tune_on``
    comes from that material's empty runs, added here if it is not in the profile."""
    per: list[list[TrialSpec]] = []
    kw: dict[str, Any] = dict(n=profile.trials, packings=profile.packings, start_gap_m=profile.start_gap_m)
    for m in profile.materials:
        per.append(material_trials(m, n_empty=profile.empty_runs, **kw))
        if m == "cat_litter" and profile.off_optimal_trials:
            off = {**kw, "n": profile.off_optimal_trials, "packings": min(profile.packings, profile.off_optimal_trials)}
            per.append(material_trials(m, n_empty=0, speed_fraction=0.5, tag="-mv0.5", **off))
    if tune_on and tune_on not in profile.materials:
        per.append([t for t in material_trials(tune_on, n_empty=profile.empty_runs, **kw) if t.empty])
    # Round robin over the materials, so that a study cut short has some of each; a
    # packing's trials come together (its settled bed is cached once).
    return [t for batch in itertools.zip_longest(*per) for t in batch if t is not None]


def threshold_sweep(
    results: Iterable[dict[str, Any]], factors: Sequence[float] = tuple(np.round(np.arange(0.8, 2.01, 0.1), 2))
) -> dict[str, list[dict[str, Any]]]:
    """The GRAINS trials of each group (material, MV) again at thresholds ``factor × z̄``, from
    the same runs (:func:`outcome_at`): per factor the median and quartiles of ζ, collisions,
    runs without a stop and false alarms in the empty runs."""
    by: dict[str, list[dict[str, Any]]] = {}
    for r in results:
        spec = r["spec"]
        if spec["detector"] != "grains" or "z_records" not in r:
            continue
        key = spec["material"] + ("" if spec.get("speed_fraction") is None else f"@MV{r['speed_fraction']:g}")
        by.setdefault(key, []).append(r)
    out: dict[str, list[dict[str, Any]]] = {}
    for key, rs in by.items():
        rows = []
        for f in factors:
            zeta, coll, nostop, fa, ne = [], 0, 0, 0, 0
            for r in rs:
                o = outcome_at(r, float(f) * r["threshold"])
                if r["spec"]["empty"]:
                    ne += 1
                    fa += int(o["alarm"])
                elif o["sensing_range_m"] is not None:
                    zeta.append(o["sensing_range_m"])
                elif o["collided"]:
                    coll += 1
                else:
                    nostop += 1
            q = np.percentile(zeta, [25, 50, 75]).tolist() if zeta else [None, None, None]
            rows.append(
                {
                    "factor": float(f),
                    "threshold": float(f) * rs[0]["threshold"],
                    "trials": sum(1 for r in rs if not r["spec"]["empty"]),
                    "zeta_q25_m": q[0],
                    "zeta_median_m": q[1],
                    "zeta_q75_m": q[2],
                    "collisions": coll,
                    "no_stop": nostop,
                    "empty_runs": ne,
                    "false_alarms": fa,
                }
            )
        out[key] = rows
    return out


def plot_threshold_sweep(sweep: dict[str, list[dict[str, Any]]], path: str | os.PathLike[str]) -> Path:
    """ζ (median and quartiles), collisions and false alarms against the threshold factor
    (threshold / calibrated z̄), one column per group."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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


def plot_zeta_boxplot(groups: dict[str, dict[str, Any]], path: str | os.PathLike[str]) -> Path:
    """Box plot of ζ per material (and non-optimal MV), like the paper's Fig. 7(a); collisions
    and false alarms are counted under each box."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    paper = [(i, PAPER_MEDIAN_ZETA_CM[k]) for i, k in enumerate(keys, 1) if k in PAPER_MEDIAN_ZETA_CM]
    if paper:
        ax.scatter(*zip(*paper, strict=True), marker="D", s=40, color="tab:red", zorder=4, label="paper's median")
        ax.legend(fontsize=8, loc="upper right")
    ax.set_ylabel("sensing range ζ (cm)")
    ax.set_title("GRAINS on the test bed: proximity sensing range per material")
    ax.set_ylim(bottom=0)
    return save_figure(fig, path, dpi=120)


def write_summary(
    results: list[dict[str, Any]],
    calibrations: dict[str, grains.Calibration],
    path: str | os.PathLike[str],
    *,
    force_thresholds: Sequence[float] = (),
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Writes the numbers of a study as JSON: per material the calibration (D and the sweep),
    the ζ of every trial, collisions and false alarms (and the force baselines at
    ``force_thresholds``); ``extra`` is stored as it is."""
    groups = summarize(results, force_thresholds=force_thresholds)
    doc = {
        "software_version": grains.__version__,
        "calibrations": {m: c._content() for m, c in calibrations.items()},
        "force_thresholds_n": [float(f) for f in force_thresholds],
        **(extra or {}),
        "groups": groups,
        "threshold_sweep": threshold_sweep(results),
        "trials": results,
    }
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(doc, indent=1))
    return doc


def format_groups(groups: dict[str, dict[str, Any]]) -> str:
    """The study's table as text."""
    lines = [f"{'group':<28} {'z̄':>6} {'trials':>6} {'median ζ':>9} {'collided':>8} {'no stop':>7} {'false al.':>9}"]
    for k, g in groups.items():
        med = "-" if g["zeta_median_m"] is None else f"{100 * g['zeta_median_m']:.1f} cm"
        fa = f"{g['false_alarms']}/{g['empty_runs']}" if g["empty_runs"] else "-"
        lines.append(
            f"{k:<28} {g['threshold']:>6.2f} {g['trials']:>6} {med:>9} {g['collisions']:>8} {g['no_stop']:>7} {fa:>9}"
        )
    return "\n".join(lines)


def groups_markdown(groups: dict[str, dict[str, Any]]) -> str:
    """The study's table as Markdown (for the results page): per group the threshold (z̄, or
    N for the force baselines), trials, ζ (median and quartiles), collisions, runs without a
    stop, the median time of the stops, and false alarms in the empty runs (runs with one, and
    separate crossings of z̄ per hour of scored probing)."""
    lines = [
        "| group | threshold | trials | ζ median (quartiles) | collisions | no stop | stop time, median | "
        "false alarms (empty runs) | crossings of z̄ per hour (empty runs) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for k, g in groups.items():
        z = np.asarray(g["zeta_m"]) * 100
        zeta = "–" if not len(z) else f"{np.median(z):.1f} cm ({np.percentile(z, 25):.1f}–{np.percentile(z, 75):.1f})"
        thr = f"{g['threshold']:g} N" if g["detector"] == "force" else f"z̄ = {g['threshold']:.2f}"
        st = f"{np.median(g['stop_t_s']):.1f} s" if g["stop_t_s"] else "–"
        if g["empty_runs"]:
            fa = f"{g['false_alarms']}/{g['empty_runs']}"
            hours = g["empty_scored_s"] / 3600
            rate = f"{g['empty_alarm_episodes'] / hours:.0f}" if hours > 0 and g["detector"] == "grains" else "–"
        else:
            fa = rate = "–"
        name = k.replace("@", " ")
        lines.append(
            f"| {name} | {thr} | {g['trials']} | {zeta} | {g['collisions']} | {g['no_stop']} | {st} | {fa} | {rate} |"
        )
    return "\n".join(lines)


# -- the results page ---------------------------------------------------------------------------

#: The paper's reported medians of ζ (cm) and its calibrations D = {MV*, T*, z̄} where given.
PAPER_MEDIAN_ZETA_CM = {"sand": 4.2, "cat_litter": 4.5, "cassia_seed": 2.7, "soybean": 1.3}
PAPER_SAND_D = {"speed_fraction": 0.2, "period_samples": 439, "threshold": 3.9}
PAPER_SAND_TABLE1 = {
    0.2: (0.9191, 3.9),
    0.3: (1.3739, 7.0),
    0.4: (1.4695, 8.7),
    0.5: (1.2284, 4.2),
    0.6: (1.9801, 12.4),
    0.7: (1.2498, 4.3),
}


def _calibration_table(doc: dict[str, Any]) -> str:
    lines = ["| material | MV_i | T_i | RMSE | max z | paper (sand): RMSE, max z |", "|---|---|---|---|---|---|"]
    for m, c in doc["calibrations"].items():
        for row in c["sweep"]:
            b = "**" if row["best"] else ""
            paper = PAPER_SAND_TABLE1.get(round(row["speed_fraction"], 1)) if m == "sand" else None
            p = "" if paper is None else f"{paper[0]:.4f}, {paper[1]:.1f}"
            lines.append(
                f"| {m} | {b}{row['speed_fraction']:g}{b} | {row['period_samples']:.0f} | {b}{row['rmse']:.3f}{b} "
                f"| {row['max_z']:.2f} | {p} |"
            )
    return "\n".join(lines)


def _paper_table(doc: dict[str, Any]) -> str:
    lines = [
        "| material | D = {MV*, T*, z̄} here | median ζ here | median ζ, paper | collisions here | false alarms here |",
        "|---|---|---|---|---|---|",
    ]
    for m, c in doc["calibrations"].items():
        d = c["calibration"]
        g = doc["groups"].get(m)
        if g is None:
            continue
        med = "–" if g["zeta_median_m"] is None else f"{100 * g['zeta_median_m']:.1f} cm"
        fa = f"{g['false_alarms']}/{g['empty_runs']}" if g["empty_runs"] else "–"
        lines.append(
            f"| {m} | {{{d['speed_fraction']:g}, {d['period_samples']:.0f}, {d['threshold']:.2f}}} | {med} "
            f"| ≈ {PAPER_MEDIAN_ZETA_CM.get(m, float('nan')):g} cm | {g['collisions']}/{g['trials']} | {fa} |"
        )
    return "\n".join(lines)


def _sweep_table(doc: dict[str, Any], factors: Sequence[float] = (1.0, 1.2, 1.5, 2.0)) -> str:
    head = " | ".join(f"× {f:g}" for f in factors)
    lines = [f"| group (ζ median / collisions / false alarms) | {head} |", "|---" * (len(factors) + 1) + "|"]
    for k, rows in doc["threshold_sweep"].items():
        cells = []
        for f in factors:
            row = next((r for r in rows if abs(r["factor"] - f) < 1e-9), None)
            if row is None:
                cells.append("–")
                continue
            med = "–" if row["zeta_median_m"] is None else f"{100 * row['zeta_median_m']:.1f} cm"
            fa = f"{row['false_alarms']}/{row['empty_runs']}" if row["empty_runs"] else "–"
            cells.append(f"{med} / {row['collisions']}/{row['trials']} / {fa}")
        lines.append(f"| {k.replace('@', ' ')} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


RESULTS_TABLES: dict[str, Callable[[dict[str, Any]], str]] = {
    "groups": lambda doc: groups_markdown(doc["groups"]),
    "paper": _paper_table,
    "calibration": _calibration_table,
    "sweep": _sweep_table,
}


def fill_results_page(text: str, doc: dict[str, Any]) -> str:
    """``text`` (Markdown) with each region between ``<!-- table:NAME -->`` and
    ``<!-- /table -->`` replaced by that table made from ``doc`` (a study's summary.json):
    ``groups``, ``paper``, ``calibration``, ``sweep``. A page is up to date when this returns
    it unchanged."""
    import re

    def repl(m: re.Match[str]) -> str:
        name = m.group(1)
        if name not in RESULTS_TABLES:
            raise InvalidInputError(f"unknown table {name!r}; known: {', '.join(RESULTS_TABLES)}")
        return f"<!-- table:{name} -->\n{RESULTS_TABLES[name](doc)}\n<!-- /table -->"

    return re.sub(r"<!-- table:(\w+) -->\n.*?<!-- /table -->", repl, text, flags=re.S)


def _main(argv: Sequence[str] | None = None) -> int:
    """``python -m grains.experiments PAGE.md [SUMMARY.json]``: fills the tables of a results
    page from a study's summary (default: ``results/summary.json`` beside the page)."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m grains.experiments", description=_main.__doc__)
    p.add_argument("page", help="the Markdown page with <!-- table:NAME --> ... <!-- /table --> regions")
    p.add_argument("summary", nargs="?", help="summary.json of the study (default: results/summary.json beside it)")
    a = p.parse_args(argv)
    page = Path(a.page)
    summary = Path(a.summary) if a.summary else page.parent / "results" / "summary.json"
    text = page.read_text(encoding="utf-8")
    new = fill_results_page(text, json.loads(summary.read_text(encoding="utf-8")))
    page.write_text(new, encoding="utf-8")
    print(f"{page}: {'updated' if new != text else 'already up to date'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
