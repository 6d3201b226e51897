"""Buried objects and material presets of the test bed."""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from types import MappingProxyType
from typing import Any

from grains import _grains
from grains._errors import NOT_A_NUMBER, InvalidInputError

__all__ = ["BuriedBox", "BuriedCylinder", "BuriedSphere", "MATERIALS", "Material"]


def _floats(name: str, v: Any, n: int, shape: str) -> tuple[float, ...]:
    """``v`` as ``n`` floats, else an InvalidInputError naming ``name`` and its ``shape``."""
    try:
        out = tuple(float(c) for c in v)
    except NOT_A_NUMBER:
        out = ()
    if len(out) != n:
        raise InvalidInputError(f"{name} must be {shape} in metres, got {v!r:.80}") from None
    return out


def _float(name: str, v: Any) -> float:
    """``v`` as a float (not a bool), else an InvalidInputError naming ``name``."""
    try:
        if not isinstance(v, bool):
            return float(v)
    except NOT_A_NUMBER:
        pass
    raise InvalidInputError(f"{name} must be a number, got {v!r:.80}")


def _xy(name: str, v: Any) -> tuple[float, float]:
    x, y = _floats(name, v, 2, "a pair (x, y)")
    return (x, y)


@dataclass(frozen=True)
class BuriedCylinder:
    """A vertical cylinder buried in the bed (the paper's wooden cylinder).

    Parameters
    ----------
    center_xy_m : (float, float)
        Axis position in bed coordinates, m.
    radius_m : float
        Radius, m.
    top_depth_m : float
        Depth of the top face below the nominal surface (the bed's ``fill_height_m``), m.
    height_m : float or None
        Height, m. ``None`` (default): it stands on the floor.
    density_kg_m3 : float or None
        ``None`` (default): fixed in place. A number: a dynamic body of that density.
    """

    center_xy_m: tuple[float, float]
    radius_m: float
    top_depth_m: float
    height_m: float | None = None
    density_kg_m3: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_xy_m", _xy("center_xy_m", self.center_xy_m))

    def _spec(self) -> dict[str, Any]:
        return {"kind": "cylinder", **asdict(self)}

    def distance_m(self, xy: tuple[float, float]) -> float:
        """Plan distance from the point ``xy`` to the cylinder's surface (negative inside)."""
        return math.hypot(xy[0] - self.center_xy_m[0], xy[1] - self.center_xy_m[1]) - self.radius_m


@dataclass(frozen=True)
class BuriedBox:
    """A box with vertical sides, turned by ``yaw_rad`` about the vertical.

    ``size_m`` is (x, y, z) before the turn; ``top_depth_m`` as for :class:`BuriedCylinder`.
    """

    center_xy_m: tuple[float, float]
    size_m: tuple[float, float, float]
    top_depth_m: float
    yaw_rad: float = 0.0
    density_kg_m3: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_xy_m", _xy("center_xy_m", self.center_xy_m))
        object.__setattr__(self, "size_m", _floats("size_m", self.size_m, 3, "(x, y, z)"))

    def _spec(self) -> dict[str, Any]:
        return {"kind": "box", **asdict(self)}

    def distance_m(self, xy: tuple[float, float]) -> float:
        """Plan distance from ``xy`` to the box's sides (negative inside)."""
        dx, dy = xy[0] - self.center_xy_m[0], xy[1] - self.center_xy_m[1]
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        qx, qy = abs(lx) - self.size_m[0] / 2, abs(ly) - self.size_m[1] / 2
        return math.hypot(max(qx, 0.0), max(qy, 0.0)) + min(max(qx, qy), 0.0)


@dataclass(frozen=True)
class BuriedSphere:
    """A sphere; ``top_depth_m`` is the depth of its top point."""

    center_xy_m: tuple[float, float]
    radius_m: float
    top_depth_m: float
    density_kg_m3: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_xy_m", _xy("center_xy_m", self.center_xy_m))

    def _spec(self) -> dict[str, Any]:
        return {"kind": "sphere", **asdict(self)}

    def distance_m(self, xy: tuple[float, float]) -> float:
        """Plan distance from ``xy`` to the sphere's widest section (negative inside)."""
        return math.hypot(xy[0] - self.center_xy_m[0], xy[1] - self.center_xy_m[1]) - self.radius_m


BuriedObject = BuriedCylinder | BuriedBox | BuriedSphere


