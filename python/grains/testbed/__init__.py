"""The granular test bed: a Rapier 3-D particle bed, a probe and a virtual F/T sensor.

Users cannot bury a landmine to try a detector; this bed gives honest force streams from
real (simulated) granular physics::

    import grains
    from grains.testbed import GranularBed, BuriedCylinder, spiral_towards

    bed = GranularBed(material="sand", objects=[
        BuriedCylinder(center_xy_m=(0.20, 0.07), radius_m=0.02, top_depth_m=0.01)])
    path = spiral_towards((0.05, 0.07), (0.20, 0.07))
    traj = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.2)
    det = grains.ProximityDetector(threshold=3.9, period_samples=traj.period_samples)
    log = bed.run_probe(path, depth_m=0.04, detector=det)
    print(log.sensing_range_m, log.collided)
    grains.plots.plot_top_view(log, bed=bed, path="run.png")

Names: :class:`GranularBed`, :class:`BuriedCylinder`, :class:`BuriedBox`,
:class:`BuriedSphere`, :class:`ProbeLog` (from :mod:`grains.probelog`), :data:`MATERIALS`,
:func:`spiral_towards`. Figures of a run are in :mod:`grains.plots`. A bed steps on every
core the process may use; :func:`set_threads` (or the environment variable
``GRAINS_TESTBED_THREADS``) sets how many, and the physics is the same on any number.

The bed needs the extension built with the cargo feature ``testbed``.
"""

from __future__ import annotations

from grains import _grains

if not hasattr(_grains, "SettledBed"):  # pragma: no cover
    raise ImportError(
        "grains.testbed needs the extension built with the 'testbed' feature: maturin develop --release -F testbed"
    )

from grains._threads import THREADS_ENV, _from_environment, set_threads, threads  # noqa: E402
from grains.probelog import ProbeLog  # noqa: E402
from grains.testbed._bed import (  # noqa: E402
    BED_MODEL,
    DEFAULT_FILL_HEIGHT_M,
    DEFAULT_SIZE_M,
    PROBE_RADIUS_M,
    SAMPLE_RATE_HZ,
    GranularBed,
    SlumpReport,
    spiral_towards,
)
from grains.testbed._objects import (  # noqa: E402
    MATERIALS,
    BuriedBox,
    BuriedCylinder,
    BuriedSphere,
    Material,
)

_from_environment()

__all__ = [
    "BED_MODEL",
    "BuriedBox",
    "BuriedCylinder",
    "BuriedSphere",
    "DEFAULT_FILL_HEIGHT_M",
    "DEFAULT_SIZE_M",
    "GranularBed",
    "MATERIALS",
    "Material",
    "PROBE_RADIUS_M",
    "ProbeLog",
    "SAMPLE_RATE_HZ",
    "SlumpReport",
    "THREADS_ENV",
    "set_threads",
    "spiral_towards",
    "threads",
]
