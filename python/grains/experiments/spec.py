"""The typed records of the experiments: a trial's spec, its result, and its outcome at a
threshold. A result is stored as JSON (one file per trial); :meth:`TrialResult.to_json` and
:meth:`TrialResult.from_json` are the only places that know that layout."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

from grains._errors import InvalidInputError

__all__ = [
    "CYLINDER_RADIUS_M",
    "CYLINDER_TOP_DEPTH_M",
    "DETECTION_DISTANCES_M",
    "FixedAlarm",
    "Outcome",
    "PATH_OVERSHOOT_M",
    "PROBE_DEPTH_M",
    "Record",
    "TrialResult",
    "TrialSpec",
    "Z_LEVELS",
]

#: The paper's wooden cylinder (stand-in): radius and burial depth of its top, m.
CYLINDER_RADIUS_M = 0.02
CYLINDER_TOP_DEPTH_M = 0.01
PROBE_DEPTH_M = 0.04
#: How far the path advances beyond the point where its front meets the cylinder, m.
PATH_OVERSHOOT_M = 0.01
#: The sample rate of results stored before they recorded theirs (every one was at 62.5 Hz).
_STORED_SAMPLE_RATE_HZ = 62.5
#: The distances d of the detection curve (P(stopped at a gap of at least d)) and of the ROC
#: (z before the gap first fell below d: on a spiral the gap swings by a loop's diameter, so
#: this is the stricter of the two), m.
DETECTION_DISTANCES_M = (0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06)
#: The levels of z at which a control run's crossings are counted (:attr:`TrialResult.z_upcrossings`):
#: 1.0, 1.1, ..., 15.0.
Z_LEVELS = tuple(round(1.0 + 0.1 * k, 1) for k in range(141))


@dataclass(frozen=True)
class TrialSpec:
    """One trial. Lengths in metres.

    ``trial_id`` names its result file. ``object_x_m`` / ``object_dy_m``: the cylinder's centre
    along the bed and its offset across from the bed's mid-line (the path runs along the mid-
    line). ``empty``: the same path with no cylinder (a false-alarm control); ``sham``: the
    control's bed is dug and refilled where the cylinder would go, as for a trial, without it
    (:meth:`grains.testbed.GranularBed.sham_bury`), so that controls and trials differ only by
    the object (results stored before it was kept read as ``sham=False``; a trial with its
    object is always ``sham=False``). ``detector``:
    ``"grains"`` (the calibrated ProximityDetector) or ``"force"`` (the fixed threshold
    ``force_threshold_n``). ``speed_fraction``: None = the calibration's MV*; another value
    runs the detector at that MV with T from eq:T_equation and the calibration's z̄ (the paper's
    non-optimal-MV test). ``bed_size_m`` / ``fill_height_m``: None = the test bed's defaults;
    ``depth_m``: the probe tip's depth.
    """

    material: str
    seed: int = 0
    trial_id: str = ""
    object_x_m: float = 0.20
    object_dy_m: float = 0.0
    start_gap_m: float = 0.10
    empty: bool = False
    detector: str = "grains"
    force_threshold_n: float = 15.0
    speed_fraction: float | None = None
    bed_size_m: tuple[float, float, float] | None = None
    fill_height_m: float | None = None
    depth_m: float = PROBE_DEPTH_M
    sham: bool = True

    def __post_init__(self) -> None:
        if not self.empty and self.sham:  # a trial buries its object: there is nothing to sham
            object.__setattr__(self, "sham", False)
        if self.bed_size_m is not None:
            object.__setattr__(self, "bed_size_m", tuple(float(v) for v in self.bed_size_m))
        if self.detector not in ("grains", "force"):
            raise InvalidInputError(f"detector must be 'grains' or 'force', got {self.detector!r}")
        for name in ("object_x_m", "start_gap_m", "force_threshold_n"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InvalidInputError(f"{name} must be > 0, got {v!r}")
        if self.speed_fraction is not None and not (0 < self.speed_fraction <= 1):
            raise InvalidInputError(f"speed_fraction must be in (0, 1], got {self.speed_fraction}")

    def name(self) -> str:
        return self.trial_id or (
            f"{self.material}-{'empty' if self.empty else 'object'}-{self.detector}-seed{self.seed}"
        )

    def to_json(self) -> dict[str, Any]:
        """Plain JSON types (a tuple becomes a list), as stored in a result."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> TrialSpec:
        if not isinstance(d, dict):
            raise InvalidInputError(f"not a trial spec: {type(d).__name__}")
        try:
            return cls(**{"sham": False, **d})  # stored before sham burials: none was made
        except TypeError as e:
            raise InvalidInputError(f"not a trial spec: {e}") from None


class Record(NamedTuple):
    """A running-maximum record of a stream: the sample ``index`` where ``value`` exceeded every
    earlier value, and the gap to the object there (m; None where not finite). The first sample
    where a stream reaches a threshold t is its first record ≥ t. Stored as ``[index, value,
    gap_m]``."""

    index: int
    value: float
    gap_m: float | None


class FixedAlarm(NamedTuple):
    """An alarm that no z crossing explains (the detector's hard force limit, a sample no model
    covered): it stops the probe at any z̄. Stored as ``[index, gap_m]``."""

    index: int
    gap_m: float


@dataclass(frozen=True)
class Outcome:
    """What a trial's run does at one threshold: the stop sample (None: no alarm before
    contact), ζ there (object runs), whether the probe reached the object first (a collision),
    and whether it alarmed at all (in an empty run: a false alarm)."""

    stop_index: int | None
    sensing_range_m: float | None
    collided: bool
    alarm: bool


