"""The paper's experiments on the test bed: detection trials, baselines, and studies over
materials, run in parallel and resumable.

A *trial* (:mod:`~grains.experiments.trial`) is one probe run in a settled bed (its seed: its
packing) with a buried cylinder (the paper's wooden cylinder: radius 2 cm, top 1 cm below the
surface, fixed) dug into it (:meth:`grains.testbed.GranularBed.bury`), or the empty bed over
the same path (a false-alarm control). The probe spirals (CR 2 cm, AV 1 cm, MV* of the
material's calibration) from ``start_gap_m`` before the cylinder's surface straight at it, with
the calibrated :class:`grains.ProximityDetector` (or the fixed-force baseline) on the virtual
F/T sensor. The arm's stop is the first alarm; the probe then runs on to contact or the end of
the path, so the same run also gives the outcome at any other threshold (:func:`outcome_at`).
A *collision* is contact before any alarm (:func:`grains.probelog.is_collision`).

A *study* (:mod:`~grains.experiments.study`) is a list of trials. :func:`run_study` runs them
through a ``concurrent.futures`` executor — a process pool with one worker per core by
default, or a Dask cluster given its scheduler address — writes each trial's result (JSON) as it
finishes, and skips the trials whose result is already on disk, so an interrupted study resumes
where it stopped. :mod:`~grains.experiments.summary` makes its numbers,
:mod:`~grains.experiments.page` the results page's tables, and
:mod:`~grains.experiments.paper` holds the paper's reference numbers. The records are typed
(:mod:`~grains.experiments.spec`): :class:`TrialSpec`, :class:`TrialResult`, :class:`Outcome`.
The figures are in :mod:`grains.plots`.
"""

from __future__ import annotations

from grains.experiments import paper
from grains.experiments.page import fill_results_page
from grains.experiments.spec import FixedAlarm, Outcome, Record, TrialResult, TrialSpec
from grains.experiments.study import Profile, make_executor, material_trials, run_study, study_trials
from grains.experiments.summary import (
    collided_after_stop,
    detection_curve,
    format_groups,
    group_key,
    groups_markdown,
    load_results,
    operating_curve,
    roc_by_distance,
    study_statistics,
    summarize,
    threshold_sweep,
    tuned_force_threshold,
    write_summary,
)
from grains.experiments.trial import detector_for, outcome_at, run_trial

__all__ = [
    "FixedAlarm",
    "Outcome",
    "Profile",
    "Record",
    "TrialResult",
    "TrialSpec",
    "collided_after_stop",
    "detection_curve",
    "detector_for",
    "fill_results_page",
    "format_groups",
    "group_key",
    "groups_markdown",
    "load_results",
    "make_executor",
    "material_trials",
    "operating_curve",
    "outcome_at",
    "paper",
    "roc_by_distance",
    "run_study",
    "run_trial",
    "study_statistics",
    "study_trials",
    "summarize",
    "threshold_sweep",
    "tuned_force_threshold",
    "write_summary",
]