@dataclass(frozen=True)
class Material:
    """A granular material of the test bed (see :data:`MATERIALS`).

    Attributes
    ----------
    name : str
    grain_diameter_m : float
        Mean simulated grain width (sphere diameter), m.
    diameter_spread : float
        Relative half-width of the uniform size spread.
    density_kg_m3 : float
        Solid density of a grain.
    friction : float
        Coulomb friction coefficient.
    restitution : float
    angular_damping : float
        1/s, a light drag on spinning (Rapier has no rolling resistance: the grains' shapes
        give it, as the corners of real grains do).
    clump_aspect : float or None
        A number: two-sphere clumps of that length/width (cassia seeds, soybeans).
    coarse_grain_factor : float
        Simulated size over real size (sand: 4.5; 1 = true size).
    angular_spheres : (int, int) or None
        Angular grains: rigid clumps of between these many overlapping spheres (2–6), drawn
        once per material from a fixed seed (sand, cat litter). Takes precedence over
        ``clump_aspect``. ``None`` and no ``clump_aspect``: spheres.
    roundness : float or None
        Angular grains: sphere diameter over grain size, 0.4–0.9 (lower is more angular).
    core : float or None
        Angular grains: diameter of a central sphere over grain size (0 or ``None``: none),
        above 1 − 2 × roundness (and grown where a lobe would miss it), so that every lobe
        overlaps it and the clump is one connected body even where its lobes stand apart.
    rolling_friction : float
        μ_r in [0, 1] (0, the presets' value for now: none). Touching grains (and grains on the
        walls and floor) resist rolling and twisting on each other with an elastic-plastic
        torque of at most μ_r R F_n (R their spheres' reduced radius, F_n the normal force): a
        spring up to that torque, then plastic rolling against it. It lets piles of round
        grains stand steeper: sand's slump angle rises from 23.5° to about 30° at μ_r = 0.3.
        It costs settling time: grains roll to rest more slowly.
    rolling_stiffness : float or None
        With rolling friction: the rolling spring's natural frequency over the contacts', in
        (0, 1] (``None``: 0.2). A stiffer spring lets a pair turn less before it rolls
        plastically.
    rolling_damping : float or None
        With rolling friction: the damping ratio of the rolling spring while it holds, in
        [0, 2] (``None``: the contacts' damping ratio, 1). Neither is converged: in sand at
        μ_r 0.3 the slow drag (MV 0.2) moved from 1.97 N to 2.58 N without the damper, and
        the fast one (MV 0.7) from 2.87 to 3.04 N (one packing).
    """

    name: str
    grain_diameter_m: float
    diameter_spread: float
    density_kg_m3: float
    friction: float
    restitution: float
    angular_damping: float
    clump_aspect: float | None
    coarse_grain_factor: float
    angular_spheres: tuple[int, int] | None = None
    roundness: float | None = None
    core: float | None = None
    rolling_friction: float = 0.0
    rolling_stiffness: float | None = None
    rolling_damping: float | None = None

    def __post_init__(self) -> None:
        # A bool is an int in Python, so True would pass as 1.0 below: refused by name here.
        for f in fields(self):
            if isinstance(getattr(self, f.name), bool):
                raise InvalidInputError(f"{f.name} must be a number, got {getattr(self, f.name)!r}")
        if self.angular_spheres is not None:
            try:
                lo, hi = (operator.index(v) for v in self.angular_spheres if not isinstance(v, bool))
            except (TypeError, ValueError):  # not two whole numbers (2.5 is not one)
                raise InvalidInputError(
                    f"angular_spheres must be (min, max), two whole numbers, got {self.angular_spheres!r:.80}"
                ) from None
            object.__setattr__(self, "angular_spheres", (lo, hi))

    @property
    def shape(self) -> str:
        """``"angular"``, ``"clump"`` or ``"sphere"``."""
        if self.angular_spheres is not None:
            return "angular"
        return "clump" if self.clump_aspect is not None else "sphere"

    def _spec(self) -> dict[str, Any]:
        d = asdict(self)
        # No core, no rolling friction and the rolling model's default spring are the
        # defaults: left out, so that the settled beds of materials without them keep the
        # cache names they had before the fields existed.
        for k in ("core", "rolling_friction"):
            if not d[k]:
                del d[k]
        for k in ("rolling_stiffness", "rolling_damping"):
            if d[k] is None:
                del d[k]
        return d


#: The presets for the paper's four granules, by name: ``"sand"`` (angular clumps of 2–3
#: spheres, 6 mm, coarse-grained ×4.5 from real 0.5–1.6 mm silica), ``"cat_litter"`` (angular
#: clumps of 3–4 spheres, 5.5 mm, ×1.1), ``"cassia_seed"`` (two-sphere clumps 4 mm wide, aspect
#: 1.6, ×1.6; smooth), ``"soybean"`` (two-sphere clumps of aspect 1.25, 6 mm, true size; smooth).
#: The values, and the real granule beside each, are those of
#: ``crates/grains-testbed/src/material.rs``.
MATERIALS: Mapping[str, Material] = MappingProxyType(
    {name: Material(**_grains.testbed_material(name)) for name in _grains.testbed_material_names()}
)
