"""The simulated test bed as a rig: a simulated arm and its virtual F/T sensor."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from grains.rig._base import Rig, Wrench

__all__ = ["SimRig", "sim_rig"]


class _SimState:
    def __init__(self, bed: Any, noise_std_n: float, zero_offset_n: tuple[float, float], noise_seed: int) -> None:
        from grains.testbed import SAMPLE_RATE_HZ

        self.bed = bed
        self.fs = float(SAMPLE_RATE_HZ)
        self.noise_std_n = float(noise_std_n)
        self.zero_offset_n = (float(zero_offset_n[0]), float(zero_offset_n[1]))
        self.noise_seed = int(noise_seed)
        self.rng = np.random.default_rng(noise_seed + 0x5EED)
        self.run: Any = None
        self.xyz = (math.nan, math.nan, math.inf)
        self.pending: Wrench | None = None
        self.air_k = 0


class SimArm:
    """The test bed's kinematic probe behind the :class:`~grains.rig.Arm` protocol. The work
    frame is the bed's: x, y from its corner, z = 0 at the settled surface. A move below the
    surface pushes the probe in (``GranularBed.start_run``); each ``servo`` is one physics
    sample (``ProbeRun.advance``). Not real-time: the loop does not check its periods."""

    realtime = False

    def __init__(self, state: _SimState) -> None:
        self._s = state
        self.commands: list[tuple[str, tuple[float, ...]]] = []

    def pose(self) -> tuple[float, float, float]:
        return self._s.xyz

    def move_to(self, xyz: tuple[float, float, float]) -> bool:
        s = self._s
        x, y, z = (float(c) for c in xyz)
        self.commands.append(("move_to", (x, y, z)))
        if z < 0:
            if s.run is None:
                s.run = s.bed.start_run(
                    (x, y),
                    depth_m=-z,
                    noise_std_n=s.noise_std_n,
                    zero_offset_n=s.zero_offset_n,
                    noise_seed=s.noise_seed,
                )
            elif (x, y) != s.xyz[:2]:
                return False  # the bed's probe moves horizontally only through servo
        else:
            s.run = None  # pulled out of the bed
        s.xyz = (x, y, z)
        return True

    def servo(self, xyz: tuple[float, float, float], dt_s: float) -> bool:
        s = self._s
        if s.run is None:
            return False
        x, y, z = (float(c) for c in xyz)
        fx, fy, fz, g, touching, nd = s.run.advance(x, y)
        k = s.run.samples - 1
        s.pending = Wrench(k / s.fs, fx, fy, fz, gap_m=g, touching=bool(touching), dynamic_grains=int(nd))
        s.xyz = (x, y, z)
        return True

    def stop(self) -> bool:
        self.commands.append(("stop", ()))
        return True

    def close(self) -> None:
        pass


class SimSource:
    """The test bed's virtual F/T sensor behind the :class:`~grains.rig.ForceSource` protocol,
    at the bed's 62.5 Hz. Out of the bed it reads the run's offset (and noise); in the bed, the
    sample of the last ``servo``."""

    silence_s = 0.08

    def __init__(self, state: _SimState) -> None:
        self._s = state
        self.sample_rate_hz = state.fs

    def start(self) -> None:
        pass

    def read(self, timeout_s: float) -> Wrench | None:
        s = self._s
        if s.run is None:
            t = s.air_k / s.fs
            s.air_k += 1
            ox, oy = s.zero_offset_n
            if s.noise_std_n > 0:
                ox, oy = (o + s.noise_std_n * float(s.rng.standard_normal()) for o in (ox, oy))
            return Wrench(t, ox, oy)
        w, s.pending = s.pending, None
        return w

    def zero(self) -> bool:
        return True

    def flush(self) -> None:
        self._s.pending = None

    def stop(self) -> None:
        pass


class SimRig(Rig):
    """A :class:`~grains.rig.Rig` on a :class:`grains.testbed.GranularBed`."""


def sim_rig(
    bed: Any,
    *,
    noise_std_n: float = 0.0,
    zero_offset_n: tuple[float, float] = (0.0, 0.0),
    noise_seed: int = 0,
    clearance_m: float = 0.02,
) -> SimRig:
    """The rig of a test bed: ``grains.probe(sim_rig(bed), cal, start, end, depth)`` runs the
    same loop as a real arm, and gives the log ``bed.run_probe`` gives for the same path."""
    from grains.testbed import PROBE_RADIUS_M

    bed.settle()
    st = _SimState(bed, noise_std_n, zero_offset_n, noise_seed)
    meta = {
        "material": bed.material._spec(),
        "size_m": list(bed.size_m),
        "fill_height_m": bed.fill_height_m,
        "surface_height_m": bed.surface_height_m_,
        "seed": bed.seed,
        "objects": [o._spec() for o in bed.objects],
        "buried_after_settling": [o._spec() for o in bed.buried_],
        "noise_std_n": float(noise_std_n),
        "zero_offset_n": [float(v) for v in zero_offset_n],
        "noise_seed": int(noise_seed),
        "probe_radius_m": PROBE_RADIUS_M,
        "n_grains": bed.n_grains_,
        "work_origin_xy_m": [0.0, 0.0],
    }
    return SimRig(
        arm=SimArm(st),
        source=SimSource(st),
        surface_z_m=0.0,
        clearance_m=clearance_m,
        name=f"sim:{bed.material.name}",
        meta=meta,
    )
