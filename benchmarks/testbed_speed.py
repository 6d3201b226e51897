"""Speed of the granular test bed: wall time of probing in the default sand bed.

    python benchmarks/testbed_speed.py [--seconds 60] [--material sand] [--speed-fraction 0.2] [--threads N]

Settles the default bed (or loads it from the cache; the settling time is reported apart),
then spirals the probe 4 cm deep (CR 2 cm, AV 1 cm) for ``--seconds`` of probe motion and
prints grains simulated, wall time, physics steps per second, and the wall time per 60 s of
probing. ``--threads`` sets the threads the bed steps on (default: every core; the physics is
the same on any number), and the CPU time is printed beside the wall time. The issue's target:
60 s in <= 2 min of one core.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import grains
import grains.testbed
from grains.testbed import GranularBed
from grains.testbed._bed import _C, SAMPLE_RATE_HZ


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--material", default="sand")
    ap.add_argument("--speed-fraction", type=float, default=0.2)
    ap.add_argument("--depth-m", type=float, default=0.04)
    ap.add_argument("--no-cache", action="store_true")
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()
    if args.threads is not None:
        grains.testbed.set_threads(args.threads)

    bed = GranularBed(material=args.material, cache=not args.no_cache)
    t0 = time.monotonic()
    bed.settle()
    t_settle = time.monotonic() - t0
    traj = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=args.speed_fraction)
    y = bed.size_m[1] / 2
    path = np.asarray(traj.sample_positions((0.04, y), (bed.size_m[0] - 0.04, y)))
    n = min(len(path), int(round(args.seconds * 62.5)))
    cpu0 = time.process_time()
    log = bed.run_probe(path[:n], depth_m=args.depth_m, progress=True)
    cpu = time.process_time() - cpu0
    wall = log.meta["run_wall_s"]
    steps = len(log) * max(1, round(1.0 / (SAMPLE_RATE_HZ * _C["dt_s"])))  # physics steps while probing
    print(f"material {args.material}: {bed.n_grains_} grains in the bed, settled in {t_settle:.1f} s")
    print(f"threads: {grains.testbed.threads()}; CPU time of the run {cpu:.1f} s (all threads)")
    print(
        f"dynamic grains: median {int(np.median(log.dynamic_grains))}, max {log.meta['max_dynamic_grains']}; "
        f"insertion {log.meta['insert_wall_s']:.1f} s"
    )
    print(
        f"{len(log) / 62.5:.1f} s of probing ({len(log)} samples, {steps} steps) in {wall:.1f} s wall: "
        f"{steps / wall:.1f} steps/s, {1e3 * wall / len(log):.1f} ms/sample, "
        f"{wall / len(log) * 3750:.0f} s per 60 s of probing"
    )
    us = wall / steps / np.median(log.dynamic_grains) * 1e6
    print(f"cost: {us:.2f} us per dynamic grain-step; mean |f| {log.force_magnitude_n.mean():.3f} N")


if __name__ == "__main__":
    main()
