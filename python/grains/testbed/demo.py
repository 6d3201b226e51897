"""The Quick-start run: a probe spirals towards a buried cylinder in simulated sand.

``testbed_demo(out_dir)`` settles the default sand bed with a wooden-cylinder stand-in buried
in it (cached after the first time), spirals the probe towards it with the
:class:`grains.ProximityDetector` of the calibration shipped for sand (D = {MV*, T*, z̄},
made by ``grains calibrate --material sand``) listening to the virtual F/T sensor, stops at the
alarm, prints the sensing range ζ and whether the probe collided, and writes a figure like the
paper's Fig. 6 (force, prediction band, z-score, top view) and the run's log.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import grains

__all__ = ["testbed_demo"]


def testbed_demo(
    out_dir: str | Path = "out",
    *,
    seed: int = 0,
    material: str = "sand",
    calibration: grains.Calibration | None = None,
    start_gap_m: float = 0.06,
    progress: bool | None = None,
) -> dict[str, Any]:
    """Runs the demo; returns the trial's result (``sensing_range_m``, ``collided``,
    ``stop_index``, ``contact_index``, wall times, paths of the files written)."""
    from grains.experiments import TrialSpec, run_trial

    cal = calibration or grains.Calibration.for_material(material)
    spec = TrialSpec(material=material, seed=seed, trial_id=f"demo_{material}", start_gap_m=start_gap_m)
    print(
        f"GRAINS demo: {material}, D = {{MV*: {cal.speed_fraction:g}, T*: {cal.period_samples:.0f}, "
        f"z̄: {cal.threshold:.2f}}}; the probe spirals 4 cm deep towards a cylinder (radius 2 cm, top 1 cm "
        f"deep) from {100 * start_gap_m:.0f} cm away (the bed settles once, then it is cached) ...",
        file=sys.stderr,
    )
    t0 = time.monotonic()
    result = run_trial(spec, cal, out_dir=out_dir, figure=True, progress=progress)
    sr = result["sensing_range_m"]
    print(f"probed {result['samples'] / 62.5:.1f} s of motion in {time.monotonic() - t0:.0f} s wall")
    if result["stop_index"] is not None:
        print(f"GRAINS stopped the probe at t = {result['stop_t_s']:.2f} s: sensing range ζ = {100 * sr:.1f} cm")
    else:
        print("GRAINS raised no alarm")
    print(f"collided: {'yes' if result['collided'] else 'no'}")
    print(f"wrote {result['figure']} and {result['log']}")
    return result


if __name__ == "__main__":  # pragma: no cover
    testbed_demo(sys.argv[1] if len(sys.argv) > 1 else "out")
