"""The test bed's own evidence: each preset measured against bands from granular physics.

``grains validate-bed`` runs these checks and writes ``docs/testbed-validation-full.md``
(``--quick``: ``docs/testbed-validation.md``). Each
check measures the bed the way a laboratory would measure the granule (a slump test, a drag at
depth, a settled packing), and compares the figure with a band from the literature. The bands
are targets to approach honestly, not parameters to fit: none of them is a sensing range.

Every check is a function of a bed (or a material) that returns a :class:`Check`; ``run``
collects them for one material under a :class:`Profile` (``QUICK``: the quick page and CI's
short runs; ``FULL``: the full page).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from grains._errors import InvalidInputError
from grains.testbed._bed import _C, BED_MODEL, PROBE_RADIUS_M, GranularBed
from grains.testbed._objects import MATERIALS, BuriedCylinder, Material
from grains.testbed.checks import V_MAX_M_S, straight_path, wedge_reach_m

__all__ = [
    "BANDS",
    "Check",
    "FULL",
    "Profile",
    "QUICK",
    "q6_median",
    "packing_fraction",
    "render_markdown",
    "repose_angle_deg",
    "run",
]

#: Probe diameter, m.
PROBE_D_M = 2 * PROBE_RADIUS_M
#: Where the checks' straight drags start along x, m.
_DRAG_X0_M = 0.04
G = 9.81


@dataclass(frozen=True)
class Band:
    """A target band [lo, hi] (either may be None: one-sided) and where it comes from."""

    lo: float | None
    hi: float | None
    source: str

    def holds(self, v: float) -> bool:
        return bool(np.isfinite(v) and (self.lo is None or v >= self.lo) and (self.hi is None or v <= self.hi))

    def text(self, unit: str = "") -> str:
        u = unit if unit in ("°", "%") else (f" {unit}" if unit else "")
        if self.lo is not None and self.hi is not None:
            return f"{self.lo:g}–{self.hi:g}{u}"
        if self.lo is not None:
            return f"≥ {self.lo:g}{u}"
        return f"≤ {self.hi:g}{u}"


_SRC_DRAG = "lateral earth pressure on a pile, η ≈ 1.5 K_p (Broms 1964) and small-scale drag tests"
_SRC_ALBERT = "slow drag in granular media, F ∝ d h² independent of speed (Albert et al., PRL 82, 205, 1999)"
_SRC_REPOSE = "angle of repose of the real granule (review: Al-Hashemi & Al-Amoudi, Powder Technol. 330, 2018)"
_SRC_PACK = "random loose to random close packing, 0.55–0.64 (Onoda & Liniger 1990; Scott & Kilgour 1969)"
_SRC_Q6 = "bond order q6: FCC 0.57, HCP 0.48, random packings ≈ 0.3–0.4 (Steinhardt, Nelson & Ronchetti 1983)"
_SRC_WEDGE = "passive Rankine wedge, reach h·tan(45° + φ/2), φ the measured angle of repose"
_SRC_NUM = "numerical convergence of the soft-step contact solver"

#: The bands of issue 11, per check and material.
BANDS: dict[str, dict[str, Band]] = {
    "drag_coefficient": {
        "sand": Band(4, 10, _SRC_DRAG),
        "cat_litter": Band(5, 10, _SRC_DRAG),
        "cassia_seed": Band(3, 6, _SRC_DRAG),
        "soybean": Band(3, 6, _SRC_DRAG),
    },
    "depth_exponent": {m: Band(1.8, 2.2, _SRC_ALBERT) for m in MATERIALS},
    "speed_independence": {m: Band(None, 0.10, _SRC_ALBERT) for m in MATERIALS},
    "convergence_substeps": {m: Band(None, 0.05, _SRC_NUM) for m in MATERIALS},
    "convergence_stiffness": {m: Band(None, 0.05, _SRC_NUM) for m in MATERIALS},
    "convergence_packing": {m: Band(None, 0.05, _SRC_NUM) for m in MATERIALS},
    "mean_overlap": {m: Band(None, 0.005, _SRC_NUM) for m in MATERIALS},
    "repose_angle": {
        "sand": Band(30, 35, _SRC_REPOSE),
        "cat_litter": Band(33, 40, _SRC_REPOSE),
        "cassia_seed": Band(25, 30, _SRC_REPOSE),
        "soybean": Band(23, 29, _SRC_REPOSE),
    },
    "packing_fraction": {m: Band(0.58, 0.64, _SRC_PACK) for m in MATERIALS},
    "q6_median": {m: Band(None, 0.45, _SRC_Q6) for m in MATERIALS},
    "wedge_reach": {m: Band(0.8, 1.2, _SRC_WEDGE) for m in MATERIALS},
    "force_fluctuation": {m: Band(None, 0.05, "target of issue 11 (a 10–25 % rise must stand out)") for m in MATERIALS},
    "cylinder_ratio": {m: Band(1.2, None, "issue 11: the jam must be felt 2–4 cm ahead") for m in MATERIALS},
}


@dataclass(frozen=True)
class Check:
    """One measured figure beside its band."""

    name: str
    material: str
    value: float
    band: Band
    unit: str
    what: str
    detail: str = ""

    @property
    def passed(self) -> bool:
        return self.band.holds(self.value)


@dataclass(frozen=True)
class Profile:
    """How long the checks run: the bed, the drags and the number of packings."""

    name: str
    bed_size_m: tuple[float, float, float] = (0.16, 0.12, 0.09)
    fill_height_m: float = 0.065
    #: Length of the drags of the drag checks (drag coefficient, fluctuation, speed, depth,
    #: convergence), m.
    drag_length_m: float = 0.04
    #: The bed those drags (and the wedge's) run in; None: ``bed_size_m``. A drag long enough to
    #: be steady needs a longer bed than the one the packing and the cylinder are measured in.
    drag_bed_size_m: tuple[float, float, float] | None = None
    #: Travel from the drag's start over which its force is averaged, m; None: the second half.
    drag_window_m: tuple[float, float] | None = None
    #: Length of the drag before the failure front is taken, m; None: ``drag_length_m``.
    wedge_length_m: float | None = None
    depths_m: tuple[float, ...] = (0.025, 0.035, 0.045)
    cylinder_packings: int = 1
    #: Packings (seeds 0, 1, ...) the speed independence and the depth exponent are measured
    #: on: one packing resolves about ±6 % (the page's note), and the figure is their mean.
    drag_packings: int = 1
    #: Packings the two convergence checks are measured on: the drags at N and 2N substeps are
    #: of the same packing; the stiff bed is settled anew from each seed, another packing.
    convergence_packings: int = 1
    #: Packings of the slump column the angle of repose is measured on (its figure is their mean).
    seeds: tuple[int, ...] = (0,)
    column_m: tuple[float, float, float] = (0.06, 0.08, 0.06)
    checks: tuple[str, ...] = tuple(BANDS)

    def __post_init__(self) -> None:
        for name in ("cylinder_packings", "drag_packings", "convergence_packings"):
            n = getattr(self, name)
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise InvalidInputError(f"{name} must be a whole number of packings >= 1, got {n!r}")
        if self.drag_window_m is not None:
            lo, hi = self.drag_window_m
            if not (0 <= lo < hi <= self.drag_length_m):
                raise InvalidInputError(
                    f"drag_window_m must lie within the drag (0–{self.drag_length_m} m) and be "
                    f"ordered, got {self.drag_window_m!r}"
                )
        bed_x = self.drag_bed_size[0]
        for name, length in (("drag_length_m", self.drag_length_m), ("wedge_length_m", self.wedge_length)):
            if not length < bed_x - _DRAG_X0_M - PROBE_RADIUS_M:
                raise InvalidInputError(f"{name} = {length} m does not fit in a bed {bed_x} m long")

    @property
    def drag_bed_size(self) -> tuple[float, float, float]:
        """Size of the bed the drag checks (and the wedge's) run in, m."""
        return self.drag_bed_size_m or self.bed_size_m

    @property
    def wedge_length(self) -> float:
        """Length of the drag before the failure front is taken, m."""
        return self.drag_length_m if self.wedge_length_m is None else self.wedge_length_m

    @property
    def window_text(self) -> str:
        """Where along its drag a drag's force is averaged, in words."""
        n = f"a {100 * self.drag_length_m:g} cm drag"
        if self.drag_window_m is None:
            return f"the second half of {n}"
        lo, hi = self.drag_window_m
        return f"{100 * lo:g}–{100 * hi:g} cm of travel in {n}"

    def bed(self, material: str | Material, seed: int = 0, sim: Mapping[str, float] | None = None) -> GranularBed:
        """The profile's bed of ``material`` (not settled yet). Seed 0 is the checks' bed, and
        is shipped with the package (``grains.testbed._bed.shipped_beds``)."""
        return GranularBed(
            material=material, size_m=self.bed_size_m, fill_height_m=self.fill_height_m, seed=seed, sim=sim
        )

    def drag_bed(self, material: str | Material, seed: int = 0, sim: Mapping[str, float] | None = None) -> GranularBed:
        """The bed of the drag checks (not settled yet): :meth:`bed` unless the profile drags in
        a bed of its own (``drag_bed_size_m``), filled as high."""
        return GranularBed(
            material=material, size_m=self.drag_bed_size, fill_height_m=self.fill_height_m, seed=seed, sim=sim
        )


QUICK = Profile("quick", drag_length_m=0.03, depths_m=(0.025, 0.045), cylinder_packings=1)
#: The full profile drags 12 cm in a bed 28 cm long and averages over 6–11 cm of travel: in the
#: 16 cm bed a drag ends 9 cm from the far wall, and at MV 0.7 the force was still rising after
#: 3 cm (sand: fast over slow +3 % over 1.5–3 cm of travel, +13 % over 6–11 cm, 3 packings).
FULL = Profile(
    "full",
    drag_length_m=0.12,
    drag_bed_size_m=(0.28, 0.12, 0.09),
    drag_window_m=(0.06, 0.11),
    wedge_length_m=0.04,
    cylinder_packings=5,
    drag_packings=3,
    convergence_packings=3,
    seeds=(0, 1, 2),
)


# -- packing -----------------------------------------------------------------------------------


def _interior(bed: GranularBed, margin_d: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Mask of grains whose centres are at least ``margin_d`` grains from the walls, the floor
    and the surface; and the box (lo, hi) it covers."""
    p, _, _ = bed.grains_()
    d = bed.material.grain_diameter_m
    m = margin_d * d
    lo = np.array([m, m, m])
    hi = np.array([bed.size_m[0] - m, bed.size_m[1] - m, bed.surface_height_m_ - m])
    inside = np.all((p >= lo) & (p <= hi), axis=1)
    return inside, np.stack([lo, hi])


def packing_fraction(bed: GranularBed) -> float:
    """Solid fraction of the settled bed away from its walls, floor and surface: the solid
    volume of the grains whose centres lie in an interior box over the box's volume (grains cut
    by the box's faces count whole or not at all; the errors cancel on average)."""
    inside, (lo, hi) = _interior(bed)
    return float(bed.grain_volumes_()[inside].sum() / np.prod(hi - lo))


#: Points of the packing check's Monte Carlo solid fraction: a standard error of 0.0005.
SOLID_FRACTION_POINTS = 1_000_000


def solid_fraction_se(phi: float, n_points: int = SOLID_FRACTION_POINTS) -> float:
    """The standard error of a Monte Carlo solid fraction ``phi`` over ``n_points`` points."""
    return math.sqrt(phi * (1 - phi) / n_points)


def solid_fraction(bed: GranularBed, n_points: int = SOLID_FRACTION_POINTS, seed: int = 0) -> tuple[float, float]:
    """The solid fraction of the interior box of :func:`packing_fraction` by Monte Carlo over
    ``n_points`` random points: (net, counted). ``net`` is the share of the box inside some
    grain, each place once: the figure a bed of hard grains, which cannot overlap, is compared
    with. ``counted`` counts a place where two grains overlap twice, as a sum of the grains'
    volumes does; ``counted - net`` is the share of the box where soft contacts overlap. Each
    has a standard error of about sqrt(φ(1 − φ)/n_points), 0.0005 at the default."""
    if isinstance(n_points, bool) or not isinstance(n_points, int) or not 1 <= n_points <= 10**9:
        raise InvalidInputError(f"n_points must be a whole number from 1 to 10**9, got {n_points!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**64:
        raise InvalidInputError(f"seed must be a whole number from 0 to 2**64 - 1, got {seed!r}")
    _, (lo, hi) = _interior(bed)
    net, counted = bed._require_settled("solid_fraction").solid_fraction(
        tuple(map(float, lo)), tuple(map(float, hi)), n_points, seed
    )
    return float(net), float(counted)


def _sph_harm_6(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Y_6^m(θ, φ) for m = -6..6, (13, N) complex (θ polar, φ azimuth)."""
    from scipy import special

    ms = np.arange(-6, 7)
    if hasattr(special, "sph_harm_y"):
        return np.stack([special.sph_harm_y(6, m, theta, phi) for m in ms])
    return np.stack([special.sph_harm(m, 6, phi, theta) for m in ms])  # pragma: no cover (old scipy)


def q6_values(positions: np.ndarray, cutoff_m: float) -> np.ndarray:
    """Local bond order q6 (Steinhardt, Nelson & Ronchetti 1983) of every point: the bonds are
    the pairs closer than ``cutoff_m``; NaN for a point without neighbours. An FCC crystal
    gives 0.575, HCP 0.485; random packings 0.3–0.4."""
    from scipy.spatial import cKDTree

    p = np.asarray(positions, float)
    n = len(p)
    pairs = cKDTree(p).query_pairs(cutoff_m, output_type="ndarray")
    if len(pairs) == 0:
        return np.full(n, np.nan)
    i, j = pairs[:, 0], pairs[:, 1]
    v = p[j] - p[i]
    r = np.linalg.norm(v, axis=1)
    theta = np.arccos(np.clip(v[:, 2] / r, -1, 1))
    phi = np.arctan2(v[:, 1], v[:, 0])
    # Y_6^m of the bond i->j; the bond j->i is its inverse, and Y_6^m(-u) = Y_6^m(u) (l even).
    y = _sph_harm_6(theta, phi)
    acc = np.zeros((n, 13), complex)
    np.add.at(acc, i, y.T)
    np.add.at(acc, j, y.T)
    cnt = np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        q = np.sqrt(4 * np.pi / 13 * np.sum(np.abs(acc / cnt[:, None]) ** 2, axis=1))
    q[cnt == 0] = np.nan
    return q


def q6_median(bed: GranularBed, cutoff_d: float = 1.2) -> float:
    """Median q6 (:func:`q6_values`) of the grains away from the walls, floor and surface, the
    bonds reaching ``cutoff_d`` mean grain lengths."""
    p, _, d = bed.grains_()
    length = float(np.mean(d)) * (bed.material.clump_aspect or 1.0)
    inside, _ = _interior(bed)
    q = q6_values(p, cutoff_d * length)[inside]
    return float(np.nanmedian(q)) if np.isfinite(q).any() else float("nan")


# -- slump -------------------------------------------------------------------------------------


def repose_angle_deg(positions: np.ndarray, d: float, width_m: float) -> float:
    """Angle of the slope a slump left: the top of the grains in bins one grain long along x
    (over the middle of the channel, 1.5 grains from each side wall), and a straight line fitted
    to the bins between 20 % and 80 % of the highest top."""
    y0 = width_m / 2
    sel = np.abs(positions[:, 1] - y0) < y0 - 1.5 * d
    x, top = positions[sel, 0], positions[sel, 2] + d / 2
    edges = np.arange(0.0, x.max() + d, d)
    idx = np.digitize(x, edges) - 1
    h = np.zeros(len(edges))
    np.maximum.at(h, idx, top)
    keep = (h > 0.2 * h.max()) & (h < 0.8 * h.max())
    if keep.sum() < 3:
        return float("nan")
    slope = np.polyfit(edges[keep] + d / 2, h[keep], 1)[0]
    return float(np.degrees(np.arctan(-slope)))


def _column(material: Material, profile: Profile, seed: int) -> GranularBed:
    lx, ly, h = profile.column_m
    return GranularBed(material=material, size_m=(lx, ly, h * 1.5), fill_height_m=h, seed=seed)


def check_repose(material: Material, profile: Profile) -> Check:
    angles = []
    for s in profile.seeds:
        col = _column(material, profile, s)
        p = col.slump(run_out_m=0.15)
        angles.append(repose_angle_deg(p, material.grain_diameter_m, profile.column_m[1]))
    a = float(np.mean(angles))
    lx, ly, h = profile.column_m
    return Check(
        "repose_angle",
        material.name,
        a,
        BANDS["repose_angle"][material.name],
        "°",
        "angle of repose (slump test)",
        f"dam break of a {lx * 100:g} × {ly * 100:g} × {h * 100:g} cm column onto a rough floor, "
        + _packings_text(angles, "°", 1),
    )


# -- drags -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Drag:
    """The force along one straight drag, over the profile's window of travel."""

    travel_m: np.ndarray
    force_n: np.ndarray

    def mean(self) -> float:
        return float(self.force_n.mean())

    def trend_per_cm(self) -> float:
        """The least-squares slope of |f| against travel over the window, as a share of its mean
        per cm of travel (0: steady)."""
        return float(np.polyfit(self.travel_m, self.force_n, 1)[0] * 0.01 / self.mean())


def _drag(profile: Profile, bed: GranularBed, depth_m: float, speed_m_s: float, y: float) -> _Drag:
    """|f| along a straight drag of ``profile.drag_length_m`` from ``_DRAG_X0_M``, over the
    profile's window of travel (the second half of the drag if it has none), N."""
    path = straight_path(_DRAG_X0_M, _DRAG_X0_M + profile.drag_length_m, y, speed_m_s)
    log = bed.run_probe(path, depth_m=depth_m, progress=False)
    f = log.force_magnitude_n
    travel = log.xy_m[:, 0] - _DRAG_X0_M
    if profile.drag_window_m is None:
        sel = np.arange(len(f)) >= len(f) // 2
    else:
        lo, hi = profile.drag_window_m
        sel = (travel >= lo) & (travel <= hi)
    return _Drag(travel[sel], f[sel])


def _rel(a: float, b: float) -> float:
    return abs(a - b) / (0.5 * (a + b))


def _convergence(
    a: Sequence[float], b: Sequence[float], at: tuple[str, str], symbol: str = "F", unit: str = " N"
) -> tuple[float, str]:
    """How far the mean of a figure (by default the drag) moves from one setting (``a``, one
    value per packing) to another (``b``, one per packing of the same seeds), and its detail:
    |mean b − mean a| over their midpoint, beside each packing's change over that midpoint,
    whose mean it is (signed), and the 95 % interval of that mean (Student's t over the
    packings, the independent samples). Opposite changes cancel, as noise should; a mean of
    absolute changes would read noise as a change."""
    if len(a) != len(b) or not a:
        raise ValueError("one value per packing at each setting")
    if len(a) == 1:
        return _rel(a[0], b[0]), f"{symbol} = {a[0]:.3f}{unit} at {at[0]}, {b[0]:.3f}{unit} at {at[1]}"
    ma, mb = float(np.mean(a)), float(np.mean(b))
    mid = 0.5 * (ma + mb)
    changes = [100 * (y - x) / mid for x, y in zip(a, b, strict=True)]
    values = "; ".join(f"{x:.3f}, {y:.3f}" for x, y in zip(a, b, strict=True))
    return _rel(ma, mb), (
        f"{symbol} = {values}{unit} at {at[0]}, {at[1]}; mean {ma:.3f} → {mb:.3f}{unit}; changes over the mean, "
        + _over_packings(changes, " %", 1, signed=True)
    )


def run(
    material: str | Material,
    profile: Profile = QUICK,
    *,
    only: Sequence[str] | None = None,
    log: Callable[[str], None] | None = None,
) -> list[Check]:
    """Every check of ``profile`` (or those named in ``only``) for one material."""
    mat = MATERIALS[material] if isinstance(material, str) else material
    names = [c for c in profile.checks if only is None or c in only]
    say = log or (lambda _s: None)
    out: list[Check] = []
    y = profile.bed_size_m[1] / 2
    y_drag = profile.drag_bed_size[1] / 2  # the drag bed's middle
    h = 0.04
    v_slow, v_fast = 0.2 * V_MAX_M_S, 0.7 * V_MAX_M_S
    # The convergence checks' packings, and the contact frequency f they double.
    packings = range(profile.convergence_packings)
    f_labels = (f"{float(_C['contact_hz']):g} Hz", f"{2 * float(_C['contact_hz']):g} Hz")
    t0 = time.monotonic()
    beds: dict[tuple[tuple[float, float, float], int], GranularBed] = {}

    def settled_bed(drag: bool, seed: int) -> GranularBed:
        """The profile's bed (or its drag bed) of packing ``seed``, settled once for every check
        that uses it."""
        key = (profile.drag_bed_size if drag else profile.bed_size_m, seed)
        if key not in beds:
            b = (profile.drag_bed if drag else profile.bed)(mat, seed=seed).settle()
            beds[key] = b
            size = f"{b.size_m[0] * 100:g} × {b.size_m[1] * 100:g} cm"
            say(f"{mat.name}: bed {size}, packing {seed}, {b.n_grains_} grains settled ({time.monotonic() - t0:.0f} s)")
        return beds[key]

    def packing(seed: int) -> GranularBed:
        return settled_bed(False, seed)

    def drag_packing(seed: int) -> GranularBed:
        return settled_bed(True, seed)

    stiff_beds: dict[int, GranularBed] = {}

    def stiff_packing(seed: int) -> GranularBed:
        """The drag bed of packing ``seed`` settled with contacts twice as stiff, once for every
        check that uses it: stiffer contacts change how deep the grains sink into each other
        under their weight, so the stiff bed is settled anew (a packing of its own) with the
        substeps to keep ω·h as it is at 2N."""
        if seed not in stiff_beds:
            stiff_beds[seed] = profile.drag_bed(mat, seed=seed, sim=stiff_contacts(2)).settle()
        return stiff_beds[seed]

    drags: dict[tuple[int, float, float], _Drag] = {}

    def drag(seed: int, depth_m: float, speed_m_s: float) -> _Drag:
        """The drag in the drag bed of packing ``seed``, made once for every check that uses it."""
        key = (seed, depth_m, speed_m_s)
        if key not in drags:
            drags[key] = _drag(profile, drag_packing(seed), depth_m, speed_m_s, y_drag)
        return drags[key]

    bed = packing(0)
    settled = f"bed {profile.bed_size_m[0] * 100:g} × {profile.bed_size_m[1] * 100:g} cm, {bed.n_grains_} grains"
    if "packing_fraction" in names:
        # The band is of hard grains, which cannot overlap: the figure is the volume the grains
        # fill, each place once. A sum of the grains' volumes (the bed's mass: ρ_bulk) counts the
        # soft contacts' overlap twice.
        net, counted = solid_fraction(bed)
        phi = packing_fraction(bed)
        se = solid_fraction_se(net)
        out.append(
            Check(
                "packing_fraction",
                mat.name,
                net,
                BANDS["packing_fraction"][mat.name],
                "",
                "packing fraction, net of the grains' overlap",
                f"{settled}; the share of {SOLID_FRACTION_POINTS:,} random points in the interior box inside a grain "
                f"(± {se:.4f}); the grains' volumes over the box {phi:.3f} (whole grains by their centres), "
                f"{counted:.3f} (the same points, an overlap counted twice): the overlap fills "
                f"{100 * (counted - net):.2f} % of the box",
            )
        )
    if "q6_median" in names:
        out.append(
            Check(
                "q6_median",
                mat.name,
                q6_median(bed),
                BANDS["q6_median"][mat.name],
                "",
                "bond order q6, median",
                settled,
            )
        )
    if "mean_overlap" in names:
        mean, worst, n = bed._settled.overlap_stats()
        out.append(
            Check(
                "mean_overlap",
                mat.name,
                mean,
                BANDS["mean_overlap"][mat.name],
                "d",
                "mean overlap of touching grains",
                f"{n} touching sphere pairs, largest {100 * worst:.1f} % of d",
            )
        )
    slow = None
    convergence = {"convergence_substeps", "convergence_stiffness"} & set(names)
    if {"drag_coefficient", "force_fluctuation", "speed_independence", *convergence} & set(names):
        slow = drag(0, h, v_slow)
        say(f"{mat.name}: drag at MV 0.2: {slow.mean():.3f} N ({time.monotonic() - t0:.0f} s)")
    if "drag_coefficient" in names and slow is not None:
        rho_bulk = packing_fraction(drag_packing(0)) * mat.density_kg_m3
        eta = slow.mean() / (rho_bulk * G * PROBE_D_M * h**2)
        out.append(
            Check(
                "drag_coefficient",
                mat.name,
                float(eta),
                BANDS["drag_coefficient"][mat.name],
                "",
                "drag coefficient η = F/(ρ_bulk g d h²)",
                f"F = {slow.mean():.3f} N at h = 4 cm, MV 0.2, over {profile.window_text}; "
                f"ρ_bulk = {rho_bulk:.0f} kg/m³",
            )
        )
    if "force_fluctuation" in names and slow is not None:
        out.append(
            Check(
                "force_fluctuation",
                mat.name,
                float(slow.force_n.std() / slow.mean()),
                BANDS["force_fluctuation"][mat.name],
                "",
                "force fluctuation sd/mean at 62.5 Hz",
                f"{len(slow.force_n)} samples at MV 0.2 over {profile.window_text}",
            )
        )
    if "speed_independence" in names and slow is not None:
        speed_drags = []
        for k in range(profile.drag_packings):
            speed_drags.append((drag(k, h, v_slow), drag(k, h, v_fast)))
            say(f"{mat.name}: speed, packing {k}: {speed_drags[-1][0].mean():.3f}, {speed_drags[-1][1].mean():.3f} N")
        pairs = [(a.mean(), b.mean()) for a, b in speed_drags]
        rels = [_rel(a, b) for a, b in pairs]
        per = "; ".join(f"{a:.3f}, {b:.3f}" for a, b in pairs)
        if len(pairs) == 1:
            detail = f"F = {pairs[0][0]:.3f} N at MV 0.2, {pairs[0][1]:.3f} N at MV 0.7"
        else:
            detail = f"F = {per} N at MV 0.2, 0.7; {_over_packings([100 * r for r in rels], ' %', 1)}"
        # Whether the drags were steady over the window: a drag still rising there is measured
        # at one travel, not at a speed (the fast drag kept rising in the 16 cm bed).
        trends = [(a.trend_per_cm(), b.trend_per_cm()) for a, b in speed_drags]
        slow_t, fast_t = (100 * float(np.mean(t)) for t in zip(*trends, strict=True))
        detail += (
            f"; over {profile.window_text}; the force's trend there {slow_t:+.1f} %/cm at MV 0.2, "
            f"{fast_t:+.1f} %/cm at MV 0.7" + ("" if len(trends) == 1 else " (mean over the packings)")
        )
        out.append(
            Check(
                "speed_independence",
                mat.name,
                float(np.mean(rels)),
                BANDS["speed_independence"][mat.name],
                "",
                "speed independence, |F(0.2) − F(0.7)| / mean",
                detail,
            )
        )
    if "depth_exponent" in names:
        alphas, rows = [], []
        for k in range(profile.drag_packings):
            forces = [drag(k, z, 0.04).mean() for z in profile.depths_m]
            alphas.append(float(np.polyfit(np.log(profile.depths_m), np.log(forces), 1)[0]))
            rows.append(", ".join(f"{f:.3f}" for f in forces))
        alpha = float(np.mean(alphas))
        out.append(
            Check(
                "depth_exponent",
                mat.name,
                alpha,
                BANDS["depth_exponent"][mat.name],
                "",
                "depth exponent of the slow drag",
                "F = "
                + "; ".join(rows)
                + " N at h = "
                + ", ".join(f"{z * 100:g}" for z in profile.depths_m)
                + f" cm, 0.04 m/s, over {profile.window_text}"
                + ("" if len(alphas) == 1 else f"; {_over_packings(alphas, '', 2)}"),
            )
        )
        say(f"{mat.name}: depth exponent {alpha:.2f} ({time.monotonic() - t0:.0f} s)")
    if convergence and slow is not None:
        # The stiff beds are compared at 2N, so either check needs the 2N drags.
        at_n = [drag(k, h, v_slow).mean() for k in packings]
        at_2n = []
        for k in packings:
            fine = drag_packing(k).with_sim(
                substeps=2 * int(_C["substeps"]), settle_substeps=2 * int(_C["settle_substeps"])
            )
            at_2n.append(_drag(profile, fine, h, v_slow, y_drag).mean())
            say(f"{mat.name}: convergence, packing {k}: {at_n[k]:.3f} N at N, {at_2n[k]:.3f} N at 2N")
        n_per_s = int(_C["substeps"] / _C["dt_s"])
        value, detail = _convergence(at_n, at_2n, (f"{n_per_s}/s", "twice that"))
        if "convergence_substeps" in names:
            out.append(
                Check(
                    "convergence_substeps",
                    mat.name,
                    value,
                    BANDS["convergence_substeps"][mat.name],
                    "",
                    "convergence: N vs 2N substeps per second",
                    detail,
                )
            )
        if "convergence_stiffness" in names:
            # The stiff bed's probing steps are halved with the contact period, so that
            # collision detection comes as often per contact period (at 1000 Hz and 16 ms steps
            # the contacts go stale between detections and the grains around the probe
            # fluidize: SimSettings' table).
            at_2f = []
            for k in packings:
                at_2f.append(_drag(profile, stiff_packing(k), h, v_slow, y_drag).mean())
                say(f"{mat.name}: convergence, packing {k}: {at_2f[k]:.3f} N at 2f")
            value, detail = _convergence(at_2n, at_2f, f_labels)
            out.append(
                Check(
                    "convergence_stiffness",
                    mat.name,
                    value,
                    BANDS["convergence_stiffness"][mat.name],
                    "",
                    "convergence: contact frequency f vs 2f (at 2N)",
                    f"{detail} (settled at 2f: another packing"
                    + ("" if len(at_2f) == 1 else " per seed, so each change is of two packings")
                    + f"; probed in {1e3 * float(_C['dt_s']) / 2:g} ms steps)",
                )
            )
        say(f"{mat.name}: convergence ({time.monotonic() - t0:.0f} s)")
    if "convergence_packing" in names:
        # The drag is over ρ_bulk in η, so a packing that moves with the contacts' stiffness
        # moves the drag by about as much through the bed's weight alone: the drag's 5 % band.
        phi_f = [solid_fraction(drag_packing(k))[0] for k in packings]
        phi_2f = [solid_fraction(stiff_packing(k))[0] for k in packings]
        value, detail = _convergence(phi_f, phi_2f, f_labels, symbol="φ", unit="")
        size = f"{profile.drag_bed_size[0] * 100:g} × {profile.drag_bed_size[1] * 100:g} cm"
        se = max(solid_fraction_se(p) for p in (*phi_f, *phi_2f))
        out.append(
            Check(
                "convergence_packing",
                mat.name,
                value,
                BANDS["convergence_packing"][mat.name],
                "",
                "convergence: packing fraction (net) settled at contact frequency f vs 2f",
                f"{detail}; each drag bed ({size}) against one settled at 2f from its own seed; "
                f"{SOLID_FRACTION_POINTS:,} points each (± {se:.4f})",
            )
        )
        say(f"{mat.name}: packing convergence ({time.monotonic() - t0:.0f} s)")
    repose = None
    if "repose_angle" in names or "wedge_reach" in names:
        repose = check_repose(mat, profile)
        say(f"{mat.name}: repose {repose.value:.1f}° ({time.monotonic() - t0:.0f} s)")
        if "repose_angle" in names:
            out.append(repose)
    if "wedge_reach" in names and repose is not None:
        # The dynamic region reaches 2.5 depths and 2 grains ahead, so the front is not cut off by it.
        wedge_bed = drag_packing(0)
        reach, _, region = wedge_reach_m(
            wedge_bed, h, profile.wedge_length, v_slow, _DRAG_X0_M, y_drag, 2.5 * h + 2 * mat.grain_diameter_m
        )
        theory = h * math.tan(math.radians(45 + repose.value / 2))
        wall = wedge_bed.size_m[0] - _DRAG_X0_M - profile.wedge_length
        where = (
            f"front {reach * 100:.1f} cm ahead (where half the surface grains have failed)"
            if math.isfinite(reach)
            else "no front: more than half the surface grains failed up to the far wall or the region's edge"
        )
        out.append(
            Check(
                "wedge_reach",
                mat.name,
                reach / theory,
                BANDS["wedge_reach"][mat.name],
                "× theory",
                "failure-wedge reach over h·tan(45° + φ/2)",
                f"{where}, h = 4 cm, after a {profile.wedge_length * 100:g} cm drag at MV 0.2; theory "
                f"{theory * 100:.1f} cm (φ = {repose.value:.1f}°); the far wall {wall * 100:.1f} cm ahead, "
                f"the simulated region {region * 100:.1f} cm",
            )
        )
    if "cylinder_ratio" in names:
        ratios = []
        for k in range(profile.cylinder_packings):
            ratios.append(cylinder_ratio(packing(k), y))
        out.append(
            Check(
                "cylinder_ratio",
                mat.name,
                float(np.mean(ratios)),
                BANDS["cylinder_ratio"][mat.name],
                "× empty",
                "force at a 2–4 cm gap to a buried cylinder over a sham burial's",
                _packings_text(ratios, "", 2),
            )
        )
        say(f"{mat.name}: cylinder ({time.monotonic() - t0:.0f} s)")
    return out


def cylinder_ratio(bed: GranularBed, y: float, radius_m: float = 0.015) -> float:
    """Mean |f| where the gap to a cylinder buried in ``bed`` (at the far end of a straight
    drag at 0.04 m/s) is 2–4 cm, over the mean |f| of the same path in the same packing dug
    and filled again without it (:meth:`GranularBed.sham_bury`): the two differ only by the
    object."""
    xc = bed.size_m[0] - 0.035
    cyl = BuriedCylinder(center_xy_m=(xc, y), radius_m=radius_m, top_depth_m=0.01)
    withc = bed.bury(cyl)
    sham = bed.sham_bury(cyl)
    x1 = xc - radius_m - PROBE_RADIUS_M - 0.005
    path = straight_path(0.03, x1, y, 0.04)
    a = withc.run_probe(path, depth_m=0.04, progress=False)
    b = sham.run_probe(path[: len(a)], depth_m=0.04, progress=False)
    sel = (a.gap_m >= 0.02) & (a.gap_m <= 0.04)
    return float(a.force_magnitude_n[sel].mean() / b.force_magnitude_n[sel].mean())


def stiff_contacts(scale: float) -> dict[str, float]:
    """Engine settings with the contact frequency ``scale`` times the bed's: the probing step and
    the settling substep shrink by that factor, so that ω·h stays as it is, and collision
    detection while probing comes as often per contact period (the convergence check's stiff
    bed, at 2). The settling step stays (1 ms), fine enough that the pour is converged in it
    (``benchmarks/settle_step.py``)."""
    f_hz = float(_C["contact_hz"]) * scale
    return {
        "dt_s": float(_C["dt_s"]) / scale,
        "substeps": int(_C["substeps"]),
        "settle_substeps": round(scale * int(_C["settle_substeps"])),
        "contact_hz": f_hz,
        "static_contact_hz": f_hz,
    }


# -- the drag's rate: μ(I) ---------------------------------------------------------------------

#: μ(I) of dense granular flow with glass beads' constants (Jop, Forterre & Pouliquen, Nature
#: 441, 727, 2006): μ_s, μ_2, I_0. A yardstick for how much a drag's friction should rise with
#: its speed, not a band: sand's constants differ.
MU_I_CONSTANTS = (0.38, 0.64, 0.279)
_SRC_MU_I = (
    "Jop, Forterre & Pouliquen, Nature 441, 727 (2006): μ(I) with glass beads' μ_s = 0.38, μ_2 = 0.64, I_0 = 0.279"
)


def inertial_number(speed_m_s: float, grain_d_m: float, depth_m: float = 0.04, packing: float = 0.6) -> float:
    """The inertial number I = γ̇ d / √(P/ρ_s) of a rod dragged at ``speed_m_s`` ``depth_m``
    deep: γ̇ taken as the speed over the rod's diameter, P the bulk weight at half the depth
    (ρ_s cancels: P/ρ_s = φ g h / 2)."""
    if not (speed_m_s > 0 and grain_d_m > 0 and depth_m > 0 and 0 < packing < 1):
        raise InvalidInputError("speed, grain size and depth must be > 0 and the packing in (0, 1)")
    shear_rate = speed_m_s / (2 * PROBE_RADIUS_M)
    return shear_rate * grain_d_m / math.sqrt(packing * G * depth_m / 2)


def mu_of_i(i: float) -> float:
    """μ(I) = μ_s + (μ_2 − μ_s) / (I_0 / I + 1), with :data:`MU_I_CONSTANTS`."""
    mu_s, mu_2, i_0 = MU_I_CONSTANTS
    if not i >= 0:
        raise InvalidInputError(f"the inertial number must be >= 0, got {i!r}")
    return mu_s + (mu_2 - mu_s) * i / (i_0 + i)


def mu_i_ratio(mv: float, mv_ref: float, grain_d_m: float, depth_m: float = 0.04, packing: float = 0.6) -> float:
    """μ(I) at speed fraction ``mv`` over μ(I) at ``mv_ref``: the drag's ratio if its friction
    followed μ(I) and nothing else changed."""
    i, i_ref = (inertial_number(v * V_MAX_M_S, grain_d_m, depth_m, packing) for v in (mv, mv_ref))
    return mu_of_i(i) / mu_of_i(i_ref)


def rate_note(m: Material) -> str:
    """What μ(I) predicts for the speed check (MV 0.2 against 0.7, 4 cm deep) for the bed's
    grains and for the granule they stand for (``coarse_grain_factor`` times smaller)."""
    d, real = m.grain_diameter_m, m.grain_diameter_m / m.coarse_grain_factor
    i = [inertial_number(v * V_MAX_M_S, d) for v in (0.2, 0.7)]
    head = (
        f"Rate: μ(I) of dense granular flow (glass beads' constants) has the drag at MV 0.7 "
        f"{100 * (mu_i_ratio(0.7, 0.2, d) - 1):.1f} % above MV 0.2's for these {1e3 * d:g} mm grains "
        f"(I = {i[0]:.3f} and {i[1]:.3f}, φ = 0.6)"
    )
    if m.coarse_grain_factor == 1:
        real_text = ", which are true to size"
    else:
        real_text = (
            f", {100 * (mu_i_ratio(0.7, 0.2, real) - 1):.1f} % for the {1e3 * real:.2g} mm granule they "
            f"stand for (coarse-graining ×{m.coarse_grain_factor:g} raises I by that factor)"
        )
    return head + real_text + ". A yardstick, not a band: see the speed sweep, `docs/testbed-speed.md`."


@dataclass(frozen=True)
class SweepDrag:
    """One drag of the speed sweep (``benchmarks/speed_dependence.py``): its bed (material,
    grain size, contact frequency over the bed's), packing, speed fraction, and mean force over
    the profile's window."""

    material: str
    grain_d_m: float
    contact_scale: float
    seed: int
    mv: float
    mean_n: float
    trend_per_cm: float
    phi: float

    @classmethod
    def from_dict(cls, d: Mapping[str, object]) -> SweepDrag:
        """A record of the sweep's JSON lines; a file from outside, checked field by field."""
        try:
            rec = cls(
                str(d["material"]),
                float(d["grain_d_m"]),  # type: ignore[arg-type]
                float(d["contact_scale"]),  # type: ignore[arg-type]
                int(d["seed"]),  # type: ignore[call-overload]
                float(d["mv"]),  # type: ignore[arg-type]
                float(d["mean_n"]),  # type: ignore[arg-type]
                float(d["trend_per_cm"]),  # type: ignore[arg-type]
                float(d["phi"]),  # type: ignore[arg-type]
            )
        except (KeyError, TypeError, ValueError) as e:
            raise InvalidInputError(f"not a speed-sweep record: {e!r}") from None
        if not all(math.isfinite(v) for v in (rec.grain_d_m, rec.mv, rec.mean_n, rec.trend_per_cm, rec.phi)):
            raise InvalidInputError(f"a speed-sweep record with a non-finite figure: {d!r}")
        if not (0 < rec.mv <= 1 and rec.mean_n > 0 and rec.grain_d_m > 0 and rec.contact_scale > 0 and 0 < rec.phi < 1):
            raise InvalidInputError(f"a speed-sweep record out of range: {d!r}")
        return rec

    @property
    def setting(self) -> tuple[str, float, float]:
        """The bed it was dragged in: material, grain size, contact frequency over the bed's."""
        return (self.material, self.grain_d_m, self.contact_scale)


def render_speed_sweep(drags: Sequence[SweepDrag], mv_ref: float = 0.2) -> list[str]:
    """The speed sweep's page: per setting, per speed, the mean drag over the same packing's
    drag at ``mv_ref`` (paired by packing; its mean and a Student-t 95 % interval over the
    packings, the independent samples), beside μ(I)'s ratio for the same speeds."""
    lines = [
        "# The test bed's drag against the probe's speed",
        "",
        "Generated by `python benchmarks/speed_dependence.py --page` from the drags in "
        "`docs/testbed-speed/`; do not edit by hand. A rod 1 cm wide, 4 cm deep, dragged 12 cm "
        f"in the full profile's {100 * FULL.drag_bed_size[0]:g} cm bed; its force averaged over "
        f"{FULL.window_text}. Each row: the speed (MV, a fraction of {1e3 * V_MAX_M_S:.1f} mm/s), "
        "the drag's inertial number I (γ̇ = v / the rod's diameter, P at half the depth), the "
        f"mean force, the force over the same packing's at MV {mv_ref:g} (each packing, their "
        "mean ± a Student-t 95 % interval: the packings are the independent samples), the "
        "force's trend over the window, and what μ(I) gives for that ratio.",
        "",
    ]
    for key in sorted({d.setting for d in drags}):
        rows = [d for d in drags if d.setting == key]
        phi = float(np.mean([d.phi for d in rows]))
        lines += [
            f"## {setting_title(key)}",
            "",
            f"{_n_packings(len({d.seed for d in rows}))}, packing fraction {phi:.3f} (mean).",
            "",
            f"| MV | I | F, N | F / F(MV {mv_ref:g}) | mean ± 95 % | trend, %/cm | μ(I) ratio |",
            "|---|---|---|---|---|---|---|",
        ]
        for mv in sorted({d.mv for d in rows}):
            at = sorted((d for d in rows if d.mv == mv), key=lambda d: d.seed)
            ratios = _paired_ratios(rows, mv, mv_ref)
            if len(ratios) >= 2:
                ci = f"{np.mean(ratios):.3f} ± {_t_half(ratios):.3f}"
            else:
                ci = f"{ratios[0]:.3f}" if ratios else "–"
            lines.append(
                f"| {mv:g} | {inertial_number(mv * V_MAX_M_S, key[1], packing=phi):.3f} | "
                + ", ".join(f"{d.mean_n:.3f}" for d in at)
                + " | "
                + (", ".join(f"{r:.3f}" for r in ratios) or "–")
                + f" | {ci} | "
                + ", ".join(f"{100 * d.trend_per_cm:+.1f}" for d in at)
                + f" | {mu_i_ratio(mv, mv_ref, key[1], packing=phi):.3f} |"
            )
        lines.append("")
    lines += _between_settings(drags, mv_ref)
    lines += ["## Source", "", f"- {_SRC_MU_I}", ""]
    return lines


def _n_packings(n: int) -> str:
    return f"{n} packing" + ("" if n == 1 else "s")


def setting_title(setting: tuple[str, float, float]) -> str:
    """A sweep setting (:attr:`SweepDrag.setting`) in words."""
    material, grain_d_m, contact_scale = setting
    return f"{material.replace('_', ' ')}, {1e3 * grain_d_m:g} mm grains, contact frequency ×{contact_scale:g}"


def _paired_ratios(rows: Sequence[SweepDrag], mv: float, mv_ref: float) -> list[float]:
    """Each packing's drag at ``mv`` over its own drag at ``mv_ref``, in packing order (the
    drags of one setting; packings without both are left out)."""
    ref = {d.seed: d.mean_n for d in rows if d.mv == mv_ref}
    at = sorted((d for d in rows if d.mv == mv and d.seed in ref), key=lambda d: d.seed)
    return [d.mean_n / ref[d.seed] for d in at]


def _between_settings(drags: Sequence[SweepDrag], mv_ref: float) -> list[str]:
    """Each pair of settings of the same material, at each speed both have: their ratios by
    Welch's t-test (the packings differ between settings, so the ratios are not paired)."""
    from scipy import stats

    out: list[str] = []
    for base, other in itertools.combinations(sorted({d.setting for d in drags}), 2):
        if other[0] != base[0]:
            continue
        rows_a = [d for d in drags if d.setting == base]
        rows_b = [d for d in drags if d.setting == other]
        for mv in sorted({d.mv for d in rows_b if d.mv != mv_ref}):
            a, b = _paired_ratios(rows_a, mv, mv_ref), _paired_ratios(rows_b, mv, mv_ref)
            if len(a) < 2 or len(b) < 2:
                continue
            p = float(stats.ttest_ind(a, b, equal_var=False).pvalue)
            out.append(
                f"- MV {mv:g} over MV {mv_ref:g}: {np.mean(a):.3f} ({1e3 * base[1]:g} mm, ×{base[2]:g}; "
                f"{_n_packings(len(a))}) against {np.mean(b):.3f} ({1e3 * other[1]:g} mm, ×{other[2]:g}; "
                f"{_n_packings(len(b))}): Welch's t-test p = {p:.2g}."
            )
    return ["## Between settings", "", *out, ""] if out else []


# -- coarse-graining ---------------------------------------------------------------------------

#: Gap bins of the grain-size study, m (the issue's table).
GAP_BINS_M = (0.005, 0.01, 0.015, 0.02, 0.025, 0.03, 0.045)
#: The grain sizes of the study (sand's shape and physics, the size changed), m.
GRAIN_SIZES_M = (0.006, 0.005, 0.0035, 0.0025)


def grain_size_run(size_m: float, seed: int) -> dict:
    """One packing of the grain-size study: sand with grains of ``size_m`` in a 13 × 7 cm bed
    filled to 5.5 cm, a rod 4 cm deep dragged at 0.03 m/s along the middle towards a buried
    cylinder (radius 2 cm, top 1 cm deep) from a 5.5 cm gap to 0.4 cm, and the same path in the
    same packing dug and filled again without it (a sham burial). Returns the force ratio per
    gap bin (:data:`GAP_BINS_M`), the empty drag's sd/mean at 62.5 Hz, and the run's size."""
    mat = dataclasses.replace(MATERIALS["sand"], grain_diameter_m=float(size_m))
    size = (0.13, 0.07, 0.08)
    y = size[1] / 2
    t0 = time.monotonic()
    bed = GranularBed(material=mat, size_m=size, fill_height_m=0.055, seed=seed).settle()
    t_settle = time.monotonic() - t0
    r, xc = 0.02, 0.105
    cyl = BuriedCylinder(center_xy_m=(xc, y), radius_m=r, top_depth_m=0.01)
    withc, sham = bed.bury(cyl), bed.sham_bury(cyl)
    x0, x1 = 0.025, xc - r - PROBE_RADIUS_M - 0.004
    path = straight_path(x0, x1, y, 0.03)
    a = withc.run_probe(path, depth_m=0.04, progress=False)
    b = sham.run_probe(path[: len(a)], depth_m=0.04, progress=False)
    fa, fb, gap = a.force_magnitude_n, b.force_magnitude_n, a.gap_m
    ratios = []
    for lo, hi in zip(GAP_BINS_M[:-1], GAP_BINS_M[1:], strict=True):
        sel = (gap >= lo) & (gap < hi)
        ratios.append(float(fa[sel].mean() / fb[sel].mean()) if sel.any() else None)
    steady = fb[len(fb) // 4 :]
    return {
        "size_m": float(size_m),
        "seed": int(seed),
        "ratios": ratios,
        "sd_over_mean": float(steady.std() / steady.mean()),
        "mean_drag_n": float(steady.mean()),
        "n_grains": int(bed.n_grains_),
        "settle_s": round(t_settle, 1),
        "probe_s": round(time.monotonic() - t0 - t_settle, 1),
    }


def render_grain_size(runs: Sequence[dict]) -> list[str]:
    """The grain-size section of the page: per size, the mean ratio per gap bin over its
    packings (with their number) and the sd/mean of the empty drag."""
    if not runs:
        return []
    bins = [f"{100 * lo:g}–{100 * hi:g}" for lo, hi in zip(GAP_BINS_M[:-1], GAP_BINS_M[1:], strict=True)]
    lines = [
        "## Coarse-graining: the jam's reach against the grain size",
        "",
        "Sand's grains (shape, friction, contacts) at several sizes in a 13 × 7 cm bed: a rod 4 cm "
        "deep dragged at 0.03 m/s towards a buried cylinder (radius 2 cm, top 1 cm deep), and the same "
        "path in the same packing after a sham burial. Force with the cylinder over the force without it, per "
        "gap (cm), averaged over the packings (± its standard error over them: the packings are the independent "
        "samples); and the empty drag's sd/mean at 62.5 Hz.",
        "",
        "| grain size | bed model | packings | " + " | ".join(bins) + " | sd/mean | grains |",
        "|---|---|---|" + "---|" * len(bins) + "---|---|",
    ]
    for size, model in sorted({(r["size_m"], r.get("bed_model")) for r in runs}, key=lambda k: (-k[0], k[1] or 0)):
        rs = [r for r in runs if r["size_m"] == size and r.get("bed_model") == model]
        cells = [_mean_and_error([r["ratios"][k] for r in rs if r["ratios"][k] is not None]) for k in range(len(bins))]
        sd = np.mean([r["sd_over_mean"] for r in rs])
        n = int(np.mean([r["n_grains"] for r in rs]))
        lines.append(
            f"| {1000 * size:g} mm | {_model_cell(model)} | {len(rs)} | " + " | ".join(cells) + f" | {sd:.3f} | {n} |"
        )
    return [*lines, ""]


def _t_half(v: Sequence[float]) -> float:
    """Half-width of the 95 % Student-t interval of the mean of ``v`` (at least two values)."""
    from scipy import stats

    return float(stats.t.ppf(0.975, len(v) - 1) * np.std(v, ddof=1) / math.sqrt(len(v)))


def _over_packings(v: Sequence[float], unit: str, digits: int, signed: bool = False) -> str:
    """Per-packing values, their mean and its 95 % interval (Student's t over the packings,
    which are the independent samples); ``signed``: with their signs."""
    n = len(v)
    half = _t_half(v)
    f = f"{'+' if signed else ''}.{digits}f"
    each = ", ".join(f"{x:{f}}" for x in v)
    return f"{n} packings: {each}{unit}; mean {np.mean(v):{f}}{unit} ± {half:.{digits}f} (95 %)"


def _packings_text(v: Sequence[float], unit: str, digits: int) -> str:
    """One packing's value, or :func:`_over_packings` of several."""
    if len(v) == 1:
        return f"1 packing: {v[0]:.{digits}f}{unit}"
    return _over_packings(v, unit, digits)


def _mean_and_error(v: Sequence[float]) -> str:
    """``mean ± standard error`` of ``v`` (the mean alone for one value, ``–`` for none)."""
    if not v:
        return "–"
    if len(v) == 1:
        return f"{v[0]:.2f}"
    return f"{np.mean(v):.2f} ± {np.std(v, ddof=1) / np.sqrt(len(v)):.2f}"


def _model_cell(model: int | None) -> str:
    if model == BED_MODEL:
        return str(model)
    return f"{'earlier' if model is None else model} (out of date)"


# -- the document ------------------------------------------------------------------------------


_CHECK_ORDER = {name: i for i, name in enumerate(BANDS)}

#: Checks whose figure is a relative change, shown in per cent.
_PERCENT_CHECKS = ("speed_independence", "convergence_substeps", "convergence_stiffness", "convergence_packing")


def _fmt(c: Check) -> str:
    if not math.isfinite(c.value):
        return "not found"
    if c.name in ("mean_overlap",):
        return f"{100 * c.value:.2f} % of d"
    if c.name in _PERCENT_CHECKS:
        return f"{100 * c.value:.1f} %"
    if c.unit == "°":
        return f"{c.value:.1f}°"
    return f"{c.value:.3g}" + (f" {c.unit}" if c.unit and c.unit != "d" else "")


def _band_text(c: Check) -> str:
    if c.name == "mean_overlap":
        return f"≤ {100 * (c.band.hi or 0):g} % of d"
    if c.name in _PERCENT_CHECKS:
        return f"< {100 * (c.band.hi or 0):g} %"
    return c.band.text("°" if c.unit == "°" else "")


def model_name(model: int | None) -> str:
    """The bed model figures were measured on, in words (None: stored before it was recorded)."""
    return "an earlier bed model (not recorded)" if model is None else f"bed model {model}"


def _model_line(model: int | None) -> str:
    """Which bed a material's figures were measured on, and whether it is this one."""
    if model == BED_MODEL:
        return f"Measured on bed model {model}, this one."
    return f"**Measured on {model_name(model)}, not this one ({BED_MODEL}): out of date.**"


def render_markdown(
    results: dict[str, list[Check]],
    profile: Profile,
    settings: dict[str, float],
    grain_size: Sequence[dict] = (),
    bed_models: dict[str, int | None] | None = None,
) -> str:
    """The validation document: per material the bed model it was measured on and a table of
    check, value, band, pass/fail, and what was measured; the engine settings; the sources of
    the bands."""
    # in the order of BANDS, whatever order the runs that measured them wrote them in
    order = lambda c: _CHECK_ORDER.get(c.name, len(_CHECK_ORDER))  # noqa: E731
    results = {name: sorted(checks, key=order) for name, checks in results.items()}
    lines = [
        "# Test-bed validation",
        "",
        f"Generated by `grains validate-bed{' --quick' if profile.name == QUICK.name else ''}` (profile "
        f"`{profile.name}`); do not edit by hand. Each check measures the bed as a laboratory "
        "measures the granule and compares the figure with a band from granular physics. The "
        "bands are targets, not parameters to fit.",
        "",
        "Engine settings: "
        + ", ".join(f"{k} = {v:g}" for k, v in settings.items())
        + f"; ω·h = 2π f h = {2 * math.pi * settings['contact_hz'] * settings['dt_s'] / settings['substeps']:.2f}.",
        "",
        "How far one drag's figure can be trusted: a drag's mean force moves by about ±6 % "
        "between runs of the same packing that differ only in the step (bed model 5, sand, 16 "
        "against 8 ms steps: −6.5 % and +5.5 % on two packings), so the quick profile's one-"
        "packing figures of speed independence and convergence resolve differences of about "
        "that size, not less. "
        + (
            f"This profile measures the speed independence and the depth exponent on {profile.drag_packings} "
            f"packings, the convergence on {profile.convergence_packings}, the angle of repose on "
            f"{len(profile.seeds)} and the force near the cylinder on {profile.cylinder_packings}, and gives "
            "their mean (the packings are the independent samples; the figures of each and a 95 % interval are "
            "beside it, and each check's figures say how many packings they rest on)."
            + (
                ""
                if profile.drag_bed_size_m is None
                else f" Its drags run in a bed {100 * profile.drag_bed_size_m[0]:g} cm long of their own "
                f"(the packing and the cylinder in the {100 * profile.bed_size_m[0]:g} cm bed), each averaged over "
                f"{profile.window_text}: past the start-up and far from the far wall; the speed check gives the "
                "force's trend there, which says whether the drag was steady."
            )
            if profile.drag_packings > 1
            else "This profile measures the speed independence and the depth exponent on one packing "
            f"(the full profile: {FULL.drag_packings}, with their mean and its interval)."
        ),
        "",
    ]
    for name, checks in results.items():
        m = MATERIALS.get(name)
        n_pass = sum(c.passed for c in checks)
        lines += [f"## {name}", ""]
        if bed_models is not None:
            lines += [_model_line(bed_models.get(name)), ""]
        if m is not None:
            lines += [f"Grains: {_describe(m)}", ""]
        lines += [
            f"{n_pass} of {len(checks)} checks within their band.",
            "",
            "| check | measured | band | | how |",
            "|---|---|---|---|---|",
        ]
        for c in checks:
            cells = (c.what, _fmt(c), _band_text(c), "pass" if c.passed else "**fail**", c.detail)
            lines.append("| " + " | ".join(v.replace("|", "\\|") for v in cells) + " |")
        lines.append("")
        if m is not None and any(c.name == "speed_independence" for c in checks):
            lines += [rate_note(m), ""]
    lines += render_grain_size(grain_size)
    lines += ["## Sources of the bands", ""]
    seen: dict[str, None] = {}
    for checks in results.values():
        for c in checks:
            seen.setdefault(c.band.source, None)
    lines += [f"- {s}" for s in seen] + [""]
    return "\n".join(lines)


def render_from_dicts(parts: dict[str, dict], grain_size: Sequence[dict] = ()) -> str:
    """:func:`render_markdown` from the JSON documents ``grains validate-bed`` stores per
    material (``{"profile", "settings", "checks": [...]}``)."""
    results: dict[str, list[Check]] = {}
    profile_names = sorted({d.get("profile", "?") for d in parts.values()})
    settings = next(iter(parts.values()))["settings"] if parts else engine_settings()
    for m, doc in parts.items():
        results[m] = [
            Check(
                c["name"],
                c["material"],
                float("nan") if c["value"] is None else float(c["value"]),
                BANDS[c["name"]][m],
                c["unit"],
                c["what"],
                c["detail"],
            )
            for c in doc["checks"]
        ]
    models = {m: doc.get("bed_model") for m, doc in parts.items()}
    known = {p.name: p for p in (QUICK, FULL)}
    if len(profile_names) == 1 and profile_names[0] in known:
        profile = known[profile_names[0]]
    else:  # parts of several profiles (or of none): the page says so and no profile's drags
        profile = Profile(" + ".join(profile_names) or "none")
    return render_markdown(results, profile, settings, grain_size, models)


def _describe(m: Material) -> str:
    if m.shape == "angular":
        lo, hi = m.angular_spheres or (0, 0)
        shape = f"angular clumps of {lo}–{hi} spheres (roundness {m.roundness:g})"
        if m.core:
            shape = f"{shape} around a core of {m.core:g}"
    elif m.shape == "clump":
        shape = f"two-sphere clumps of aspect {m.clump_aspect:g}"
    else:
        shape = "spheres"
    return (
        f"{shape}, size {m.grain_diameter_m * 1000:g} mm ± {100 * m.diameter_spread:g} %, "
        f"friction {m.friction:g}"
        + (f", rolling friction {m.rolling_friction:g}" if m.rolling_friction else "")
        + (f" (spring at {m.rolling_stiffness:g} × the contact frequency)" if m.rolling_stiffness else "")
        + (f" (rolling damping ratio {m.rolling_damping:g})" if m.rolling_damping is not None else "")
        + f", density {m.density_kg_m3:g} kg/m³, coarse-grained ×{m.coarse_grain_factor:g}."
    )


def engine_settings() -> dict[str, float]:
    keys = (
        "dt_s",
        "substeps",
        "contact_hz",
        "static_contact_hz",
        "contact_damping_ratio",
        "max_corrective_velocity_m_s",
    )
    return {k: float(_C[k]) for k in keys}


def as_dicts(checks: Sequence[Check]) -> list[dict]:
    """The checks as JSON-ready dicts; a value that is not finite (a front not found) is None,
    which standard JSON can hold."""
    return [
        {
            **{k: v for k, v in dataclasses.asdict(c).items() if k != "band"},
            "value": float(c.value) if math.isfinite(c.value) else None,
            "band": [c.band.lo, c.band.hi],
            "passed": c.passed,
        }
        for c in checks
    ]
