"""Studies: lists of trials run in parallel (a process pool, or a Dask cluster), each result
written as it finishes, finished trials skipped when a study is run again; and the paper's
studies sized for this project (:class:`Profile`)."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import itertools
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grains._errors import InvalidInputError
from grains.calibration import Calibration
from grains.experiments.spec import TrialResult, TrialSpec
from grains.experiments.trial import run_trial

__all__ = ["Profile", "make_executor", "material_trials", "run_study", "study_trials"]


def material_trials(
    material: str,
    *,
    n: int = 20,
    packings: int | None = None,
    n_empty: int | None = None,
    start_gap_m: float = 0.10,
    seed0: int = 1000,
    speed_fraction: float | None = None,
    tag: str = "",
) -> list[TrialSpec]:
    """``n`` trials in ``material`` with seeded variation: the bed packing (``packings``
    seeds, default one per trial; trial ``i`` uses packing ``i % packings``) and the
    cylinder's position (±1 cm along and across the path, drawn per trial); and ``n_empty``
    (default ``n``) control runs of the same paths on the same packings, each dug and refilled
    where its trial's cylinder goes (a sham burial; false-alarm controls). Control ``j < n`` is
    trial ``j``'s path on trial ``j``'s packing (the pair differs only by the cylinder); a
    control beyond the trials (``j >= n``) takes packing ``j % packings`` and a position drawn
    for it alone, because the bed is deterministic: the same packing, position and path would
    repeat an earlier control sample for sample and add no independent probing. A study with
    ``tag`` and the same ``seed0`` repeats the same packings and positions (the
    non-optimal-MV trials)."""
    packings = n if packings is None else packings
    n_empty = n if n_empty is None else n_empty
    for name, v in (("n", n), ("packings", packings)):
        if not (isinstance(v, int) and v >= 1):
            raise InvalidInputError(f"{name} must be an integer >= 1, got {v!r}")
    if isinstance(n_empty, bool) or not (isinstance(n_empty, int) and n_empty >= 0):
        raise InvalidInputError(f"n_empty must be an integer >= 0, got {n_empty!r}")
    rng = np.random.default_rng(seed0)
    # drawn in order: the trials' positions do not depend on how many controls there are
    where = [rng.uniform(-0.01, 0.01, size=2) for _ in range(max(n, n_empty))]
    out = []

    def common(i: int) -> dict[str, Any]:
        return dict(
            material=material, seed=seed0 + i % packings, start_gap_m=start_gap_m, speed_fraction=speed_fraction
        )

    for i in range(max(n, n_empty)):
        dx, dy = where[i]
        base = f"{material}{tag}-{i:02d}"
        if i < n:
            out.append(TrialSpec(trial_id=f"{base}-object", object_x_m=0.20 + dx, object_dy_m=dy, **common(i)))
        if i < n_empty:
            out.append(
                TrialSpec(trial_id=f"{base}-empty", object_x_m=0.20 + dx, object_dy_m=dy, empty=True, **common(i))
            )
    return out


def _job(spec_json: dict[str, Any], calibration_toml: str, log_dir: str | None = None) -> TrialResult:
    """What a worker runs (module-level, picklable; the calibration travels as its file text)."""
    spec = TrialSpec.from_json(spec_json)
    cal = Calibration.from_toml(calibration_toml, where=f"calibration of {spec.material}")
    return run_trial(spec, cal, out_dir=log_dir, progress=False)


def _stored_result(path: Path) -> TrialResult | None:
    """The result stored at ``path``, or None (missing, damaged, or of an older layout: one
    stored before results recorded what the ROC and the operating curve read, or counted on
    other detection distances or z levels, which is run again rather than left out of them or
    misread)."""
    if not path.exists():
        return None
    try:
        r = TrialResult.from_json(json.loads(path.read_text()))
    except (OSError, ValueError):  # InvalidInputError is a ValueError
        return None
    if (r.z_upcrossings if r.empty else r.gap_first_below) is None or not r.current_grids:
        return None
    return r


def _store_result(path: Path, result: TrialResult) -> None:
    """Writes ``result`` to ``path`` atomically (read back by :func:`_stored_result`)."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(result.to_json(), indent=1))
    os.replace(tmp, path)


def make_executor(workers: int | None = None, scheduler: str | None = None) -> tuple[cf.Executor, Callable[[], None]]:
    """A ``concurrent.futures`` executor and its closer: a process pool of ``workers``
    (default: one per core), or, given a Dask ``scheduler`` address (``tcp://host:8786``), that
    cluster's executor (needs ``dask.distributed``)."""
    if scheduler:
        try:
            from dask.distributed import Client
        except ImportError:
            raise InvalidInputError("--scheduler needs dask.distributed: pip install 'dask[distributed]'") from None
        client = Client(scheduler)
        ex = client.get_executor(pure=False)
        return ex, client.close
    n = workers or os.cpu_count() or 1
    if n < 1:
        raise InvalidInputError(f"workers must be >= 1, got {workers}")
    from grains._threads import set_threads, share_of_cores

    # Each worker steps its beds on its share of the cores (the physics is the same on any number).
    ex = cf.ProcessPoolExecutor(max_workers=n, initializer=set_threads, initargs=(share_of_cores(n),))
    return ex, lambda: ex.shutdown(wait=True, cancel_futures=True)


