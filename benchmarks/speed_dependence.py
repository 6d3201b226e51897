"""The test bed's drag against the probe's speed: is its speed dependence granular rheology?

The full validation profile finds sand's steady drag 13 % higher at MV 0.7 than at MV 0.2
(3 packings). This measures the mean drag of a rod 4 cm deep over the full profile's window of
travel (6–11 cm of a 12 cm drag in the 28 cm bed) at several speeds, on several packings, and
with the bed's settings changed one at a time, so that the speed dependence can be held against
two explanations:

- μ(I), dense granular flow's friction rising with the inertial number
  I = γ̇ d / √(P/ρ_s) (γ̇ taken as v / the rod's diameter, P the bulk weight at half the depth):
  it depends on the grain size d through I, and not on the contact stiffness;
- an artefact of the contact model (its damping force grows with the contacts' frequency
  and with the relative speed of the grains).

Options: ``--contact-scale 2`` doubles the contact frequency (and halves the probing step to
keep ω·h, as the convergence check does; the beds are settled anew at it); ``--grain-mm``
changes sand's grain size, nothing else. Each finished drag is appended to ``--out`` (JSON
lines) at once, so a run that stops is resumed by running it again; ``--report`` prints the
page from the files (``--page`` writes ``docs/testbed-speed.md``): per speed, the mean drag
over each packing's MV 0.2 drag (paired by packing, with a Student-t 95 % interval over the
packings, the independent samples), beside what μ(I) with glass beads' constants (Jop,
Forterre & Pouliquen 2006) predicts for the same ratio. Not a test: it prints figures.

    python benchmarks/speed_dependence.py --speeds 0.1,0.45,1.0,0.2,0.7 --packings 3 --out docs/testbed-speed/sand.jsonl
    python benchmarks/speed_dependence.py --speeds 0.2,0.7 --contact-scale 2 --out docs/testbed-speed/sand-stiff.jsonl
    python benchmarks/speed_dependence.py --report docs/testbed-speed/*.jsonl --page
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from grains.testbed._objects import MATERIALS
from grains.testbed.checks import V_MAX_M_S
from grains.testbed.validation import (
    FULL,
    SweepDrag,
    _drag,
    inertial_number,
    packing_fraction,
    render_speed_sweep,
    setting_title,
    stiff_contacts,
)

DEPTH_M = 0.04
PAGE = Path("docs/testbed-speed.md")


def _load(paths: list[str]) -> list[SweepDrag]:
    return [SweepDrag.from_dict(json.loads(line)) for p in paths for line in Path(p).read_text().splitlines() if line]


def measure(args: argparse.Namespace) -> None:
    mat = MATERIALS[args.material]
    if args.grain_mm is not None:
        mat = dataclasses.replace(mat, grain_diameter_m=args.grain_mm / 1e3)
    sim = None if args.contact_scale == 1 else stiff_contacts(args.contact_scale)
    out = Path(args.out)
    setting = (mat.name, mat.grain_diameter_m, args.contact_scale)
    # Drags of this setting only: a file may hold another setting's (another contact scale).
    done = {(d.seed, d.mv) for d in _load([str(out)]) if d.setting == setting} if out.exists() else set()
    tag = setting_title(setting)
    y = FULL.drag_bed_size[1] / 2
    for seed in range(args.seed_from, args.packings):
        todo = [mv for mv in args.speeds if (seed, mv) not in done]
        if not todo:
            continue
        t0 = time.monotonic()
        bed = FULL.drag_bed(mat, seed=seed, sim=sim).settle()
        phi = packing_fraction(bed)
        t_settle = time.monotonic() - t0
        print(f"{tag}: packing {seed}, {bed.n_grains_} grains, φ = {phi:.3f} ({t_settle:.0f} s)", flush=True)
        for mv in todo:
            t1 = time.monotonic()
            d = _drag(FULL, bed, DEPTH_M, mv * V_MAX_M_S, y)
            rec = {
                "material": mat.name,
                "grain_d_m": mat.grain_diameter_m,
                "contact_scale": args.contact_scale,
                "seed": seed,
                "mv": mv,
                "mean_n": d.mean(),
                "trend_per_cm": d.trend_per_cm(),
                "samples": len(d.force_n),
                "phi": phi,
                "inertial_number": inertial_number(mv * V_MAX_M_S, mat.grain_diameter_m, DEPTH_M, phi),
                "n_grains": bed.n_grains_,
                "settle_s": round(t_settle, 1),
                "drag_s": round(time.monotonic() - t1, 1),
            }
            with out.open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            print(
                f"  MV {mv:g}: {d.mean():.3f} N, trend {100 * d.trend_per_cm():+.1f} %/cm, "
                f"I = {rec['inertial_number']:.3f} ({rec['drag_s']:.0f} s)",
                flush=True,
            )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--material", default="sand", choices=sorted(MATERIALS))
    ap.add_argument("--speeds", default="0.2,0.7", help="speed fractions (MV), comma-separated")
    ap.add_argument("--packings", type=int, default=3, help="packings (seeds 0 to N - 1)")
    ap.add_argument("--seed-from", type=int, default=0, help="start at this packing (to split a run)")
    ap.add_argument("--contact-scale", type=float, default=1.0)
    ap.add_argument("--grain-mm", type=float, default=None)
    ap.add_argument("--out", default="speed_dependence.jsonl")
    ap.add_argument("--report", nargs="+", metavar="FILE", help="print the page made from these files")
    ap.add_argument("--page", action="store_true", help=f"with --report: write it to {PAGE}")
    args = ap.parse_args(argv)
    if args.report:
        text = "\n".join(render_speed_sweep(_load(args.report)))
        if args.page:
            PAGE.write_text(text)
            print(f"wrote {PAGE}")
        else:
            print(text)
        return 0
    args.speeds = [float(s) for s in args.speeds.split(",")]
    if not all(0 < s <= 1 for s in args.speeds) or not 0 <= args.seed_from < args.packings or args.contact_scale <= 0:
        ap.error("speeds must lie in (0, 1], packings >= 1 (--seed-from below them), the contact scale > 0")
    measure(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
