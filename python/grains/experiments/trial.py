"""One trial: a probe run in a settled bed towards a dug-in cylinder (or over the same path in
the empty bed), and its outcome at any threshold from the same run."""

from __future__ import annotations

import dataclasses
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from grains._errors import InvalidInputError
from grains._grains import ForceThresholdDetector
from grains._version import __version__
from grains.calibration import Calibration, pattern_samples
from grains.experiments.spec import (
    CYLINDER_RADIUS_M,
    CYLINDER_TOP_DEPTH_M,
    DETECTION_DISTANCES_M,
    PATH_OVERSHOOT_M,
    Z_LEVELS,
    FixedAlarm,
    Outcome,
    Record,
    TrialResult,
    TrialSpec,
)
from grains.probelog import is_collision, sensing_range_m
from grains.testbed import PROBE_RADIUS_M, BuriedCylinder, GranularBed
from grains.threshold import alarm_episodes

__all__ = ["detector_for", "outcome_at", "run_trial"]


def detector_for(spec: TrialSpec, cal: Calibration) -> tuple[Any, float, float]:
    """The detector of a trial, its speed fraction, and the threshold it alarms at."""
    mv = cal.speed_fraction if spec.speed_fraction is None else float(spec.speed_fraction)
    if spec.detector == "force":
        return ForceThresholdDetector(threshold_n=spec.force_threshold_n), mv, spec.force_threshold_n
    if mv == cal.speed_fraction:
        return cal.detector(), mv, cal.threshold
    traj = dataclasses.replace(cal, speed_fraction=mv).trajectory()
    window = pattern_samples(traj.period_samples, cal.pattern_loops)
    det = cal.detector(period_samples=traj.period_samples, window=window, horizon=max(1, window // 2))
    return det, mv, cal.threshold


def _upcrossings(z: np.ndarray) -> tuple[int, ...]:
    """Alarm episodes of ``z`` at each level of :data:`Z_LEVELS`, trailing zeros left out."""
    counts = [alarm_episodes(z, u) for u in Z_LEVELS]
    while counts and counts[-1] == 0:
        counts.pop()
    return tuple(counts)


def _first_below(gap_m: np.ndarray) -> tuple[int | None, ...]:
    """For each d of :data:`DETECTION_DISTANCES_M`, the first sample of ``gap_m`` below d."""
    g = np.where(np.isfinite(gap_m), gap_m, np.inf)
    out: list[int | None] = []
    for d in DETECTION_DISTANCES_M:
        idx = np.flatnonzero(g < d)
        out.append(int(idx[0]) if len(idx) else None)
    return tuple(out)


def _records(values: np.ndarray, gap_m: np.ndarray) -> tuple[Record, ...]:
    """The running-maximum records of ``values`` (see :class:`Record`)."""
    v = np.asarray(values, dtype=float)
    out: list[Record] = []
    best = -np.inf
    for i in np.flatnonzero(~np.isnan(v) & (v > -np.inf)):
        if v[i] > best:
            best = v[i]
            g = float(gap_m[i])
            out.append(Record(int(i), float(v[i]), g if math.isfinite(g) else None))
    return tuple(out)


def outcome_at(result: TrialResult, threshold: float, *, signal: str = "z") -> Outcome:
    """What a trial's run does with another alarm threshold on the same run: ``signal`` ``"z"``
    (GRAINS at z̄ = ``threshold``) or ``"force"`` (the fixed force threshold, N). The stop is
    the first sample at or over the threshold before contact (or the run's alarm that no z
    crossing explains, if earlier)."""
    if signal not in ("z", "force"):
        raise InvalidInputError(f"signal must be 'z' or 'force', got {signal!r}")
    recs = result.z_records if signal == "z" else result.force_records
    hit = next((r for r in recs if r.value >= threshold), None)
    stop: int | None = None if hit is None else hit.index
    gap = None if hit is None else hit.gap_m
    fixed = result.fixed_alarm if signal == "z" else None
    if fixed is not None and (stop is None or fixed.index < stop):
        stop, gap = fixed.index, fixed.gap_m
    sr = None
    if stop is not None and not result.empty and gap is not None:
        sr = sensing_range_m(gap, PROBE_RADIUS_M)
    # The records end before contact, so a stop found here always precedes it.
    return Outcome(
        stop_index=stop,
        sensing_range_m=sr,
        collided=is_collision(result.contact_index, stop),
        alarm=stop is not None,
    )


def run_trial(
    spec: TrialSpec,
    calibration: Calibration,
    *,
    out_dir: str | os.PathLike[str] | None = None,
    figure: bool = False,
    progress: bool | None = None,
    stop_on_alarm: bool = False,
) -> TrialResult:
    """Runs one trial and returns its result. With ``out_dir`` it also saves the run's
    ProbeLog, and with ``figure`` a Fig. 6-like PNG (needs matplotlib).

    By default the probe runs on past the alarm, to contact or the end of its path, so that the
    result holds the outcome at any other threshold too (what a study needs). With
    ``stop_on_alarm`` it stops at the first alarm, as the arm would (the demo): the run and its
    records then end there, with no contact after it, so such a result answers only for its own
    threshold and is no study's trial."""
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
    # empty runs and its object positions), not settled around; a control is dug and refilled
    # the same way without it (a sham burial), unless it is a plain empty bed (sham=False).
    if spec.empty:
        bed = empty_bed.sham_bury(cyl) if spec.sham else empty_bed
    else:
        bed = empty_bed.bury(cyl)
    detector, mv, threshold = detector_for(spec, calibration)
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
    # Unless told to stop at the alarm, the probe runs on past it to contact or the end of the
    # path: the detector is deterministic and the alarm does not act on the physics before it,
    # so the stop the arm would make is the first alarm, and the rest of the run gives the
    # outcome at any other threshold (z or force) from the same run.
    log = bed.run_probe(path, depth_m=spec.depth_m, detector=detector, stop_on_alarm=stop_on_alarm, progress=progress)
    wall = time.monotonic() - t0
    z = np.asarray(log.z)
    contact = log.contact_index
    first = log.stop_index
    stop = first if not is_collision(contact, first) else None
    end = len(log) if contact is None else contact
    gap = np.asarray(log.gap_m)
    fmag = np.asarray(log.force_magnitude_n)
    zz = np.where(np.isnan(z), -np.inf, z)  # NaN: not scored yet; +inf is a score (and alarms)
    # An alarm that no z crossing explains stops the probe at any z̄: kept apart from the records.
    fixed = None if stop is None or zz[stop] >= threshold else FixedAlarm(int(stop), float(gap[stop]))
    result = TrialResult(
        trial=spec.name(),
        spec=spec,
        speed_fraction=mv,
        threshold=threshold,
        sensing_range_m=None if stop is None or spec.empty else sensing_range_m(gap[stop], PROBE_RADIUS_M),
        collided=is_collision(contact, stop),
        false_alarm=bool(spec.empty and stop is not None),
        stop_index=stop,
        stop_t_s=None if stop is None else float(log.t_s[stop]),
        contact_index=contact,
        gap_at_stop_m=None if stop is None or not np.isfinite(gap[stop]) else float(gap[stop]),
        alarm_episodes=alarm_episodes(zz[:end], threshold),
        scored_samples=int((~np.isnan(z[:end])).sum()),
        max_z=float(zz[:end].max()) if (~np.isnan(z[:end])).any() else None,
        fixed_alarm=fixed,
        max_force_n=float(fmag[:end].max()) if end else 0.0,
        z_records=_records(zz[:end], gap[:end]),
        force_records=_records(fmag[:end], gap[:end]),
        samples=len(log),
        planned_samples=int(len(path)),
        wall_s=wall,
        run_wall_s=float(log.meta["run_wall_s"]),
        software_version=__version__,
        sample_rate_hz=float(log.meta["sample_rate_hz"]),
        gap_first_below=None if spec.empty else _first_below(gap[:end]),
        z_upcrossings=_upcrossings(zz[:end]) if spec.empty else None,
    )
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        log_path = out / f"{spec.name()}.npz"
        log.save(log_path)
        result = dataclasses.replace(result, log=str(log_path))
        if figure:
            result = dataclasses.replace(result, figure=str(_trial_figure(spec, calibration, log, mv, threshold, out)))
    # What is stored is what is returned: the same JSON round trip as a result read back.
    return TrialResult.from_json(result.to_json())


def _trial_figure(spec: TrialSpec, calibration: Calibration, log: Any, mv: float, threshold: float, out: Path) -> Path:
    """The Fig. 6-like figure of a trial's run."""
    from grains.plots import plot_run
    from grains.replay import replay

    det2, _, _ = detector_for(spec, calibration)
    rr = replay(log.t_s, log.force_xy_n, det2)
    sr = log.sensing_range_m
    title = (
        f"GRAINS on the test bed ({spec.material}, MV {mv:g}, z̄ = {threshold:.2f}): "
        + (f"stop with ζ = {100 * sr:.1f} cm" if sr is not None else "no stop")
        + (", collided" if log.collided else "")
    )
    if spec.detector == "force":
        rr.threshold = float("nan")
    return plot_run(
        log,
        rr,
        out / f"{spec.name()}.png",
        window=getattr(det2, "window", None),
        horizon=getattr(det2, "horizon", None),
        stride=getattr(det2, "stride", None),
        force_threshold_n=spec.force_threshold_n,
        title=title,
    )
