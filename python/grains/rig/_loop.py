"""The one probing loop: the same code drives the simulated bed and a real arm."""

from __future__ import annotations

import collections
import json
import logging
import math
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from grains._errors import GrainsError, InvalidInputError
from grains._grains import Zeroing
from grains.probelog import DEFAULT_PROBE_RADIUS_M, ProbeLog
from grains.rig._base import (
    ArmCommandError,
    DeviceProtocolError,
    LoopOverrunError,
    ModelFaultError,
    Rig,
    RigFault,
    SensorTimeoutError,
    missed_periods_bound,
)
from grains.rig._resample import Resampler

__all__ = ["probe", "make_detector", "probe_log", "log_force_xy"]

log = logging.getLogger("grains.rig")

#: The ProbeLog field holding the (N, 2) horizontal force. The only place that names it.
_FORCE_FIELD = "force_xy_n"


def probe_log(*, force_xy: np.ndarray, **fields: Any) -> Any:
    """A :class:`grains.ProbeLog` from its fields, the (N, 2) force given as
    ``force_xy`` (the one place that knows the log's name for it)."""
    kw: dict[str, Any] = {_FORCE_FIELD: force_xy, **fields}
    return ProbeLog(**kw)


def log_force_xy(probe_log_: Any) -> np.ndarray:
    """The (N, 2) horizontal force of a ProbeLog."""
    return np.asarray(getattr(probe_log_, _FORCE_FIELD))


def make_detector(calibration: Any, **overrides: Any) -> Any:
    """The detector of a calibration (``Calibration.detector``): the one place the loop makes one."""
    return calibration.detector(**overrides)


class _Stopper:
    """Sends the stop, retried up to ``retries`` times until the arm confirms it, and latches:
    once stopped, the loop never streams again."""

    def __init__(self, arm: Any, retries: int) -> None:
        self.arm, self.retries = arm, max(1, int(retries))
        self.latched = False
        self.confirmed = False
        self.attempts = 0
        self.t_s: float | None = None

    def stop(self) -> None:
        if self.confirmed:
            return
        if not self.latched:
            self.latched = True
            self.t_s = time.perf_counter()
        last: BaseException | None = None
        for _ in range(self.retries):
            self.attempts += 1
            try:
                if self.arm.stop():
                    self.confirmed = True
                    return
            except Exception as e:  # noqa: BLE001 (retried, then reported)
                last = e
            time.sleep(0.005)
        raise ArmCommandError(
            f"the arm did not confirm the stop after {self.attempts} tries"
            + (f" (last error: {last})" if last else "")
            + "; the robot's own protective limits are the remaining safeguard"
        )


def _check(ok: Any, what: str) -> None:
    if ok is False or ok is None:
        raise ArmCommandError(f"the arm refused or failed to {what}")


def _percentiles(x: Any) -> dict[str, float] | None:
    if len(x) == 0:
        return None
    a = np.abs(np.asarray(x, dtype=np.float64))
    return {
        "p50_ms": float(1e3 * np.percentile(a, 50)),
        "p99_ms": float(1e3 * np.percentile(a, 99)),
        "max_ms": float(1e3 * a.max()),
    }


