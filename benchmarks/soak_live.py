"""Soak benchmark of the live detector: a simulated day of stream through ``LiveDetector``.

Pushes ``--hours`` (default 24) of a generated force stream at 62.5 Hz (5.4 M samples a day)
as fast as the detector takes them, and reports per simulated hour the resident memory, the
thread and file-descriptor counts, and the latency of ``push`` (p50, p99.9, max). The stream
is not paced in wall time; instead, after each refit request the benchmark waits until the
worker has published the model (``wait_idle``, not timed), as the real-time slack between
stride and horizon would let it. So every sample is scored by the model that real time would
give it, and the figures are those of the pushing thread alone. Not a test: it prints figures.

    python benchmarks/soak_live.py --hours 24
"""

from __future__ import annotations

import argparse
import os
import resource
import threading
import time

import numpy as np

import grains

FS = 62.5
PERIOD = 438.6  # samples: the paper's spiral at MV 0.2


def _rss_mib() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def _threads() -> int:
    return len(os.listdir("/proc/self/task"))


def _fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hours", type=float, default=24.0, help="simulated hours of stream (default 24)")
    ap.add_argument("--window", type=int, default=2000, metavar="SAMPLES", help="M (default 2000)")
    ap.add_argument("--horizon", type=int, default=1000, metavar="SAMPLES", help="M* (default 1000)")
    ap.add_argument("--stride", type=int, default=500, metavar="SAMPLES", help="refit every (default 500)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    per_hour = int(3600 * FS)
    n = int(a.hours * per_hour)
    det = grains.ProximityDetector(
        threshold=1e9,  # a soak: no alarm may end it early
        period_samples=PERIOD,
        window=a.window,
        horizon=a.horizon,
        stride=a.stride,
    )
    live = grains.LiveDetector(det)
    rng = np.random.default_rng(a.seed)
    print(
        f"soak: {a.hours:g} h = {n} samples, M {a.window}, M* {a.horizon}, stride {a.stride}; "
        f"python threads {threading.active_count()}"
    )
    print(
        f"{'hour':>4} {'RSS MiB':>8} {'threads':>7} {'fds':>4} {'p50 µs':>7} {'p99.9 µs':>9} {'max µs':>8} "
        f"{'refits':>6} {'faults':>6}"
    )
    rss0 = rss1 = _rss_mib()
    lat = np.empty(per_hour)
    t_wall = time.perf_counter()
    k = 0
    hour = 0
    faults = 0
    chunk = 1 << 16
    while k < n:
        m = min(per_hour, n - k)
        done = 0
        while done < m:
            c = min(chunk, m - done)
            i = np.arange(k + done, k + done + c)
            ph = 2 * np.pi * i / PERIOD
            mag = 1.2 + 0.25 * np.sin(ph) + 0.03 * rng.standard_normal(c)
            fx, fy = mag * np.cos(ph), mag * np.sin(ph)
            t = i / FS
            for j in range(c):
                t0 = time.perf_counter_ns()
                d = live.push(t[j], fx[j], fy[j])
                lat[done + j] = (time.perf_counter_ns() - t0) / 1e3
                if d.state == "proximity":
                    faults += 1
                    live.reset()
                idx = k + done + j + 1
                if idx >= a.window and (idx - a.window) % a.stride == 0:
                    live.wait_idle(60.0)  # the refit arrives within the real-time slack
            done += c
        k += m
        hour += 1
        if hour == 1:
            rss1 = _rss_mib()  # after the first hour: the warm-up's allocations are made
        q = np.percentile(lat[:m], [50, 99.9])
        print(
            f"{hour:>4} {_rss_mib():>8.1f} {_threads():>7} {_fds():>4} {q[0]:>7.2f} {q[1]:>9.2f} "
            f"{lat[:m].max():>8.1f} {live.refits:>6} {faults:>6}",
            flush=True,
        )
    wall = time.perf_counter() - t_wall
    growth = (_rss_mib() - rss1) / (hour - 1) if hour > 1 else float("nan")
    print(
        f"{n} samples in {wall:.0f} s wall; RSS {rss0:.1f} MiB before, {rss1:.1f} after the first hour; "
        f"growth after it {growth:+.3f} MiB per simulated hour; "
        f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB; stops {faults}"
    )


if __name__ == "__main__":
    main()
