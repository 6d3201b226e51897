"""Demonstrations: a GRAINS run on the simulated test bed (the Quick start's main job), or a
replay on a generated stream.

``testbed_demo(out_dir)`` settles the default sand bed with a wooden-cylinder stand-in buried
in it (cached after the first time), spirals the probe towards it with the
:class:`grains.ProximityDetector` of the calibration shipped for sand (D = {MV*, T*, z̄}, made
by ``grains calibrate --material sand``) listening to the virtual F/T sensor, stops at the
alarm, prints the sensing range ζ and whether the probe collided, and writes a figure like the
paper's Fig. 6 (force, prediction band, z-score, top view) and the run's log.

``python -m grains demo`` runs the test-bed demo when the extension has the test bed, else the
generated replay. The generated stream is a formula (a periodic pattern plus an injected force
ramp), labelled as such everywhere: it shows the detector's mechanics, not granular physics.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from grains._grains import ProximityDetector, RunResult, SpiralTrajectory
from grains.calibration import Calibration

if TYPE_CHECKING:
    from grains.experiments import TrialResult

__all__ = ["generated_stream", "replay_generated", "testbed_demo"]

SAMPLE_RATE_HZ = 62.5


@dataclass
class GeneratedStream:
    """A generated (not simulated, not measured) force stream."""

    t_s: np.ndarray
    fx_n: np.ndarray
    fy_n: np.ndarray
    ramp_start: int
    period_samples: float


def generated_stream(
    *,
    n: int = 5200,
    speed_fraction: float = 0.2,
    ramp_start: int = 4300,
    ramp_n_per_sample: float = 0.002,
    noise_n: float = 0.03,
    seed: int = 0,
) -> GeneratedStream:
    """A GENERATED force stream with the period of the paper's spiral (CR 2 cm, AV 1 cm) at
    ``speed_fraction``: a mean force that follows the probe's direction round the loop, small
    Gaussian noise, and from ``ramp_start`` a linear rise standing in for jamming."""
    traj = SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=speed_fraction)
    period = traj.period_samples
    rng = np.random.default_rng(seed)
    i = np.arange(n)
    phase = 2 * np.pi * i / period
    mag = 1.2 + 0.25 * np.sin(phase) + 0.08 * np.cos(2 * phase + 0.7) + noise_n * rng.standard_normal(n)
    mag += np.where(i >= ramp_start, ramp_n_per_sample * (i - ramp_start), 0.0)
    heading = phase + np.pi / 2  # the drag force turns with the probe
    return GeneratedStream(i / SAMPLE_RATE_HZ, mag * np.cos(heading), mag * np.sin(heading), ramp_start, period)


def replay_generated(out_dir: str | Path = "out", *, seed: int = 0, plot: bool = True) -> RunResult:
    """Replays a GRAINS detection on a generated stream with the paper's settings (M = 2000,
    M* = 1000, z̄ = 3.9) and prints what happened; writes a PNG if matplotlib is present."""
    s = generated_stream(seed=seed)
    print("GRAINS replay on a GENERATED stream (a formula: periodic pattern + injected ramp; not physics)")
    print(
        f"  {len(s.t_s)} samples at {SAMPLE_RATE_HZ} Hz, period T = {s.period_samples:.1f} samples, "
        f"ramp from sample {s.ramp_start}"
    )
    det = ProximityDetector(threshold=3.9, period_samples=s.period_samples)
    start = time.perf_counter()
    result = det.run(s.t_s, s.fx_n, s.fy_n)
    elapsed = time.perf_counter() - start
    print(
        f"  {det.refits} GP refits, whole replay {elapsed * 1e3:.0f} ms "
        f"({elapsed / len(s.t_s) * 1e6:.1f} µs per sample)"
    )
    fit = det.last_fit
    if fit is not None:
        print(
            f"  last fit: period {fit['periodicity']:.1f}, length scale {fit['length_scale']:.3f}, "
            f"noise {fit['noise_level']:.2e}"
        )
    if result.stop_index is None:
        print("  no alarm")
    else:
        lag = result.stop_index - s.ramp_start
        print(
            f"  STOP at sample {result.stop_index} (t = {s.t_s[result.stop_index]:.2f} s), "
            f"{lag} samples after the ramp began, z = {result.z[result.stop_index]:.2f}"
        )
    if plot:
        try:
            from grains.plots import plot_detection
        except ImportError:  # pragma: no cover
            print("  (matplotlib missing: no plot)")
        else:
            try:
                path = plot_detection(
                    s.t_s,
                    result,
                    3.9,
                    Path(out_dir) / "demo_generated.png",
                    title="GRAINS on a GENERATED stream (not physics)",
                )
                print(f"  plot: {path}")
            except ImportError:
                print("  (matplotlib missing: no plot; pip install grains[plot])")
    return result


def testbed_demo(
    out_dir: str | Path = "out",
    *,
    seed: int = 0,
    material: str = "sand",
    calibration: Calibration | None = None,
    start_gap_m: float = 0.045,
    progress: bool | None = None,
) -> TrialResult:
    """Runs the demo; returns the trial's result (``sensing_range_m``, ``collided``,
    ``stop_index``, ``contact_index``, wall times, paths of the files written)."""
    from grains.experiments import TrialSpec, run_trial

    cal = calibration or Calibration.for_material(material)
    spec = TrialSpec(material=material, seed=seed, trial_id=f"demo_{material}", start_gap_m=start_gap_m)
    print(
        f"GRAINS demo: {material}, D = {{MV*: {cal.speed_fraction:g}, T*: {cal.period_samples:.0f}, "
        f"z̄: {cal.threshold:.2f}}}; the probe spirals 4 cm deep towards a cylinder (radius 2 cm, top 1 cm "
        f"deep) from {100 * start_gap_m:g} cm away (the bed settles once, then it is cached) ...",
        file=sys.stderr,
    )
    t0 = time.monotonic()
    result = run_trial(spec, cal, out_dir=out_dir, figure=True, progress=progress, stop_on_alarm=True)
    sr = result.sensing_range_m
    print(f"probed {result.samples / result.sample_rate_hz:.1f} s of motion in {time.monotonic() - t0:.0f} s wall")
    if result.stop_index is not None and sr is not None:
        print(f"GRAINS stopped the probe at t = {result.stop_t_s:.2f} s: sensing range ζ = {100 * sr:.1f} cm")
    else:
        print("GRAINS raised no alarm")
    print(f"collided: {'yes' if result.collided else 'no'}")
    print(f"wrote {result.figure} and {result.log}")
    return result