def probe(
    rig: Rig,
    calibration: Any,
    start_xy: Sequence[float] | None,
    end_xy: Sequence[float] | None,
    depth_m: float = 0.04,
    *,
    detector: Any = None,
    path_xy: Any = None,
    zero_s: float = 2.0,
    stop_on_alarm: bool = True,
    stop_on_contact: bool = True,
    retract: bool = True,
    max_missed_periods: int = 3,
    stop_retries: int = 3,
    start_timeout_s: float = 2.0,
    progress: bool | None = None,
) -> Any:
    """Probes along the calibration's spiral from ``start_xy`` to ``end_xy`` and stops at the alarm.

    What the paper's arm does: move above the start, zero the sensor at rest (``zero_s``
    seconds of :class:`grains.Zeroing`, after the device's own bias where it has one), descend
    to ``depth_m`` below ``rig.surface_z_m``, stream the spiral of the calibration's MV* at its
    sample rate (one position target a sample), push every sample to the detector, command the
    stop in the tick of the alarm, then retract. A source faster than the calibration's rate is
    resampled to it (:class:`Resampler`); a slower one is refused.

    Fail-safes (each stops the arm first, latched, then raises a :class:`RigFault` holding the
    log up to the stop): the source silent for more than ``source.silence_s``
    (:class:`SensorTimeoutError`; a loop that comes back late still listens two source periods,
    at most half the bound, before it calls the source silent, so that its own lateness is not
    read as silence: the stop then comes that much after the bound); more than
    ``max_missed_periods`` missed periods in a row (:class:`LoopOverrunError`, real-time rigs;
    on those the default detector is the calibration's in a :class:`grains.LiveDetector`
    refitting every M*/2 samples, so no push waits on a refit); an arm command refused
    (:class:`ArmCommandError`);
    a ``model_fault`` alarm (:class:`ModelFaultError`). Ctrl-C stops the arm and re-raises
    ``KeyboardInterrupt``. A stop is retried ``stop_retries`` times until the arm confirms it.

    Returns the run's :class:`grains.testbed.ProbeLog` (the test bed's schema: ``grains plot``
    and ``grains replay`` read it); on the simulated bed it equals ``GranularBed.run_probe``'s.
    """
    fs = float(calibration.sample_rate_hz)
    period = 1.0 / fs
    if not (isinstance(depth_m, int | float) and math.isfinite(depth_m) and depth_m > 0):
        raise InvalidInputError(f"depth_m must be > 0 m, got {depth_m!r}")
    if path_xy is None:
        if start_xy is None or end_xy is None:
            raise InvalidInputError("give start_xy and end_xy (m), or path_xy")
        path = np.asarray(calibration.trajectory().sample_positions(tuple(start_xy), tuple(end_xy)), dtype=np.float64)
    else:
        path = np.asarray(path_xy, dtype=np.float64)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) < 1 or not np.isfinite(path).all():
        raise InvalidInputError(f"the path must be a finite (N, 2) array with N >= 1, got shape {path.shape}")
    max_missed_periods = missed_periods_bound(max_missed_periods)
    arm, src = rig.arm, rig.source
    silence = getattr(src, "silence_s", 0.08)
    # A bound that is not a finite positive time (NaN, inf) would never call the source silent:
    # a dead sensor must stop the arm, not leave it waiting.
    if isinstance(silence, bool) or not (isinstance(silence, int | float) and math.isfinite(silence) and silence > 0):
        raise InvalidInputError(f"the force source's silence_s must be a finite time > 0 s, got {silence!r}")
    silence = float(silence)
    realtime = bool(getattr(arm, "realtime", True))
    if detector is None:
        if realtime:  # refits on a worker thread (stride M*/2: each refit has M*/2 samples to arrive)
            from grains._grains import LiveDetector

            detector = LiveDetector(make_detector(calibration, stride=max(1, int(calibration.horizon) // 2)))
        else:
            detector = make_detector(calibration)
    resampler = Resampler(float(src.sample_rate_hz), fs)
    stopper = _Stopper(arm, stop_retries)
    z_up = rig.surface_z_m + rig.clearance_m
    z_down = rig.surface_z_m - float(depth_m)
    n = len(path)
    force = np.zeros((n, 2))
    fz = np.zeros(n)
    gap = np.full(n, np.inf)
    dyn = np.zeros(n, dtype=np.int64)
    states = [""] * n
    zs = np.full(n, np.nan)
    tpush = np.zeros(n)
    stop_index = contact_index = None
    k_end = 0
    pending: collections.deque[tuple[float, tuple[float, ...], Any]] = collections.deque()
    last_rx = [time.monotonic()]
    first_wait = [start_timeout_s]
    raw_count = [0]
    tick_starts: list[float] = []
    work: list[float] = []
    missed_run = max_missed = missed_total = 0
    offset: tuple[float, ...] = (0.0, 0.0)
    stats: dict[str, Any] = {}

    # A late loop (a slow arm command, a garbage collection) must not call the source silent
    # for the time it was not listening: each read listens at least two source periods, at most
    # half the bound (so a silent source is a stop within 1.5 bounds of its last sample).
    listen = min(2.0 / float(src.sample_rate_hz), 0.5 * silence)

    def next_sample() -> tuple[float, tuple[float, ...], Any]:
        """The next sample on the calibration's grid: (t, wrench values, raw Wrench)."""
        while not pending:
            now = time.monotonic()
            budget = max(silence, first_wait[0])
            timeout = max(listen, last_rx[0] + budget - now)
            w = src.read(timeout)
            if w is None:
                waited = time.monotonic() - last_rx[0]
                if waited >= budget or not realtime:
                    raise SensorTimeoutError(
                        f"the force source was silent for {1e3 * waited:.0f} ms (bound {1e3 * budget:.0f} ms)"
                    )
                continue
            last_rx[0] = time.monotonic()
            first_wait[0] = 0.0
            raw_count[0] += 1
            for t, vals in resampler.push(w.t_s, (w.fx, w.fy, w.fz, w.tx, w.ty, w.tz)):
                pending.append((t, vals, w))
        return pending.popleft()

    def restart_stream() -> None:
        src.flush()
        resampler.reset()
        pending.clear()
        last_rx[0] = time.monotonic()
        first_wait[0] = start_timeout_s

    n_still = int(round(zero_s * fs))
    bar = None
    if progress is None:
        progress = sys.stderr.isatty()
    t_wall0 = time.monotonic()

    def finish(exc: BaseException | None = None) -> Any:
        """The log of the samples pushed so far."""
        sl = slice(0, k_end)
        intervals = np.diff(np.asarray(tick_starts)) if len(tick_starts) > 1 else np.empty(0)
        stats.update(
            {
                "realtime": realtime,
                "source_rate_hz": float(src.sample_rate_hz),
                "calibration_rate_hz": fs,
                "resampled": not resampler.passthrough,
                "raw_samples": raw_count[0],
                "missed_periods": missed_total,
                "max_missed_in_a_row": max_missed,
                "jitter": _percentiles(intervals - period) if realtime else None,
                "work": _percentiles(work) if realtime else None,
                "stop_attempts": stopper.attempts,
                "stop_confirmed": stopper.confirmed,
                "fault": getattr(exc, "reason", None) if exc is not None else None,
                "fault_message": str(exc) if isinstance(exc, RigFault) else None,
                "interrupted": isinstance(exc, KeyboardInterrupt),
            }
        )
        src_stats = getattr(src, "stats", None)
        if callable(src_stats):
            stats["source"] = src_stats()
        rig_meta = dict(rig.meta)
        origin = rig_meta.pop("work_origin_xy_m", None)
        xy = path[sl].copy()
        if origin is None:  # a real arm: the log's frame is the path's box with 3 cm margins
            lo = path.min(axis=0) - 0.03
            origin = [float(lo[0]), float(lo[1])]
            hi = path.max(axis=0) + 0.03 - lo
            rig_meta.setdefault("size_m", [float(hi[0]), float(hi[1]), float(rig.clearance_m + depth_m)])
            rig_meta.setdefault("objects", [])
            xy = xy - np.asarray(origin)
            planned = path - np.asarray(origin)
        else:
            planned = path - np.asarray(origin)
        meta = {
            "material": {"name": str(calibration.material)},
            **rig_meta,
            "rig": rig.name,
            "work_origin_xy_m": [float(o) for o in origin],
            "depth_m": float(depth_m),
            "sample_rate_hz": fs,
            "zero_offset_measured_n": [float(o) for o in offset],
            "planned_path_xy_m": planned.tolist() if n <= 20000 else None,
            "detector": type(detector).__name__,
            "run_wall_s": time.monotonic() - t_wall0,
            "loop": stats,
        }
        meta = json.loads(json.dumps(meta, default=float))
        return probe_log(
            t_s=tpush[sl].copy(),
            xy_m=xy,
            force_xy=force[sl].copy(),
            force_z_n=fz[sl].copy(),
            gap_m=gap[sl].copy(),
            state=np.array(states[:k_end], dtype=str),
            z=zs[sl].copy(),
            dynamic_grains=dyn[sl].copy(),
            contact_index=contact_index,
            stop_index=stop_index,
            probe_radius_m=float(rig_meta.get("probe_radius_m", DEFAULT_PROBE_RADIUS_M)),
            meta=meta,
        )

    try:
        try:
            src.start()
            _check(arm.move_to((float(path[0, 0]), float(path[0, 1]), z_up)), "move above the start")
            if src.zero() is False:
                raise DeviceProtocolError("the force source refused to zero (bias)")
            restart_stream()
            if n_still > 0:
                zero = Zeroing(n_still=n_still)
                while not zero.is_ready:
                    _, v, _ = next_sample()
                    zero.push(v[0], v[1])
                offset = tuple(float(o) for o in (zero.offset or (0.0, 0.0)))
                log.info("zeroed at rest over %d samples: offset %.4f, %.4f N", n_still, *offset)
            _check(arm.move_to((float(path[0, 0]), float(path[0, 1]), z_down)), "descend to the depth")
            restart_stream()
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=n, desc=f"grains probe {rig.name}", unit="sample", file=sys.stderr)
            _check(arm.servo((float(path[0, 0]), float(path[0, 1]), z_down), period), "servo to sample 0")
            t_first: float | None = None
            for k in range(n):
                backlog = len(pending) > 0
                t, v, w = next_sample()
                t_tick = time.perf_counter()
                tick_starts.append(t_tick)
                if t_first is None:
                    t_first = t
                t_k = (t - t_first) if resampler.passthrough else k * period
                fx, fy = v[0] - offset[0], v[1] - offset[1]
                force[k] = (fx, fy)
                fz[k], gap[k], dyn[k], tpush[k] = v[2], w.gap_m, w.dynamic_grains, t_k
                decision = detector.push(t_k, fx, fy)
                state = str(getattr(decision, "state", ""))
                states[k] = state
                zk = getattr(decision, "z", None)
                if isinstance(zk, int | float):
                    zs[k] = zk
                k_end = k + 1
                if w.touching and contact_index is None:
                    contact_index = k
                if state == "proximity" and stop_index is None:
                    reason = getattr(decision, "alarm_reason", None)
                    if reason == "model_fault":
                        stopper.stop()
                        raise ModelFaultError(f"the detector reported a model fault at sample {k}: stopped")
                    stop_index = k
                    if stop_on_alarm:
                        stopper.stop()
                if bar is not None:
                    bar.update(1)
                if (stop_on_alarm and stop_index is not None) or (stop_on_contact and contact_index is not None):
                    break
                if k + 1 < n:
                    _check(
                        arm.servo((float(path[k + 1, 0]), float(path[k + 1, 1]), z_down), period),
                        f"servo to sample {k + 1}",
                    )
                if realtime:
                    busy = time.perf_counter() - t_tick
                    work.append(busy)
                    if busy > period or backlog:
                        missed_run += 1
                        missed_total += 1
                        max_missed = max(max_missed, missed_run)
                        if missed_run > max_missed_periods:
                            raise LoopOverrunError(
                                f"the loop missed its {1e3 * period:.1f} ms period {missed_run} times in a row "
                                f"(allowed {max_missed_periods})"
                            )
                    else:
                        missed_run = 0
            stopper.stop()
            if retract:
                xr, yr = (float(c) for c in path[max(k_end - 1, 0)])
                _check(arm.move_to((xr, yr, z_up)), "retract")
        except RigFault:
            stopper.stop()
            raise
        except (GrainsError, KeyboardInterrupt):
            stopper.stop()
            raise
        except OSError as e:
            stopper.stop()
            raise DeviceProtocolError(f"the rig's link failed: {e}") from e
        except BaseException:
            stopper.stop()
            raise
    except BaseException as exc:
        partial = finish(exc)
        if isinstance(exc, RigFault):
            exc.log = partial
        raise
    finally:
        if bar is not None:
            bar.close()
        try:
            src.stop()
        except Exception as e:  # noqa: BLE001
            log.warning("stopping the force source failed: %s", e)
    return finish()


class _Plan:
    """What the loop needs of a calibration when there is none yet (calibrating)."""

    def __init__(self, sample_rate_hz: float, material: str) -> None:
        self.sample_rate_hz = float(sample_rate_hz)
        self.material = material
        self.horizon = 2


def calibration_source(
    rig: Rig,
    depth_m: float = 0.04,
    *,
    sample_rate_hz: float = 62.5,
    material: str = "unknown",
    force_limit_n: float = 60.0,
    zero_s: float = 2.0,
    **probe_kw: Any,
) -> Any:
    """A ``source`` for :func:`grains.calibrate` that drives ``rig`` along each planned spiral
    (the same loop, fail-safes and zeroing as :func:`probe`, a fixed ``force_limit_n`` stop
    instead of the GP) and returns its forces: ``grains.calibrate(calibration_source(rig),
    sample_rate_hz=...)`` calibrates on the real arm, in an empty container. The planned
    path starts at (0, 0) and advances along +x: ``origin_xy`` (keyword) shifts it into the
    arm's base frame. ``sample_rate_hz`` must be the calibration's (a faster source is
    resampled to it)."""
    from grains._grains import ForceThresholdDetector

    origin = np.asarray(probe_kw.pop("origin_xy", (0.0, 0.0)), dtype=np.float64)
    plan = _Plan(sample_rate_hz, material)

    def drive(path_xy: np.ndarray) -> np.ndarray:
        path = np.asarray(path_xy, dtype=np.float64) + origin
        run = probe(
            rig,
            plan,
            None,
            None,
            depth_m,
            path_xy=path,
            detector=ForceThresholdDetector(threshold_n=force_limit_n),
            zero_s=zero_s,
            **probe_kw,
        )
        if run.stop_index is not None:
            raise InvalidInputError(
                f"the calibration run stopped at the {force_limit_n:g} N limit (sample {run.stop_index}): "
                "is the container empty?"
            )
        return log_force_xy(run)

    drive.__name__ = f"rig {rig.name}"
    return drive
