"""The ``grains`` command line.

Commands: ``calibrate``, ``run``, ``replay``, ``plot``, ``demo``, ``info`` (``grains COMMAND
--help`` explains each option, with units). Exit codes scripts can rely on:

* 0 — done;
* 1 — a bug in GRAINS (an error that is not a :class:`grains.GrainsError`): one line, with a
  request to report it (``GRAINS_DEBUG=1`` shows the traceback);
* 2 — a user error (a bad option, a bad, hostile or mismatched file, bad data, a missing
  optional dependency), printed as one line without a traceback;
* 3 — a numerical failure GRAINS could not recover from;
* 130 — interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

import grains
from grains import _cli_rig

EXIT_OK = 0
EXIT_BUG = 1
EXIT_USER_ERROR = 2
EXIT_NUMERICAL = 3
EXIT_INTERRUPTED = 130


def _has_testbed() -> bool:
    return hasattr(grains._grains, "SettledBed")


def _need_testbed(what: str) -> None:
    if not _has_testbed():
        raise grains.InvalidInputError(f"{what} needs the test bed: build the extension with the 'testbed' feature")


def _fractions(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _progress(args: argparse.Namespace) -> bool:
    """Progress on stderr unless ``--quiet``: a bar on a terminal, a line a minute in a log."""
    return not getattr(args, "quiet", False)


# -- commands ---------------------------------------------------------------------------------


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from grains.calibration import calibrate

    if args.log:
        from grains.replay import read_force_log

        streams = {}
        for item in args.log:
            mv, sep, path = item.partition("=")
            if not sep:
                raise grains.InvalidInputError(f"--log takes MV=PATH (e.g. 0.2=run.csv), got {item!r}")
            try:
                streams[float(mv)] = read_force_log(path)[1]
            except ValueError as exc:
                if isinstance(exc, grains.GrainsError):
                    raise
                raise grains.InvalidInputError(f"--log {item!r}: {mv!r} is not a speed fraction") from None
        source: object = streams
        fractions = args.speed_fractions or sorted(streams)
        material = args.material or "unknown"
        null_streams = [read_force_log(path)[1] for path in args.null_log] if args.null_log else None
    else:
        _need_testbed("calibrating on a material")
        from grains.testbed import GranularBed

        source = GranularBed(material=args.material or "sand", seed=args.seed)
        fractions = args.speed_fractions or list(grains.calibration.DEFAULT_SPEED_FRACTIONS)
        material = None
        if args.null_log:
            raise grains.InvalidInputError("--null-log goes with --log (recorded streams); a test bed probes its own")
        null_streams = None
    name = (args.material or "unknown") if args.log else source.material.name
    out = Path(args.out or f"calibration_{name}.toml")
    work_dir = None
    if not args.log:
        work_dir = Path(args.work_dir) if args.work_dir else out.with_name(out.name + ".parts")
    jobs = args.jobs if args.jobs is not None else max(1, min(6, os.cpu_count() or 1))
    report = calibrate(
        source,
        speed_fractions=fractions,
        circle_radius_m=args.circle_radius_cm / 100,
        advance_m=args.advance_cm / 100,
        advance_total_m=args.distance_cm / 100,
        pattern_loops=args.pattern_loops,
        depth_m=args.depth_cm / 100,
        material=material,
        progress=_progress(args),
        jobs=jobs,
        work_dir=work_dir,
        threshold_rule=args.threshold_rule,
        false_alarms_per_hour=args.false_alarms_per_hour,
        null_packings=args.null_packings,
        null_streams=null_streams,
    )
    print(report.table())
    out.parent.mkdir(parents=True, exist_ok=True)
    report.calibration.save(out)
    if work_dir is not None and not args.work_dir:
        shutil.rmtree(work_dir, ignore_errors=True)
    csv_path = Path(args.csv) if args.csv else out.with_suffix(".csv")
    report.to_csv(csv_path)
    print(f"wrote {out} and {csv_path}")
    _cli_rig.set_result(args, _cli_rig.calibration_doc(report, out, csv_path))
    return EXIT_OK


def _calibration_for(args: argparse.Namespace, material: str) -> grains.Calibration:
    if args.calibration:
        return grains.Calibration.load(args.calibration)
    return grains.Calibration.for_material(material)


def _cmd_run(args: argparse.Namespace) -> int:
    if (code := _cli_rig.run_on_rig(args)) is not None:
        return code
    _need_testbed("grains run")
    from grains.experiments import TrialSpec, run_trial

    cal = _calibration_for(args, args.material)
    spec = TrialSpec(
        material=args.material,
        seed=args.seed,
        object_x_m=args.object_x_cm / 100,
        start_gap_m=args.start_gap_cm / 100,
        detector="force" if args.force_threshold_n is not None else "grains",
        force_threshold_n=args.force_threshold_n or 15.0,
    )
    out = Path(args.out)
    result = run_trial(spec, cal, out_dir=out, figure=True, progress=_progress(args))
    zeta = result.sensing_range_m
    who = "GRAINS" if spec.detector == "grains" else f"the {spec.force_threshold_n:g} N force threshold"
    if result.stop_index is not None and zeta is not None:
        print(f"{who} stopped the probe {result.stop_t_s:.2f} s into the run: sensing range ζ = {100 * zeta:.1f} cm")
    else:
        print(f"{who} raised no alarm")
    print(f"collided: {'yes' if result.collided else 'no'}")
    for path in (result.figure, result.log):
        if path:
            print(f"wrote {path}")
    _cli_rig.set_result(args, result.to_json())
    return EXIT_OK


def _cmd_replay(args: argparse.Namespace) -> int:
    from grains.replay import iter_force_log, match_sample_rate, replay_stream

    if _cli_rig.reads_whole(args):
        # A bag, standard input, or a CSV with mapped columns: read whole (grains.io).
        t, force, material = _cli_rig.read_log(args)
        chunks = iter([(t, force)])
    else:
        # A CSV or a ProbeLog: read and pushed chunk by chunk, in bounded memory.
        material, chunks = iter_force_log(args.log)
    rate = args.sample_rate_hz
    if args.threshold is not None:
        if args.period_samples is None:
            raise grains.InvalidInputError("--threshold needs --period-samples")
        detector = grains.ProximityDetector(
            threshold=args.threshold,
            period_samples=args.period_samples,
            window=args.window,
            horizon=args.horizon or args.window // 2,
        )
    else:
        cal = grains.Calibration.load(args.calibration) if args.calibration else None
        if cal is None:
            if material is None:
                raise grains.InvalidInputError(
                    "the log names no material: give --calibration FILE, or --threshold and --period-samples"
                )
            # The log's material names a calibration; it never picks a file (a name, checked).
            cal = grains.Calibration.for_material(material, folder=args.calibration_dir)
        detector = cal.detector()
        rate = cal.sample_rate_hz if rate is None else rate
    if rate is not None:
        chunks = match_sample_rate(chunks, rate, resample=args.resample, where=str(args.log))
    elif args.resample:
        raise grains.InvalidInputError("--resample needs a calibration or --sample-rate-hz")
    summary = replay_stream(chunks, detector, out=args.out)
    if args.out:
        print(f"wrote {args.out}")
    print(summary.summary())
    _cli_rig.set_result(args, _cli_rig.replay_doc(summary))
    return EXIT_OK


def _cmd_plot(args: argparse.Namespace) -> int:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise grains.InvalidInputError(
            "grains plot needs matplotlib: pip install 'grains[plot]' (or pip install matplotlib)"
        ) from None
    from grains.plots import plot_log

    calibration = args.calibration
    if calibration is None:
        # The log names its material; checked here so that a log without one is a user error.
        log = grains.ProbeLog.load(args.log)
        name = log.material_name()
        if name is None:
            raise grains.InvalidInputError(f"{args.log}: the log names no material; give --calibration FILE")
        calibration = grains.Calibration.for_material(name, folder=args.calibration_dir)
    out = plot_log(args.log, args.out, calibration=calibration)
    print(f"wrote {out}")
    return EXIT_OK


def _cmd_experiment(args: argparse.Namespace) -> int:
    _need_testbed("grains experiment")
    from grains import experiments as ex

    if args.quick and args.paper_size:
        raise grains.InvalidInputError("--quick and --paper-size are two different sizes: give one")
    profile = ex.Profile.paper() if args.paper_size else ex.Profile.named(args.quick)
    if args.materials:
        profile = dataclasses.replace(profile, materials=tuple(args.materials))
    if args.trials is not None:
        if args.trials < 1:
            raise grains.InvalidInputError(f"--trials must be >= 1, got {args.trials}")
        profile = profile.with_trials(args.trials)
    if args.start_gap_cm is not None:
        profile = dataclasses.replace(profile, start_gap_m=args.start_gap_cm / 100)
    out = Path(args.out)
    trials_dir = out / "trials"
    log_dir = None if args.scheduler else out / "logs"

    def cal_of(m: str) -> grains.Calibration:
        return grains.Calibration.for_material(m, folder=args.calibration_dir or None)

    needed = set(profile.materials) | ({args.tune_on} if args.tune_on else set())
    cals = {m: cal_of(m) for m in sorted(needed)}
    trials = ex.study_trials(profile, tune_on=args.tune_on)
    results = ex.run_study(
        trials,
        cals,
        trials_dir,
        workers=args.workers,
        scheduler=args.scheduler,
        log_dir=log_dir,
        progress=_progress(args),
    )
    # The fixed-force baselines on the same runs: the paper's 15 N, and a threshold tuned on
    # another material (1.1 x the largest force of its empty runs).
    thresholds = [15.0]
    tuned = ex.tuned_force_threshold(results, args.tune_on) if args.tune_on else None
    if tuned is not None:
        print(f"force threshold tuned on {args.tune_on}: {tuned:g} N (1.1 x its largest empty-run force)")
        thresholds.append(tuned)
    elif args.tune_on:
        print(f"no empty runs in {args.tune_on}: no tuned force threshold", file=sys.stderr)
    doc = ex.write_summary(
        [r for r in results if r.spec.material in profile.materials],
        {m: cals[m] for m in profile.materials},
        out / "summary.json",
        force_thresholds=thresholds,
        extra={"tuned_force_threshold": {"material": args.tune_on, "threshold_n": tuned}} if tuned else None,
    )
    print(ex.format_groups(doc["groups"]))
    from grains import plots

    png = plots.plot_zeta_boxplot(doc["groups"], out / "zeta_boxplot.png", reference_cm=ex.paper.MEDIAN_ZETA_CM)
    sweep = plots.plot_threshold_sweep(doc["threshold_sweep"], out / "threshold_sweep.png")
    print(f"wrote {out / 'summary.json'}, {png} and {sweep}")
    if log_dir is not None:
        first = next((r for r in results if r.spec.material == "sand" and not r.empty), None)
        if first is not None and (log_dir / f"{first.trial}.npz").exists():
            fig = plots.plot_log(log_dir / f"{first.trial}.npz", out / f"{first.trial}.png", calibration=cals["sand"])
            print(f"wrote {fig}")
    return EXIT_OK


def _cmd_demo(args: argparse.Namespace) -> int:
    source = args.source
    if source == "auto":
        source = "testbed" if _has_testbed() else "generated"
    if source == "generated":
        from grains.demo import replay_generated

        replay_generated(args.out, seed=args.seed)
    else:
        from grains.demo import testbed_demo

        testbed_demo(args.out, seed=args.seed, progress=_progress(args))
    return EXIT_OK


def _cmd_results_page(args: argparse.Namespace) -> int:
    import json

    from grains.experiments import fill_results_page

    page = Path(args.page)
    summary = Path(args.summary) if args.summary else page.parent / "results" / "summary.json"
    try:
        text = page.read_text(encoding="utf-8")
        doc = json.loads(summary.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise grains.InvalidInputError(f"cannot read the page or its summary: {e}") from None
    new = fill_results_page(text, doc)
    if args.check:
        if new != text:
            print(f"{page}: out of date; run grains results-page {page}", file=sys.stderr)
            return EXIT_USER_ERROR
        print(f"{page}: up to date")
        return EXIT_OK
    page.write_text(new, encoding="utf-8")
    print(f"{page}: {'updated' if new != text else 'already up to date'}")
    return EXIT_OK


def _load_part(part: Path) -> tuple[dict | None, str]:
    """A validation part's document (one material's figures), or None and why it cannot be read."""
    import json

    try:
        doc = json.loads(part.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        return None, str(e)
    if not isinstance(doc, dict):
        return None, "it is not a JSON object"
    return doc, ""


def _part_checks(part: Path, profile: str) -> tuple[list[dict] | None, str]:
    """The checks of a validation part measured on this bed model with ``profile``, or None and
    why not."""
    from grains.testbed import BED_MODEL

    doc, why = _load_part(part)
    if doc is None:
        return None, f"cannot read it: {why}"
    if doc.get("bed_model") != BED_MODEL or doc.get("profile") != profile:
        return None, "it is now of another bed model or profile"
    checks = _named_checks(doc)
    if checks is None:
        return None, "its checks are not a list of named checks"
    return checks, ""


def _named_checks(doc: dict) -> list[dict] | None:
    """A validation part's checks, or None if they are not a list of named checks."""
    checks = doc.get("checks")
    if not isinstance(checks, list) or not all(isinstance(c, dict) and isinstance(c.get("name"), str) for c in checks):
        return None
    return checks