def run_study(
    trials: Sequence[TrialSpec],
    calibrations: dict[str, Calibration],
    out_dir: str | os.PathLike[str],
    *,
    executor: cf.Executor | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool | None = None,
    log_dir: str | os.PathLike[str] | None = None,
    on_result: Callable[[TrialResult], None] | None = None,
) -> list[TrialResult]:
    """Runs ``trials`` in parallel; each result is written to ``out_dir/<trial>.json`` as it
    finishes. Trials whose file exists are not run again (their stored result is returned).
    With ``log_dir`` (a folder the workers can write to) each run's ProbeLog is saved there.
    Returns the results in the order of ``trials``."""
    names = [t.name() for t in trials]
    if len(set(names)) != len(names):
        raise InvalidInputError("trial names must be unique")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, TrialResult] = {}
    todo = []
    for t in trials:
        f = out / f"{t.name()}.json"
        stored = _stored_result(f)
        # A result of another spec of the same name, or from before the runs kept their
        # records (not readable as a TrialResult), is stale: run again.
        if stored is not None and stored.spec == t:
            results[t.name()] = stored
            continue
        if t.material not in calibrations:
            raise InvalidInputError(f"no calibration given for material {t.material!r}")
        todo.append(t)
    if progress is None:
        progress = sys.stderr.isatty()
    print(f"{len(trials)} trials: {len(results)} done before, {len(todo)} to run", file=sys.stderr)
    if todo:
        close: Callable[[], None] = lambda: None  # noqa: E731
        if executor is None:
            executor, close = make_executor(workers, scheduler)
        t0 = time.monotonic()
        try:
            futures = {
                executor.submit(
                    _job,
                    t.to_json(),
                    calibrations[t.material].to_toml(),
                    None if log_dir is None else str(log_dir),
                ): t
                for t in todo
            }
            for k, fut in enumerate(cf.as_completed(futures), 1):
                t = futures[fut]
                res = fut.result()
                _store_result(out / f"{t.name()}.json", res)
                results[t.name()] = res
                if on_result is not None:
                    on_result(res)
                elapsed = time.monotonic() - t0
                print(f"[{k}/{len(todo)}] {t.name()}: {res.verdict()}, {elapsed:.0f} s elapsed", file=sys.stderr)
        finally:
            close()
    return [results[n] for n in names]


@dataclass(frozen=True)
class Profile:
    """How big a study is. ``full`` (the default of ``grains experiment``): 60 trials per
    material on 30 packings (two cylinder positions each, the same positions in every
    material), 150 sham-buried control runs per material (five per packing: about 45 minutes
    of scored probing at MV 0.7 with a 10 cm approach, so 3 hours pooled over the four
    materials: with no false alarm in them, the one-sided 95 % bound is 1.0 an hour), 10 trials of cat litter at
    the non-optimal MV 0.5, a 10 cm approach. :meth:`paper` is the paper's size (20 trials on
    10 packings, 5 controls). ``quick``: a smoke run for CI (one trial and one control in
    sand, 3 cm approach)."""

    trials: int
    start_gap_m: float
    materials: tuple[str, ...]
    packings: int
    empty_runs: int
    off_optimal_trials: int = 0

    @classmethod
    def named(cls, quick: bool) -> Profile:
        if quick:
            return cls(trials=1, start_gap_m=0.03, materials=("sand",), packings=1, empty_runs=1, off_optimal_trials=1)
        return cls(
            trials=60,
            start_gap_m=0.10,
            materials=("sand", "cat_litter", "cassia_seed", "soybean"),
            packings=30,
            empty_runs=150,
            off_optimal_trials=10,
        )

    @classmethod
    def paper(cls) -> Profile:
        """The paper's study size: 20 trials per material on 10 packings, 5 controls each."""
        return dataclasses.replace(cls.named(False), trials=20, packings=10, empty_runs=5)

    def with_trials(self, trials: int) -> Profile:
        """This profile with ``trials`` trials per material; packings and the non-optimal-MV
        trials are capped at ``trials``, and the control runs scaled with it (at least one)."""
        if not (isinstance(trials, int) and trials >= 1):
            raise InvalidInputError(f"trials must be an integer >= 1, got {trials!r}")
        return dataclasses.replace(
            self,
            trials=trials,
            packings=min(self.packings, trials),
            empty_runs=max(1, round(self.empty_runs * trials / self.trials)),
            off_optimal_trials=min(self.off_optimal_trials, trials),
        )


def study_trials(profile: Profile, *, tune_on: str | None = None) -> list[TrialSpec]:
    """The trials of the paper's experiments for ``profile``: per material ``trials`` object
    runs on ``packings`` packings and ``empty_runs`` empty runs; in cat litter also the first
    ``off_optimal_trials`` of them at the non-optimal MV = 0.5. The fixed-force baselines need no runs of their
    own (:func:`summarize` applies them to the same runs); the threshold tuned on ``tune_on``
    comes from that material's empty runs, added here if it is not in the profile."""
    per: list[list[TrialSpec]] = []
    kw: dict[str, Any] = dict(n=profile.trials, packings=profile.packings, start_gap_m=profile.start_gap_m)
    for m in profile.materials:
        per.append(material_trials(m, n_empty=profile.empty_runs, **kw))
        if m == "cat_litter" and profile.off_optimal_trials:
            off = {**kw, "n": profile.off_optimal_trials, "packings": min(profile.packings, profile.off_optimal_trials)}
            per.append(material_trials(m, n_empty=0, speed_fraction=0.5, tag="-mv0.5", **off))
    if tune_on and tune_on not in profile.materials:
        per.append([t for t in material_trials(tune_on, n_empty=profile.empty_runs, **kw) if t.empty])
    # Round robin over the materials, so that a study cut short has some of each; a
    # packing's trials come together (its settled bed is cached once).
    return [t for batch in itertools.zip_longest(*per) for t in batch if t is not None]
