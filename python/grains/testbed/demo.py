"""The Quick-start run: a probe spirals towards a buried cylinder in simulated sand.

``testbed_demo(out_dir)`` settles the default sand bed (cached after the first time), buries a
wooden-cylinder stand-in, spirals the probe towards it with a :class:`grains.ProximityDetector`
listening to the virtual F/T sensor, stops at the alarm, prints the sensing range ζ and whether
the probe collided, and writes a top-view PNG (like the paper's Fig. 6(f)) and the run's log.

For speed the detector's window is 2 loops (M = 877 samples, 14 s) and its horizon one loop
(M* = 439) instead of the paper's M = 2000, M* = 1000.

The threshold z̄ is calibrated first, as the paper does (*Generalization to Various GMs*): the
same spiral in the same bed without the cylinder, and z̄ = the largest z-score seen there. The
paper's sand value 3.9 does not carry over to the simulated bed: in the empty simulated sand bed
z reaches ≈ 4.5 within 35 s, so z̄ = 3.9 raises false alarms. Pass ``threshold=`` to skip the
calibration.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import grains
from grains.testbed._bed import GranularBed, spiral_towards
from grains.testbed._objects import BuriedCylinder

__all__ = ["testbed_demo"]


def testbed_demo(
    out_dir: str | Path = "out",
    *,
    seed: int = 0,
    material: str = "sand",
    threshold: float | None = None,
    calibration_s: float = 35.0,
    window: int | None = None,
    horizon: int | None = None,
    progress: bool | None = None,
) -> dict:
    """Runs the demo; returns its figures (``sensing_range_m``, ``collided``, ``stop_index``,
    ``contact_index``, wall times, paths of the files written)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    cylinder = BuriedCylinder(center_xy_m=(0.20, 0.07), radius_m=0.02, top_depth_m=0.01)
    bed = GranularBed(material=material, seed=seed, objects=[cylinder])
    print(f"settling {bed!r} (cached after the first run) ...", file=sys.stderr)
    bed.settle()
    t_settle = time.monotonic() - t0
    traj = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.2)
    period = traj.period_samples
    window = window or int(round(2 * period))
    horizon = horizon or int(round(period))
    path = spiral_towards((0.08, 0.07), (0.20, 0.07))
    t_cal = 0.0
    if threshold is None:
        # Calibration: no object, same path; z̄ = max z (the paper's rule).
        t2 = time.monotonic()
        empty = GranularBed(material=material, seed=seed)
        probe = grains.ProximityDetector(threshold=1e9, periodicity=period, window=window, horizon=horizon)
        n_cal = int(round(calibration_s * 62.5))
        print(
            f"calibrating z̄: {calibration_s:.0f} s of the same spiral in the bed without the cylinder ...",
            file=sys.stderr,
        )
        cal = empty.run_probe(path[:n_cal], depth_m=0.04, detector=probe, stop_on_alarm=False, progress=progress)
        threshold = float(np.nanmax(cal.z))
        t_cal = time.monotonic() - t2
        print(f"calibrated z̄ = {threshold:.2f} (max z over {len(cal)} samples of the empty bed)")
    detector = grains.ProximityDetector(threshold=threshold, periodicity=period, window=window, horizon=horizon)
    print(
        f"{bed.n_grains_} grains of {material}; probe 4 cm deep spiralling from x = 0.08 m towards the "
        f"cylinder at x = 0.20 m (T = {period:.0f} samples, window {window}, horizon {horizon}, z̄ = {threshold})",
        file=sys.stderr,
    )
    t1 = time.monotonic()
    log = bed.run_probe(path, depth_m=0.04, detector=detector, progress=progress)
    t_run = time.monotonic() - t1
    png = out / f"testbed_demo_{material}.png"
    npz = out / f"testbed_demo_{material}.npz"
    bed.plot(log, png, title=f"GRAINS on the test bed ({material}): top view")
    log.save(npz)
    sr = log.sensing_range_m
    print(
        f"probed {log.t_s[-1]:.1f} s of motion ({len(log)} samples) in {t_run:.0f} s wall (settling {t_settle:.0f} s)"
    )
    if log.stop_index is not None:
        print(f"GRAINS stopped the probe at t = {log.t_s[log.stop_index]:.2f} s: sensing range ζ = {100 * sr:.1f} cm")
    else:
        print("GRAINS raised no alarm")
    print(f"collided: {'yes' if log.collided else 'no'}")
    print(f"wrote {png} and {npz}")
    return {
        "sensing_range_m": sr,
        "collided": log.collided,
        "stop_index": log.stop_index,
        "contact_index": log.contact_index,
        "samples": len(log),
        "run_wall_s": t_run,
        "settle_wall_s": t_settle,
        "calibration_wall_s": t_cal,
        "threshold": threshold,
        "png": str(png),
        "log": str(npz),
    }


if __name__ == "__main__":  # pragma: no cover
    testbed_demo(sys.argv[1] if len(sys.argv) > 1 else "out")
