"""The paper's experiments on the test bed: detection trials, baselines, and studies over
materials, run in parallel and resumable.

A *trial* is one probe run in a fresh bed (its own seed: its own packing) with a buried
cylinder (the paper's wooden cylinder: radius 2 cm, top 1 cm below the surface, fixed), or an
empty bed over the same path (a false-alarm control). The probe spirals (CR 2 cm, AV 1 cm, MV*
of the material's calibration) from ``start_gap_m`` before the cylinder's surface straight at
it, with the calibrated :class:`grains.ProximityDetector` (or the fixed-force baseline) on the
virtual F/T sensor, and stops at the alarm; a run ends at contact (a collision) or at the end
of the path.

A *study* is a list of trials. :func:`run_study` runs them through a ``concurrent.futures``
executor — a process pool with one worker per core by default, or a Dask cluster given its
scheduler address — writes each trial's result (JSON) as it finishes, and skips the trials whose
result is already on disk, so an interrupted study resumes where it stopped.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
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
    from grains.testbed import BuriedCylinder, GranularBed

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
    bed = empty_bed if spec.empty else GranularBed(**bed_kw, objects=[cyl])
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
    log = bed.run_probe(path, depth_m=spec.depth_m, detector=detector, progress=progress)
    wall = time.monotonic() - t0
    z = np.asarray(log.z)
    stop = log.stop_index
    result: dict[str, Any] = {
        "trial": spec.name(),
        "spec": dataclasses.asdict(spec),
        "speed_fraction": mv,
        "threshold": threshold,
        "sensing_range_m": log.sensing_range_m,
        "collided": bool(log.collided),
        "false_alarm": bool(spec.empty and stop is not None),
        "stop_index": stop,
        "stop_t_s": None if stop is None else float(log.t_s[stop]),
        "contact_index": log.contact_index,
        "gap_at_stop_m": None if stop is None or not np.isfinite(log.gap_m[stop]) else float(log.gap_m[stop]),
        "max_z": float(np.nanmax(z)) if np.isfinite(z).any() else None,
        "max_force_n": float(log.force_magnitude_n.max()),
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
    start_gap_m: float = 0.10,
    seed0: int = 1000,
    empty: bool = True,
    speed_fraction: float | None = None,
    tag: str = "",
) -> list[TrialSpec]:
    """``n`` trials in ``material`` with seeded variation — bed packing (the seed) and the
    cylinder's position (±1 cm along and across the path) — and, with ``empty``, ``n`` empty-bed
    runs of the same paths (false-alarm controls)."""
    rng = np.random.default_rng(seed0)
    out = []
    for i in range(n):
        dx, dy = rng.uniform(-0.01, 0.01, size=2)
        seed = seed0 + i
        base = f"{material}{tag}-{i:02d}"
        common = dict(material=material, seed=seed, start_gap_m=start_gap_m, speed_fraction=speed_fraction)
        out.append(TrialSpec(trial_id=f"{base}-object", object_x_m=0.20 + dx, object_dy_m=dy, **common))
        if empty:
            out.append(TrialSpec(trial_id=f"{base}-empty", object_x_m=0.20 + dx, empty=True, **common))
    return out


def _job(spec_dict: dict[str, Any], calibration_toml: str, log_dir: str | None = None) -> dict[str, Any]:
    """What a worker runs (module-level, picklable; the calibration travels as its file text)."""
    spec = TrialSpec(**spec_dict)
    cal = grains.Calibration.from_toml(calibration_toml, where=f"calibration of {spec.material}")
    return run_trial(spec, cal, out_dir=log_dir, progress=False)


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
                results[t.name()] = json.loads(f.read_text())
                continue
            except (OSError, ValueError):
                pass  # a damaged result is run again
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
                zeta = res["sensing_range_m"]
                print(
                    f"[{k}/{len(todo)}] {t.name()}: "
                    + ("collided" if res["collided"] else f"ζ = {100 * zeta:.1f} cm" if zeta is not None else "no stop")
                    + (" (false alarm)" if res["false_alarm"] else "")
                    + f", {time.monotonic() - t0:.0f} s elapsed",
                    file=sys.stderr,
                )
        finally:
            close()
    return [results[n] for n in names]


def summarize(results: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Per material (and speed fraction): ζ of every object trial, collisions, stops, and
    false alarms in the empty runs."""
    groups: dict[str, dict[str, Any]] = {}
    for r in results:
        spec = r["spec"]
        key = spec["material"] + ("" if spec.get("speed_fraction") is None else f"@MV{r['speed_fraction']:g}")
        if spec["detector"] == "force":
            key += f"@force{spec['force_threshold_n']:g}N"
        g = groups.setdefault(
            key,
            {
                "material": spec["material"],
                "speed_fraction": r["speed_fraction"],
                "threshold": r["threshold"],
                "detector": spec["detector"],
                "zeta_m": [],
                "trials": 0,
                "collisions": 0,
                "no_stop": 0,
                "empty_runs": 0,
                "false_alarms": 0,
            },
        )
        if spec["empty"]:
            g["empty_runs"] += 1
            g["false_alarms"] += int(r["false_alarm"])
            continue
        g["trials"] += 1
        g["collisions"] += int(r["collided"])
        if r["sensing_range_m"] is not None:
            g["zeta_m"].append(r["sensing_range_m"])
        elif not r["collided"]:
            g["no_stop"] += 1
    for g in groups.values():
        z = np.asarray(g["zeta_m"])
        g["zeta_median_m"] = float(np.median(z)) if len(z) else None
    return groups


