"""The robot loop on a busy machine: how often a run faults with the refit worker at the loop's
own priority, and below it (the default, ``LiveDetector(..., worker_nice=10)``).

Each run is the loop of ``grains.rig.probe``: a dry-run arm, a fake Robotiq FT 300 on a
pseudo-terminal streaming at 100 Hz (resampled to 62.5 Hz), 120 samples scored by the shipped
sand calibration's ``LiveDetector``. Meanwhile ``--load`` processes probe the test bed at
nice 19, as a calibration or a study run beside the loop does. A run that ends in a fail-safe
stop (the source silent for 80 ms, 4 missed periods in a row) counts as a fault; the fake
sensor never stops, so every fault is the loop's own lateness. The settings alternate run by
run. Prints the faults per setting with Clopper-Pearson 95 % intervals and Fisher's exact test
between them. Not a test: it prints figures.

    python benchmarks/loop_under_load.py --runs 60 --load 2
"""

from __future__ import annotations

import argparse
import collections
import subprocess
import sys
import time
import warnings

import numpy as np

import grains
from grains.rig import Rig, RigFault, probe
from grains.rig._loop import make_detector
from grains.rig.fakes import FakeArm, FakeFT300
from grains.rig.ft300 import FT300Serial
from grains.stats import clopper_pearson

LOAD = """
import numpy as np
from grains.testbed import GranularBed
bed = GranularBed(material="sand")
path = np.column_stack([np.linspace(0.03, 0.12, 2000), np.full(2000, 0.06)])
while True:
    bed.run_probe(path, stop_on_contact=False, stop_on_alarm=False)
"""


def one_run(cal: grains.Calibration, worker_nice: int) -> str | None:
    """The fault's reason, or None for a run that went through."""
    n = 120
    path = np.column_stack([np.linspace(0.1, 0.2, n), np.zeros(n)])
    live = grains.LiveDetector(make_detector(cal, stride=max(1, int(cal.horizon) // 2)), worker_nice=worker_nice)
    with FakeFT300(lambda k: (1.0 + 0.001 * k, 0.5, 0, 0, 0, 0)) as dev:
        try:
            probe(
                Rig(arm=FakeArm(), source=FT300Serial(dev.device)),
                cal,
                None,
                None,
                0.04,
                path_xy=path,
                zero_s=0.2,
                progress=False,
                detector=live,
            )
        except RigFault as e:
            return e.reason
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=60, help="runs per setting (default 60)")
    ap.add_argument("--load", type=int, default=2, help="test-bed processes at nice 19 beside the loop (default 2)")
    ap.add_argument("--nice", default="0,10", help="worker_nice settings to compare (default 0,10)")
    args = ap.parse_args()
    settings = [int(v) for v in args.nice.split(",")]
    warnings.simplefilter("ignore", grains.CalibrationWarning)
    cal = grains.Calibration.for_material("sand")
    load = [
        subprocess.Popen(["nice", "-n", "19", sys.executable, "-c", LOAD], stdout=subprocess.DEVNULL)
        for _ in range(args.load)
    ]
    faults: dict[int, collections.Counter[str]] = {s: collections.Counter() for s in settings}
    try:
        time.sleep(5.0 if load else 0.0)  # the load is probing
        if any(p.poll() is not None for p in load):
            raise SystemExit("a load process ended: it should probe the test bed until killed")
        t0 = time.monotonic()
        for k in range(args.runs):
            for s in settings:
                reason = one_run(cal, s)
                if reason is not None:
                    faults[s][reason] += 1
            if (k + 1) % 10 == 0:
                print(f"  {k + 1} runs per setting, {time.monotonic() - t0:.0f} s", file=sys.stderr)
    finally:
        for p in load:
            p.kill()
            p.wait()
    print(f"{args.runs} runs per setting, {args.load} test-bed processes at nice 19 beside the loop")
    for s in settings:
        k = sum(faults[s].values())
        ci = clopper_pearson(k, args.runs)
        why = ", ".join(f"{r} {c}" for r, c in sorted(faults[s].items())) or "none"
        print(
            f"  worker_nice={s:2d}: {k}/{args.runs} runs faulted ({100 * k / args.runs:.1f} %, 95 % CI "
            f"{100 * ci.low:.1f}-{100 * ci.high:.1f} %): {why}"
        )
    if len(settings) == 2:
        from scipy.stats import fisher_exact

        a, b = (sum(faults[s].values()) for s in settings)
        p = fisher_exact([[a, args.runs - a], [b, args.runs - b]]).pvalue
        print(f"  Fisher's exact test, {settings[0]} against {settings[1]}: p = {p:.3g}")


if __name__ == "__main__":
    main()