@dataclass(frozen=True)
class TrialResult:
    """One trial's result, as run and stored.

    ``sensing_range_m`` is ζ at the stop (None without a stop or in an empty run); the stop is
    the first alarm before contact. ``z_records`` / ``force_records`` give the outcome at any
    other threshold (:func:`grains.experiments.outcome_at`); ``fixed_alarm`` an alarm no z
    crossing explains. Times in s, lengths in m, forces in N.

    For the ROC and the operating curve (recorded since they were added; None in older
    results): ``gap_first_below`` (object runs) is, for each d of ``detection_distances_m``,
    the first sample where the gap fell below d (None: never before contact);
    ``z_upcrossings`` (control runs) is, for each level of ``z_levels``, how many separate times
    z went to it or above before the run's end (its alarm episodes at that z̄), the trailing
    zeros left out. The two grids are stored with the result (this version's
    :data:`DETECTION_DISTANCES_M` and :data:`Z_LEVELS`), each beside its counts; a study re-runs
    a result counted on other grids.
    """

    trial: str
    spec: TrialSpec
    speed_fraction: float
    threshold: float
    sensing_range_m: float | None
    collided: bool
    false_alarm: bool
    stop_index: int | None
    stop_t_s: float | None
    contact_index: int | None
    gap_at_stop_m: float | None
    alarm_episodes: int
    scored_samples: int
    max_z: float | None
    fixed_alarm: FixedAlarm | None
    max_force_n: float
    z_records: tuple[Record, ...]
    force_records: tuple[Record, ...]
    samples: int
    planned_samples: int
    wall_s: float
    run_wall_s: float
    software_version: str
    sample_rate_hz: float = _STORED_SAMPLE_RATE_HZ
    log: str | None = None
    figure: str | None = None
    gap_first_below: tuple[int | None, ...] | None = None
    z_upcrossings: tuple[int, ...] | None = None
    detection_distances_m: tuple[float, ...] = DETECTION_DISTANCES_M
    z_levels: tuple[float, ...] = Z_LEVELS

    def __post_init__(self) -> None:
        g, u = self.gap_first_below, self.z_upcrossings
        if g is not None and len(g) != len(self.detection_distances_m):
            raise InvalidInputError(
                f"gap_first_below has {len(g)} entries, "
                f"not one per detection distance ({len(self.detection_distances_m)})"
            )
        if u is not None and len(u) > len(self.z_levels):
            raise InvalidInputError(f"z_upcrossings has {len(u)} entries, more than the {len(self.z_levels)} z levels")

    @property
    def current_grids(self) -> bool:
        """Whether the result was counted on this version's :data:`DETECTION_DISTANCES_M` and
        :data:`Z_LEVELS` (the summaries read ``gap_first_below`` and ``z_upcrossings`` on them)."""
        return self.detection_distances_m == DETECTION_DISTANCES_M and self.z_levels == Z_LEVELS

    @property
    def empty(self) -> bool:
        return self.spec.empty

    @property
    def scored_s(self) -> float:
        """Probing time that was scored (after the first window), s."""
        return self.scored_samples / self.sample_rate_hz

    def verdict(self) -> str:
        """The outcome in words."""
        if self.spec.empty:
            return "no alarm" if self.stop_index is None else f"false alarm at {self.stop_t_s:.1f} s"
        if self.collided:
            return "collided"
        z = self.sensing_range_m
        return f"stop, ζ = {100 * z:.1f} cm" if z is not None else "no stop"

    def to_json(self) -> dict[str, Any]:
        """The stored form: plain JSON types, the records as lists; ``log`` and ``figure`` only
        when set."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["spec"] = self.spec.to_json()
        for k in ("log", "figure", "gap_first_below", "z_upcrossings"):
            if d[k] is None:
                del d[k]
        # each grid only with the counts read on it
        for counts, grid in (("gap_first_below", "detection_distances_m"), ("z_upcrossings", "z_levels")):
            if counts not in d:
                del d[grid]
        return json.loads(json.dumps(d))

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> TrialResult:
        """A stored result (written by :meth:`to_json`, or before results recorded their sample
        rate: then 62.5 Hz). Raises InvalidInputError for anything else."""
        try:
            kw = dict(d)
            kw["spec"] = TrialSpec.from_json(kw["spec"])
            kw["z_records"] = tuple(Record(int(i), float(v), g) for i, v, g in kw["z_records"])
            kw["force_records"] = tuple(Record(int(i), float(v), g) for i, v, g in kw["force_records"])
            fa = kw.get("fixed_alarm")
            kw["fixed_alarm"] = None if fa is None else FixedAlarm(int(fa[0]), float(fa[1]))
            if kw.get("gap_first_below") is not None:
                kw["gap_first_below"] = tuple(None if i is None else int(i) for i in kw["gap_first_below"])
            if kw.get("z_upcrossings") is not None:
                kw["z_upcrossings"] = tuple(int(c) for c in kw["z_upcrossings"])
            # Results stored before the grids were: counted on the grids they came in with.
            for k in ("detection_distances_m", "z_levels"):
                if k in kw:
                    kw[k] = tuple(float(v) for v in kw[k])
            names = {f.name for f in dataclasses.fields(cls)}
            return cls(**{k: v for k, v in kw.items() if k in names})
        except (KeyError, TypeError, ValueError) as e:
            raise InvalidInputError(f"not a stored trial result: {type(e).__name__}: {e}") from None