# -- the paper's studies ------------------------------------------------------------------------


@dataclass(frozen=True)
class Profile:
    """How big a study is: ``full`` is the paper's (20 trials per material, 10 cm approach);
    ``quick`` is a smoke run for CI (one trial and one empty run in sand, 6 cm approach)."""

    trials: int
    start_gap_m: float
    materials: tuple[str, ...]

    @classmethod
    def named(cls, quick: bool) -> Profile:
        if quick:
            return cls(trials=1, start_gap_m=0.06, materials=("sand",))
        return cls(trials=20, start_gap_m=0.10, materials=("sand", "cat_litter", "cassia_seed", "soybean"))


def study_trials(profile: Profile, *, tuned_force_n: float | None = None) -> list[TrialSpec]:
    """The trials of the paper's experiments for ``profile``: per material ``trials`` object
    runs and as many empty runs; in cat litter also at the non-optimal MV = 0.5; in sand the
    fixed-force baselines (15 N, and ``tuned_force_n`` if given) on the first trial's bed."""
    out: list[TrialSpec] = []
    for m in profile.materials:
        out += material_trials(m, n=profile.trials, start_gap_m=profile.start_gap_m)
        if m == "cat_litter":
            out += material_trials(
                m, n=profile.trials, start_gap_m=profile.start_gap_m, speed_fraction=0.5, tag="-mv0.5"
            )
    if "sand" in profile.materials:
        first = next(t for t in out if t.material == "sand" and not t.empty)
        thresholds = [15.0] + ([tuned_force_n] if tuned_force_n else [])
        for f in thresholds:
            out.append(
                dataclasses.replace(first, trial_id=f"sand-baseline-{f:.3g}N", detector="force", force_threshold_n=f)
            )
    return out


def plot_zeta_boxplot(groups: dict[str, dict[str, Any]], path: str | os.PathLike[str]) -> Path:
    """Box plot of ζ per material (and non-optimal MV), like the paper's Fig. 7(a); collisions
    and false alarms are counted under each box."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k, g in groups.items() if g["detector"] == "grains" and g["trials"]]
    fig, ax = plt.subplots(figsize=(1.8 * max(3, len(keys)) + 1, 4.5), constrained_layout=True)
    data = [np.asarray(groups[k]["zeta_m"]) * 100 for k in keys]
    ax.boxplot([d if len(d) else [np.nan] for d in data], tick_labels=[k.replace("@", "\n") for k in keys])
    for i, k in enumerate(keys, 1):
        g = groups[k]
        ax.scatter(np.full(len(data[i - 1]), i), data[i - 1], s=10, color="tab:blue", alpha=0.6, zorder=3)
        ax.annotate(
            f"{g['collisions']}/{g['trials']} collided\n{g['false_alarms']}/{g['empty_runs']} false alarms",
            (i, 0),
            xytext=(0, -38),
            textcoords="offset points",
            ha="center",
            fontsize=7,
            annotation_clip=False,
        )
    ax.set_ylabel("sensing range ζ (cm)")
    ax.set_title("GRAINS on the test bed: proximity sensing range per material")
    ax.set_ylim(bottom=0)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def write_summary(
    results: list[dict[str, Any]], calibrations: dict[str, grains.Calibration], path: str | os.PathLike[str]
) -> dict[str, Any]:
    """Writes the numbers of a study as JSON: per material the calibration (D and the sweep),
    the ζ of every trial, collisions and false alarms."""
    groups = summarize(results)
    doc = {
        "software_version": grains.__version__,
        "calibrations": {m: c._content() for m, c in calibrations.items()},
        "groups": groups,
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
