"""How the settled bed depends on the settling step: the grains' overlap, the packing and the
angle of repose against the physics step while settling (and in the slump test).

    python benchmarks/settle_step.py [--material sand ...] [--seeds 0 1] [--steps-ms 4 2 1 0.5]
                                     [--predictions 0.02 ...]

Collision detection runs once a physics step. A grain falling 6 cm lands at about 1.1 m/s and
moves 4.4 mm (most of a grain) in a 4 ms step, but contacts are predicted only 0.02 grain
diameters ahead while settling, so between two detections a falling grain can sink deep into
the grain it lands on before the solver sees the contact; a clump's spheres can then be caught
between the spheres of another clump and stay there. This settles the slump column of
`grains validate-bed` (6 × 8 × 6 cm) from the same pour with the step shortened and the substeps
cut with it (the same 0.25 ms substep, so the same contact stiffness and ω·h; the same settling
time, quench period and slump time in seconds), and prints for each packing: the grains kept, the mean and
largest overlap of touching grains (in grain diameters), the solid fraction of the interior box
net of overlaps and counting them twice, and the angle of repose the slump leaves, with the CPU
time of the settle and of the slump. ``--predictions`` also varies how far ahead contacts are
predicted while settling (``settle_prediction_distance``, in grain diameters): predicted early
enough, a contact stops a falling grain before it sinks in, at any step.
"""

from __future__ import annotations

import argparse
import time

from grains.testbed import MATERIALS, GranularBed
from grains.testbed._bed import _C
from grains.testbed.validation import FULL, repose_angle_deg, solid_fraction

SUBSTEP_S = float(_C["settle_dt_s"]) / int(_C["settle_substeps"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--material", action="append", choices=list(MATERIALS))
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--steps-ms", type=float, nargs="+", default=[4.0, 2.0, 1.0, 0.5])
    ap.add_argument("--predictions", type=float, nargs="+", default=[float(_C["settle_prediction_distance"])])
    args = ap.parse_args()
    lx, ly, h = FULL.column_m
    base_dt = float(_C["settle_dt_s"])
    print(
        f"column {lx * 100:g} × {ly * 100:g} × {h * 100:g} cm; substep {SUBSTEP_S * 1e3:g} ms; "
        f"the settings' step {base_dt * 1e3:g} ms",
        flush=True,
    )
    for name in args.material or list(MATERIALS):
        mat = MATERIALS[name]
        for step_ms, prediction in ((s, p) for s in args.steps_ms for p in args.predictions):
            dt = step_ms / 1e3
            substeps = round(dt / SUBSTEP_S)
            if substeps < 1 or abs(substeps * SUBSTEP_S - dt) > 1e-12:
                raise SystemExit(f"a {step_ms:g} ms step is no whole number of {SUBSTEP_S * 1e3:g} ms substeps")
            scale = base_dt / dt
            sim = {
                "settle_dt_s": dt,
                "settle_substeps": substeps,
                "max_settle_steps": round(int(_C["max_settle_steps"]) * scale),
                "quench_every": max(1, round(int(_C["quench_every"]) * scale)),
                "settle_prediction_distance": prediction,
            }
            for seed in args.seeds:
                col = GranularBed(
                    material=mat, size_m=(lx, ly, h * 1.5), fill_height_m=h, seed=seed, sim=sim, cache=False
                )
                c0 = time.process_time()
                col.settle()
                c1 = time.process_time()
                mean, worst, pairs = col._settled.overlap_stats()
                net, counted = solid_fraction(col)
                rep = col.slump_report(run_out_m=0.15)  # 10 s of this bed's steps
                c2 = time.process_time()
                angle = repose_angle_deg(rep.positions, mat.grain_diameter_m, ly)
                print(
                    f"{name:11s} step {step_ms:4g} ms, prediction {prediction:g} d, seed {seed}: "
                    f"{col.n_grains_:5d} grains, overlap mean "
                    f"{100 * mean:.2f} % of d (largest {100 * worst:.1f} %, {pairs} pairs), φ net {net:.3f} "
                    f"counted {counted:.3f}, repose {angle:.1f}°{'' if rep.rested else ' (still moving)'}; "
                    f"CPU {c1 - c0:.0f} s settle, {c2 - c1:.0f} s slump",
                    flush=True,
                )


if __name__ == "__main__":
    main()