def _write_replacing(path: Path, text: str) -> None:
    """Writes ``text`` to ``path`` whole or not at all: a reader never sees half a file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _cmd_validate_bed(args: argparse.Namespace) -> int:
    import json

    from grains._lock import file_lock
    from grains.testbed import BED_MODEL, MATERIALS
    from grains.testbed import validation as V

    profile = V.QUICK if args.quick else V.FULL
    out = Path(args.out or ("docs/testbed-validation.md" if args.quick else "docs/testbed-validation-full.md"))
    folder = out.with_suffix("")  # docs/testbed-validation/ beside docs/testbed-validation.md
    materials = args.material or list(MATERIALS)
    for m in materials:
        if m not in MATERIALS:
            raise grains.InvalidInputError(f"unknown material {m!r}; choose from {', '.join(MATERIALS)}")
    sizes_file = folder / "grain_size.json"
    if args.check and args.render:
        raise grains.InvalidInputError("--check and --render exclude each other")
    only = [c.strip() for c in args.only.split(",")] if args.only else None
    unknown = [c for c in only or () if c not in V.BANDS]
    if unknown:
        names = ", ".join(map(repr, unknown))
        raise grains.InvalidInputError(f"unknown check(s) {names}; choose from {', '.join(V.BANDS)}")
    if args.grain_size and not (args.check or args.render):
        folder.mkdir(parents=True, exist_ok=True)
        runs = json.loads(sizes_file.read_text(encoding="utf-8")) if sizes_file.exists() else []
        for size_mm in args.grain_size:
            for seed in range(args.packings):
                if any(
                    abs(r["size_m"] - size_mm / 1000) < 1e-9 and r["seed"] == seed and r.get("bed_model") == BED_MODEL
                    for r in runs
                ):
                    continue
                runs.append({**V.grain_size_run(size_mm / 1000, seed), "bed_model": BED_MODEL})
                if not args.quiet:
                    print(f"grain size {size_mm:g} mm, packing {seed}: {runs[-1]}", file=sys.stderr, flush=True)
                sizes_file.write_text(json.dumps(runs, indent=1) + "\n", encoding="utf-8")
        materials = []
    if not (args.check or args.render):
        folder.mkdir(parents=True, exist_ok=True)
        for m in materials:
            part = folder / f"{m}.json"
            kept: list[dict] = []  # the part's other checks, when --only measures some of them again
            if part.exists() and not args.force:
                old = _load_part(part)[0] or {}  # unreadable: as if measured on an unknown model
                model = old.get("bed_model")
                if model == BED_MODEL and only is None:
                    print(f"{m}: measured already ({part}); --force measures it again, --only some of its checks")
                    continue
                if model == BED_MODEL:
                    if old.get("profile") != profile.name:
                        raise grains.InvalidInputError(
                            f"{m} was measured with the {old.get('profile')!r} profile, not {profile.name!r}: "
                            "measure all its checks again (without --only), "
                            "or add --force to keep only the checks named"
                        )
                    checks_old = _named_checks(old)
                    if checks_old is None:
                        raise grains.InvalidInputError(f"cannot read {part}: its checks are not a list of named checks")
                    kept = checks_old
                else:
                    was = V.model_name(model)
                    if only:  # the part would keep only these checks: the others would be lost
                        raise grains.InvalidInputError(
                            f"{m} was measured on {was}, not this one ({BED_MODEL}): measure all its checks "
                            "again (without --only), or add --force to keep only the checks named"
                        )
                    print(f"{m}: measured on {was}, not this one ({BED_MODEL}): measuring again")
            say = None if args.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
            measured = V.as_dicts(V.run(m, profile, only=only, log=say))
            # Held from the part's re-read to its replace, so that two runs finishing at once
            # write one after the other, the second with the first's checks.
            with file_lock(folder / f".{m}.lock"):
                if only is not None and not args.force and part.exists():
                    # A run of other checks of this material may have written the part while
                    # this one measured: its checks are kept too (read again now).
                    now, why = _part_checks(part, profile.name)
                    if now is None:
                        print(f"{m}: {part} changed while measuring and {why}; keeping the checks read before")
                    else:
                        kept = now
                # Those measured again replace theirs in place; the part's other checks are kept as they were.
                new = {c["name"]: c for c in measured}
                merged = [new.pop(c["name"], c) for c in kept] + list(new.values())
                doc = {
                    "profile": profile.name,
                    "bed_model": BED_MODEL,
                    "material": m,
                    "settings": V.engine_settings(),
                    "checks": merged,
                }
                _write_replacing(part, json.dumps(doc, indent=1) + "\n")
    parts = {}
    for m in MATERIALS:
        part = folder / f"{m}.json"
        if part.exists():
            doc, why = _load_part(part)
            if doc is None:
                raise grains.InvalidInputError(f"cannot read {part}: {why}")
            parts[m] = doc
    try:
        sizes = json.loads(sizes_file.read_text(encoding="utf-8")) if sizes_file.exists() else []
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise grains.InvalidInputError(f"cannot read {sizes_file}: {e}") from None
    text = V.render_from_dicts(parts, sizes)
    if args.check:
        old = out.read_text(encoding="utf-8") if out.exists() else ""
        if old != text:
            print(f"{out}: out of date; run grains validate-bed", file=sys.stderr)
            return EXIT_USER_ERROR
        print(f"{out}: up to date")
        return EXIT_OK
    out.write_text(text, encoding="utf-8")
    n = sum(1 for d in parts.values() for c in d["checks"] if c["passed"])
    total = sum(len(d["checks"]) for d in parts.values())
    print(f"{out}: {n} of {total} checks within their band ({', '.join(parts)})")
    return EXIT_OK


def _cmd_info(args: argparse.Namespace) -> int:
    print(f"grains {grains.__version__}; test bed: {'yes' if _has_testbed() else 'no'}")
    print(f"shipped calibrations: {', '.join(grains.Calibration.shipped_materials()) or 'none'}")
    return EXIT_OK


# -- the parser -------------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="grains",
        description="GRAINS: feel a buried object through granules before touching it.",
        epilog="exit codes: 0 done, 1 a bug (please report it), 2 user error, 3 numerical failure, 130 interrupted",
    )
    _cli_rig.add_global_options(p)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    c = sub.add_parser(
        "calibrate",
        help="calibrate D = {MV*, T*, z̄} for a material (test bed) or from recorded logs",
        description="Sweeps the speed fraction MV over empty-container spirals, fits pattern k and "
        "z-scores pattern k+1, and writes the winner with its context as TOML (and the table as CSV).",
    )
    c.add_argument("--material", help="test-bed preset to calibrate in (sand, cat_litter, cassia_seed, soybean)")
    c.add_argument(
        "--log",
        action="append",
        metavar="MV=PATH",
        help="a recorded empty-container stream at speed fraction MV (CSV or saved ProbeLog .npz); "
        "repeat once per MV instead of --material",
    )
    c.add_argument("--speed-fractions", type=_fractions, help="comma-separated MV_i (default 0.2,0.3,0.4,0.5,0.6,0.7)")
    c.add_argument("--distance-cm", type=float, default=20.0, help="spiral advance per MV, cm (default 20)")
    c.add_argument(
        "--pattern-loops", type=float, default=2.0, help="spiral loops per force pattern, at least 2 (default 2)"
    )
    c.add_argument("--circle-radius-cm", type=float, default=2.0, help="spiral circle radius CR, cm (default 2)")
    c.add_argument("--advance-cm", type=float, default=1.0, help="spiral advance per loop AV, cm (default 1)")
    c.add_argument("--depth-cm", type=float, default=4.0, help="probe depth in the test bed, cm (default 4)")
    c.add_argument("--seed", type=int, default=0, help="test-bed seed (default 0)")
    c.add_argument(
        "--jobs",
        type=int,
        help="test-bed spirals probed at once, one process each (default: the number of cores, at most 6)",
    )
    c.add_argument(
        "--work-dir",
        help="folder keeping each finished spiral's stream, so that a cut-off calibration resumes "
        "(default: the --out path with .parts; removed when the calibration is written)",
    )
    c.add_argument(
        "--threshold-rule",
        choices=grains.calibration.THRESHOLD_RULES,
        default=grains.calibration.DEFAULT_THRESHOLD_RULE,
        help="how z̄ is chosen: for a stated false-alarm rate from the detector's own z-scores on further "
        "empty packings (default gumbel_block_maxima), or paper_max, the paper's largest z at MV* (no stated rate)",
    )
    c.add_argument(
        "--false-alarms-per-hour",
        type=float,
        default=grains.calibration.DEFAULT_FALSE_ALARMS_PER_HOUR,
        help="the rate z̄ is chosen for, false alarms per hour of probing, at most with 95%% confidence (default 1)",
    )
    c.add_argument(
        "--null-packings",
        type=int,
        default=grains.calibration.DEFAULT_NULL_PACKINGS,
        help="further empty packings the threshold's fit rests on (test bed: seeds SEED+1...; default 6)",
    )
    c.add_argument(
        "--null-log",
        action="append",
        metavar="PATH",
        help="with --log: a recorded empty-container stream at MV* from another packing, for the threshold's fit; "
        "repeat once per packing (at least 5)",
    )
    c.add_argument("--out", help="calibration file to write (default calibration_MATERIAL.toml)")
    c.add_argument("--csv", help="table to write as CSV (default: the --out path with .csv)")
    c.add_argument("--quiet", action="store_true", help="no progress output")
    _cli_rig.add_json_option(c)
    c.set_defaults(func=_cmd_calibrate)

    r = sub.add_parser(
        "run",
        help="one detection run on the test bed: prints ζ, writes the figure",
        description="Spirals the probe towards a buried cylinder (radius 2 cm, top 1 cm deep) with the "
        "material's calibration, stops at the alarm, prints the sensing range ζ and whether it collided, "
        "and writes a figure like the paper's Fig. 6 and the run's log.",
    )
    r.add_argument("--material", default="sand", help="test-bed preset (default sand)")
    r.add_argument("--calibration", help="calibration TOML (default: the one shipped for --material)")
    r.add_argument("--seed", type=int, default=0, help="bed seed (default 0)")
    r.add_argument("--object-x-cm", type=float, default=20.0, help="cylinder centre along the bed, cm (default 20)")
    r.add_argument(
        "--start-gap-cm",
        type=float,
        default=10.0,
        help="gap between the start of the spiral and the cylinder's surface, cm (default 10)",
    )
    r.add_argument(
        "--force-threshold-n",
        type=float,
        help="use the baseline fixed force threshold (N) instead of GRAINS (the paper's is 15)",
    )
    r.add_argument("--out", default="out", help="folder for the figure and log (default out)")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    _cli_rig.add_run_options(r)
    r.set_defaults(func=_cmd_run)

    rp = sub.add_parser(
        "replay",
        help="run the detector over a recorded log (CSV or saved ProbeLog)",
        description="Replays a recorded force stream through a ProximityDetector. CSV columns: t_s (s), "
        "fx_n (N), fy_n (N), with a header row; a ProbeLog .npz written by the test bed also works.",
    )
    rp.add_argument("log", help="the recorded log: .csv (t_s, fx_n, fy_n) or .npz (ProbeLog)")
    rp.add_argument("--calibration", help="calibration TOML (default: the shipped one for the log's material)")
    rp.add_argument("--threshold", type=float, metavar="Z", help="z̄ instead of a calibration (needs --period-samples)")
    rp.add_argument(
        "--period-samples", type=float, metavar="SAMPLES", help="force period T, samples (with --threshold)"
    )
    rp.add_argument(
        "--window",
        type=int,
        default=2000,
        metavar="SAMPLES",
        help="window M, samples (with --threshold; default 2000)",
    )
    rp.add_argument(
        "--horizon", type=int, metavar="SAMPLES", help="horizon M*, samples (with --threshold; default M/2)"
    )
    rp.add_argument(
        "--calibration-dir",
        help="folder of MATERIAL.toml calibrations to pick the log's material from (default: the shipped ones)",
    )
    rp.add_argument(
        "--sample-rate-hz",
        type=float,
        metavar="HZ",
        help="the rate the log must have (default: the calibration's; the log's is the median of its intervals)",
    )
    rp.add_argument(
        "--resample",
        action="store_true",
        help="resample a log recorded faster than the calibration's rate (anti-alias low-pass, then "
        "interpolation) instead of refusing it (a rate more than 2%% off is refused without it)",
    )
    rp.add_argument("--out", help="write the decisions as CSV")
    _cli_rig.add_replay_options(rp)
    rp.set_defaults(func=_cmd_replay)

    pl = sub.add_parser(
        "plot", help="plot a saved ProbeLog: force, z-score and top view", description="Plots a saved ProbeLog."
    )
    pl.add_argument("log", help="a ProbeLog .npz")
    pl.add_argument("--calibration", help="calibration TOML to replay the detector with (default: shipped)")
    pl.add_argument("--calibration-dir", help="folder of MATERIAL.toml calibrations (default: the shipped ones)")
    pl.add_argument("--out", help="PNG to write (default: the log's path with .png)")
    pl.set_defaults(func=_cmd_plot)

    e = sub.add_parser(
        "experiment",
        help="the paper's experiments on the test bed (trials in parallel, resumable)",
        description="Runs the studies: per material N detection trials towards a buried cylinder with seeded "
        "variation (bed packing, cylinder position +-1 cm) and N empty-bed runs (false alarms); cat litter "
        "also at the non-optimal MV 0.5; in sand the fixed-force baselines. Each trial's result is written "
        "as it finishes (OUT/trials/*.json); finished trials are skipped when run again. Writes "
        "OUT/summary.json, OUT/zeta_boxplot.png and the detection figures.",
    )
    e.add_argument("--quick", action="store_true", help="a short profile: 1 trial + 1 empty run in sand, 3 cm approach")
    e.add_argument(
        "--paper-size",
        action="store_true",
        help="the paper's size: 20 trials on 10 packings and 5 controls per material (default: 60 trials on "
        "30 packings and 150 sham-buried controls, 3 h of control probing pooled)",
    )
    e.add_argument("--trials", type=int, help="trials per material (default 60; --paper-size 20; --quick 1)")
    e.add_argument(
        "--materials", type=lambda s: [m for m in s.split(",") if m], help="comma-separated presets (default: all four)"
    )
    e.add_argument("--start-gap-cm", type=float, help="approach: spiral front to cylinder surface at start, cm")
    e.add_argument(
        "--tune-on",
        help=(
            "also apply the fixed-force baseline with a threshold tuned on this material's empty runs "
            "(1.1 x their largest force, N)"
        ),
    )
    e.add_argument("--calibration-dir", help="folder of MATERIAL.toml calibrations (default: the shipped ones)")
    e.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    e.add_argument("--scheduler", help="Dask scheduler address (tcp://host:8786) to run the trials on instead")
    e.add_argument("--out", default="out/experiments", help="output folder (default out/experiments)")
    e.add_argument("--quiet", action="store_true", help="no progress output")
    e.set_defaults(func=_cmd_experiment)

    d = sub.add_parser("demo", help="the Quick-start run: a detection on the test bed, with a plot")
    d.add_argument(
        "--source",
        choices=["auto", "testbed", "generated"],
        default="auto",
        help="testbed: a probe spirals towards a buried cylinder in the simulated bed; "
        "generated: a replay on a formula stream (default: testbed when built with it)",
    )
    d.add_argument("--out", default="out", help="folder for the plot (default out)")
    d.add_argument("--seed", type=int, default=0, help="bed seed (default 0)")
    d.add_argument("--quiet", action="store_true", help="no progress output")
    d.set_defaults(func=_cmd_demo)

    rpg = sub.add_parser(
        "results-page",
        help="fill the tables of a results page (docs/results.md) from a study's summary.json",
        description="Replaces each region between <!-- table:NAME --> and <!-- /table --> of a Markdown page "
        "with that table made from a study's summary (groups, paper, calibration, sweep).",
    )
    rpg.add_argument("page", help="the Markdown page")
    rpg.add_argument("summary", nargs="?", help="the study's summary.json (default: results/summary.json beside it)")
    rpg.add_argument("--check", action="store_true", help="only check: exit 2 if the page is out of date")
    rpg.set_defaults(func=_cmd_results_page)

    vb = sub.add_parser(
        "validate-bed",
        help="measure the test bed against granular physics and write its validation page",
        description="Runs the bed's validation checks (angle of repose, packing, drag, convergence, wedge, "
        "fluctuation, force near a cylinder) per material, stores each material's figures in a JSON file "
        "beside the page (a material measured already on this bed model is skipped: the run is resumable; one "
        "measured on another model is measured again) and writes the page.",
    )
    vb.add_argument("--material", action="append", help="a preset (repeatable; default all four)")
    vb.add_argument(
        "--out",
        help="the page (default docs/testbed-validation-full.md, with --quick docs/testbed-validation.md); "
        "its materials' figures are kept in the folder of its name",
    )
    vb.add_argument("--quick", action="store_true", help="the short profile (CI): shorter drags, one packing")
    vb.add_argument(
        "--only",
        help="comma-separated check names (default all); for a material measured already on this bed model, "
        "these are measured again and its other checks kept",
    )
    vb.add_argument("--force", action="store_true", help="measure materials measured already again")
    vb.add_argument("--check", action="store_true", help="only check that the page matches its JSON files")
    vb.add_argument(
        "--render", action="store_true", help="only write the page from its JSON files (nothing is measured)"
    )
    vb.add_argument(
        "--grain-size",
        type=float,
        action="append",
        metavar="MM",
        help="run the coarse-graining study at this sand grain size instead of the checks (repeatable; "
        "finished packings are kept in grain_size.json and skipped)",
    )
    vb.add_argument("--packings", type=int, default=3, help="packings per grain size (default 3)")
    vb.add_argument("--quiet", action="store_true", help="no progress output")
    vb.set_defaults(func=_cmd_validate_bed)

    i = sub.add_parser("info", help="print the version, the build and the shipped calibrations")
    i.set_defaults(func=_cmd_info)
    _cli_rig.add_record_command(sub)
    _cli_rig.polish(p)
    return p


def _one_line(exc: BaseException, limit: int = 500) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        with _cli_rig.output(args):
            return int(args.func(args))
    except grains.NumericalError as exc:
        print(f"grains: numerical failure: {_one_line(exc)}", file=sys.stderr)
        return EXIT_NUMERICAL
    except grains.GrainsError as exc:
        print(f"grains: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except OSError as exc:
        print(f"grains: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("grains: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BaseException as exc:  # noqa: B036 -- pyo3's PanicException derives from BaseException
        if isinstance(exc, SystemExit | GeneratorExit):
            raise
        if os.environ.get("GRAINS_DEBUG"):
            raise
        print(
            f"grains: internal error ({type(exc).__name__}: {_one_line(exc, 300)}); this is a bug in GRAINS, "
            "please report it with the command line (GRAINS_DEBUG=1 shows the traceback)",
            file=sys.stderr,
        )
        return EXIT_BUG


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
