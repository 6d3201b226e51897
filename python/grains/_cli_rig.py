"""The command line's real-rig parts, kept out of ``cli.py``: ``grains record``, ``run --rig``,
``replay BAG --topic``, ``--json``, ``--version``, ``-v/--log-level``, and the metavars.

``cli.py`` calls these functions; each is small and has no other caller."""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

import grains

__all__ = [
    "add_global_options",
    "add_json_option",
    "add_record_command",
    "add_replay_options",
    "add_run_options",
    "calibration_doc",
    "output",
    "polish",
    "read_log",
    "replay_doc",
    "run_on_rig",
    "set_result",
]

_RESULT = "_grains_json_result"
_LEVELS = ("debug", "info", "warning", "error")


# -- options ----------------------------------------------------------------------------------


def add_global_options(p: argparse.ArgumentParser) -> None:
    """``--version`` and ``-v``/``--log-level`` on the top-level parser."""
    p.add_argument("--version", action="version", version=f"grains {grains.__version__}")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-v info, -vv debug)")
    p.add_argument("--log-level", choices=_LEVELS, help="log level on stderr (default warning)")


def add_json_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print the result as one JSON document on stdout")


def _xy(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"X,Y must be finite, got {text!r}")
    return (x, y)


def add_run_options(r: argparse.ArgumentParser) -> None:
    """``run --rig/--ft`` and the real arm's probe settings."""
    g = r.add_argument_group("real rig (see README: On a real arm)")
    g.add_argument(
        "--rig",
        metavar="RIG",
        help="sim:MATERIAL (the test bed, the default: sim:--material), ur:HOST (a UR arm), fake (a dry-run arm), "
        "or a rig .toml file",
    )
    g.add_argument(
        "--ft",
        metavar="SENSOR",
        help="force sensor of a real arm: ft300:/dev/ttyUSB0, urcap:HOST, ati:HOST, onrobot:HOST, ur "
        "(the arm's own wrist sensor, e-Series only; the default)",
    )
    g.add_argument("--start", type=_xy, metavar="X,Y", help="spiral start in the arm's base frame, m")
    g.add_argument("--end", type=_xy, metavar="X,Y", help="spiral end in the arm's base frame, m")
    g.add_argument("--surface-z", type=float, metavar="M", help="height of the granular surface in the base frame, m")
    g.add_argument("--depth-cm", type=float, metavar="CM", help="probe depth below the surface, cm (default 4)")
    g.add_argument("--zero-s", type=float, metavar="S", help="still period for zeroing at rest, s (default 2)")
    g.add_argument(
        "--silence-ms",
        type=float,
        metavar="MS",
        help="longest gap between the sensor's samples before a fail-safe stop, ms (default: the sensor's own, "
        "or [sensor] silence_ms)",
    )
    g.add_argument(
        "--max-missed-periods",
        type=int,
        metavar="N",
        help="loop periods missed in a row before a fail-safe stop (default 3, or [probe] max_missed_periods)",
    )
    add_json_option(r)


def add_replay_options(rp: argparse.ArgumentParser) -> None:
    rp.add_argument(
        "--topic",
        metavar="TOPIC",
        help="wrench topic of a ROS bag (default /force_torque_sensor_broadcaster/wrench, or the only one)",
    )
    rp.add_argument(
        "--stamps",
        choices=("header", "receive"),
        default="header",
        help="bag times: the messages' header stamps (default) or when they were recorded",
    )
    rp.add_argument(
        "--columns",
        metavar="t_s=NAME,fx_n=NAME,fy_n=NAME",
        help="CSV column names for time (s) and the horizontal forces (N), when they differ from t_s, fx_n, fy_n",
    )
    add_json_option(rp)


def add_record_command(sub: Any) -> None:
    rec = sub.add_parser(
        "record",
        help="record a force sensor (or convert a bag) to a CSV that grains replay reads",
        description="Reads a force source for --seconds and writes t_s, fx_n, fy_n (plus fz_n, tx_nm, ty_nm, "
        "tz_nm) as CSV; resampled to --rate with the causal anti-aliasing filter unless --raw. A recorded "
        "log (ROS bag, ur_rtde CSV, mapped CSV, '-') as --source is converted instead.",
    )
    rec.add_argument(
        "--source",
        required=True,
        metavar="SENSOR|LOG",
        help="ft300:/dev/ttyUSB0, urcap:HOST, ati:HOST, onrobot:HOST, ur:HOST, or a log file / bag / '-'",
    )
    rec.add_argument("--seconds", type=float, default=10.0, metavar="S", help="how long to record, s (default 10)")
    rec.add_argument("--rate", type=float, default=62.5, metavar="HZ", help="output sample rate, Hz (default 62.5)")
    rec.add_argument("--raw", action="store_true", help="write the source's own samples, not resampled")
    rec.add_argument("--zero", action="store_true", help="bias the sensor first (where it has a bias command)")
    rec.add_argument("--topic", metavar="TOPIC", help="wrench topic when --source is a ROS bag")
    rec.add_argument("--columns", metavar="t_s=NAME,fx_n=NAME,fy_n=NAME", help="column names of a CSV --source")
    rec.add_argument("--material", metavar="NAME", help="material named in the CSV (# material: NAME)")
    rec.add_argument("--out", default="recording.csv", metavar="CSV", help="file to write (default recording.csv)")
    rec.add_argument("--quiet", action="store_true", help="no progress output")
    add_json_option(rec)
    rec.set_defaults(func=cmd_record)


_METAVARS = {
    "threshold": "Z",
    "periodicity": "SAMPLES",
    "period_samples": "SAMPLES",
    "window": "SAMPLES",
    "horizon": "SAMPLES",
    "force_threshold_n": "N",
    "seed": "INT",
    "workers": "N",
    "trials": "N",
    "pattern_pass": "LOOPS",
    "pattern_loops": "LOOPS",
    "speed_fractions": "MV,MV,...",
    "out": "PATH",
    "calibration": "TOML",
    "calibration_dir": "DIR",
    "scheduler": "tcp://HOST:PORT",
}


def polish(p: argparse.ArgumentParser) -> None:
    """Metavars that say the unit (``--threshold Z``, ``--window SAMPLES``, ``--*-cm CM``) and
    the test bed's presets as the choices of ``run --material``, on the finished parser."""
    try:
        from grains.testbed._objects import MATERIALS

        presets = sorted(MATERIALS)
    except ImportError:  # built without the test bed: no presets to offer
        presets = []
    for action in p._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sp in action.choices.items():
                for a in sp._actions:
                    if not a.option_strings or a.metavar is not None or a.nargs == 0:
                        continue
                    if a.dest in _METAVARS:
                        a.metavar = _METAVARS[a.dest]
                    elif a.dest.endswith("_cm"):
                        a.metavar = "CM"
                    elif a.dest.endswith("_n"):
                        a.metavar = "N"
                    if a.dest == "material" and presets:
                        if name == "run":
                            a.choices = presets
                            a.metavar = "{" + ",".join(presets) + "}"
                        elif name == "calibrate":
                            a.metavar = "{" + ",".join(presets) + "}|NAME"


# -- results and output -----------------------------------------------------------------------


def set_result(args: argparse.Namespace, doc: dict[str, Any]) -> None:
    """The command's machine-readable result, printed by :func:`output` under ``--json``."""
    setattr(args, _RESULT, doc)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return _jsonable(x.item())
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, Path):
        return str(x)
    return x


@contextlib.contextmanager
def output(args: argparse.Namespace) -> Iterator[None]:
    """Sets the log level; under ``--json`` the commands' text goes to stderr and the result
    document to stdout (also ``{"error": ...}`` on a failure)."""
    level = args.log_level or {0: "warning", 1: "info"}.get(getattr(args, "verbose", 0), "debug")
    logging.basicConfig(level=level.upper(), format="grains: %(levelname)s: %(message)s", stream=sys.stderr)
    logging.getLogger("grains").setLevel(level.upper())
    if not getattr(args, "json", False):
        yield
        return
    real = sys.stdout
    failed: BaseException | None = None
    with contextlib.redirect_stdout(sys.stderr):
        try:
            yield
        except BaseException as e:
            failed = e
    doc = getattr(args, _RESULT, None)
    if failed is not None and doc is None:
        doc = {"error": str(failed) or type(failed).__name__, "error_type": type(failed).__name__}
    if doc is not None:
        real.write(json.dumps(_jsonable(doc), indent=2, allow_nan=False) + "\n")
        real.flush()
    if failed is not None:
        raise failed


def calibration_doc(report: Any, out: Path, csv_path: Path) -> dict[str, Any]:
    c = report.calibration
    return {
        "material": c.material,
        "speed_fraction": c.speed_fraction,
        "period_samples": c.period_samples,
        "threshold": c.threshold,
        "window": c.window,
        "horizon": c.horizon,
        "sample_rate_hz": c.sample_rate_hz,
        "threshold_rule": c.threshold_rule,
        "threshold_fit": dict(c.threshold_fit),
        "selection": report.selection,
        "rows": [
            {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in r.as_dict().items()}
            for r in report.rows
        ],
        "files": {"calibration": str(out), "csv": str(csv_path)},
    }


def replay_doc(summary: Any) -> dict[str, Any]:
    """The ``--json`` document of a replay (a :class:`grains.replay.ReplaySummary`)."""
    return {
        "samples": summary.n_samples,
        "scored": summary.n_scored,
        "max_z": summary.max_z if summary.n_scored else None,
        "threshold": summary.threshold,
        "stop_index": summary.stop_index,
        "stop_t_s": summary.stop_t_s,
        "stop_reason": summary.stop_reason,
    }


# -- replay -----------------------------------------------------------------------------------


def reads_whole(args: argparse.Namespace) -> bool:
    """Whether ``replay``'s LOG needs :mod:`grains.io` (a bag, ``-``, or ``--columns``), which
    reads it whole; CSVs and ProbeLogs are streamed by :func:`grains.replay.iter_force_log`."""
    from grains.io import is_bag

    if str(args.log) == "-" or bool(args.columns) or args.topic is not None or is_bag(args.log):
        return True
    p = Path(args.log)
    if p.suffix == ".npz" or not p.is_file():
        return False  # a ProbeLog (or a missing file: the streamed reader says so)
    # A CSV: streamed when it has the plain columns; another layout (an ur_rtde recording) is
    # recognised by grains.io. Only the first lines are read here.
    try:
        with p.open(encoding="utf-8", errors="replace", newline="") as fh:
            for _, line in zip(range(1000), fh, strict=False):
                if line.lstrip().startswith("#") or not line.strip():
                    continue
                header = [h.strip() for h in line[:4096].split(",")]
                return not all(c in header for c in ("t_s", "fx_n", "fy_n"))
    except OSError:
        return False
    return False


def read_log(args: argparse.Namespace) -> tuple[np.ndarray, np.ndarray, str | None]:
    """``(t_s, force (N, 2), material)`` of ``replay``'s LOG: a bag (``--topic``), a CSV
    (``--columns``), a ProbeLog, or ``-``."""
    from grains.io import read_force

    rec = read_force(args.log, topic=args.topic, columns=args.columns, stamps=args.stamps)
    return rec.t_s, rec.force_xy, rec.material


# -- record -----------------------------------------------------------------------------------


def cmd_record(args: argparse.Namespace) -> int:
    from grains.io import is_bag, read_force
    from grains.replay import write_force_csv

    out = Path(args.out)
    if not (math.isfinite(args.seconds) and args.seconds > 0):
        raise grains.InvalidInputError(f"--seconds must be > 0, got {args.seconds}")
    kind = args.source.partition(":")[0].lower()
    if args.source == "-" or Path(args.source).exists() or is_bag(args.source) or kind not in _SENSORS:
        if kind not in _SENSORS and not (args.source == "-" or Path(args.source).exists()):
            raise grains.InvalidInputError(
                f"--source {args.source!r} is neither a sensor ({', '.join(_SENSORS)}) nor an existing log file"
            )
        rec = read_force(args.source, topic=args.topic, columns=args.columns)
        t, w = rec.t_s, rec.wrench
        material = args.material or rec.material
        what = f"converted {rec.source}"
    else:
        t, w = _record_sensor(args)
        material = args.material
        what = f"recorded {args.source}"
    out.parent.mkdir(parents=True, exist_ok=True)
    write_force_csv(out, t, w[:, :2], material=material)
    _append_columns(out, w)
    print(f"{what}: {len(t)} samples over {t[-1] - t[0] if len(t) else 0:.2f} s; wrote {out}")
    set_result(args, {"samples": len(t), "duration_s": float(t[-1] - t[0]) if len(t) else 0.0, "out": str(out)})
    return 0


_SENSORS = ("ft300", "urcap", "ati", "onrobot", "ur")


def _append_columns(path: Path, w: np.ndarray) -> None:
    """Adds fz_n, tx_nm, ty_nm, tz_nm to the CSV write_force_csv wrote (replay ignores them)."""
    if w.shape[1] < 6 or np.isnan(w[:, 2:]).all():
        return
    lines = path.read_text(encoding="utf-8").splitlines()
    out, k = [], 0
    for line in lines:
        if line.startswith("#"):
            out.append(line)
        elif k == 0:
            out.append(line + ",fz_n,tx_nm,ty_nm,tz_nm")
            k = 1
        else:
            row = w[k - 1, 2:6]
            out.append(line + "," + ",".join(repr(float(v)) for v in row))
            k += 1
    path.write_text("\n".join(out) + "\n", encoding="utf-8")


def _record_sensor(args: argparse.Namespace) -> tuple[np.ndarray, np.ndarray]:
    from grains.rig import Resampler
    from grains.rig._config import open_source

    src = open_source(args.source)
    rows: list[tuple[float, ...]] = []
    times: list[float] = []
    res = None if args.raw else Resampler(src.sample_rate_hz, args.rate)
    progress = not args.quiet and sys.stderr.isatty()
    bar = None
    src.start()
    try:
        if args.zero and src.zero() is False:
            raise grains.InvalidInputError(f"{args.source}: the sensor refused to zero")
        src.flush()
        t_end = time.monotonic() + args.seconds
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=round(args.seconds), desc="grains record", unit="s", file=sys.stderr)
        t0 = last = time.monotonic()
        while time.monotonic() < t_end:
            w = src.read(max(src.silence_s, 0.1))
            if w is None:
                from grains.rig import SensorTimeoutError

                raise SensorTimeoutError(f"{args.source}: no sample for {1e3 * max(src.silence_s, 0.1):.0f} ms")
            vals = (w.fx, w.fy, w.fz, w.tx, w.ty, w.tz)
            if res is None:
                times.append(w.t_s)
                rows.append(vals)
            else:
                for tk, v in res.push(w.t_s, vals):
                    times.append(tk)
                    rows.append(v)
            if bar is not None and time.monotonic() - last >= 1.0:
                bar.update(1)
                last += 1.0
        del t0
    finally:
        if bar is not None:
            bar.close()
        src.stop()
    if not rows:
        raise grains.InvalidInputError(f"{args.source}: no samples recorded")
    t = np.asarray(times)
    return (t - t[0]) if res is None else np.arange(len(t)) / args.rate, np.asarray(rows)


# -- run on a real rig ------------------------------------------------------------------------


def run_on_rig(args: argparse.Namespace) -> int | None:
    """``grains run --rig ...``: None for the test bed (``cli.py`` runs its own path, with
    ``args.material`` set from ``sim:MATERIAL``), else the exit code of the real-arm run."""
    from grains.rig import RigFault, open_rig, parse_rig, probe
    from grains.rig._config import _missed_periods, _silence_s

    spec = None if args.rig is None else parse_rig(args.rig, args.ft)
    if (spec is None or spec.is_sim) and (args.silence_ms is not None or args.max_missed_periods is not None):
        raise grains.InvalidInputError(
            "--silence-ms and --max-missed-periods are for a real arm (--rig ur:HOST, fake or a rig file): "
            "the test bed's virtual sensor never falls silent"
        )
    if spec is None:
        if args.ft is not None:
            raise grains.InvalidInputError(
                "--ft needs --rig ur:HOST (or fake, or a rig file): the test bed has its own sensor"
            )
        return None
    if args.silence_ms is not None:
        # A UR arm without --ft reads its own wrist sensor.
        sensor = spec.sensor or ({"kind": "ur"} if spec.arm.get("kind") == "ur" else {})
        spec.sensor = {**sensor, "silence_ms": args.silence_ms}
        if "kind" not in spec.sensor:
            raise grains.InvalidInputError("--silence-ms needs a sensor: --ft SENSOR or [sensor] in the rig file")
        _silence_s(args.silence_ms)
    if args.max_missed_periods is not None:
        spec.probe["max_missed_periods"] = _missed_periods(args.max_missed_periods)
    if spec.is_sim:
        m = spec.arm.get("material", "sand")
        if args.material not in ("sand", m):  # "sand": --material's default
            raise grains.InvalidInputError(f"--material {args.material} and --rig sim:{m} disagree")
        args.material = m
        return None
    p = spec.probe
    if not args.calibration:
        raise grains.InvalidInputError(
            "a real arm needs --calibration FILE, made on this rig and material (grains calibrate --log MV=rec.csv ...)"
        )
    if spec.arm.get("kind") == "fake" and spec.sensor is None:
        raise grains.InvalidInputError("a dry-run (fake) arm needs a sensor: --ft SENSOR or [sensor] in the rig file")
    cal = grains.Calibration.load(args.calibration)
    start = args.start or (tuple(p["start_xy_m"]) if "start_xy_m" in p else None)
    end = args.end or (tuple(p["end_xy_m"]) if "end_xy_m" in p else None)
    if start is None or end is None:
        raise grains.InvalidInputError(
            "a real arm needs --start X,Y and --end X,Y (m, base frame) or [probe] in the rig file"
        )
    surface = args.surface_z if args.surface_z is not None else p.get("surface_z_m")
    if surface is None and spec.arm["kind"] != "fake":
        raise grains.InvalidInputError(
            "a real arm needs --surface-z M (the granular surface's height) or [probe] surface_z_m"
        )
    depth = args.depth_cm / 100 if args.depth_cm is not None else float(p.get("depth_m", 0.04))
    zero_s = args.zero_s if args.zero_s is not None else float(p.get("zero_s", 2.0))
    rig = open_rig(spec)
    if surface is not None:
        rig.surface_z_m = float(surface)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log_path = out / "rig_run.npz"
    try:
        log = probe(
            rig,
            cal,
            start,
            end,
            depth,
            zero_s=zero_s,
            max_missed_periods=_missed_periods(p.get("max_missed_periods", 3)),
            progress=False if args.quiet else None,
        )
    except RigFault as e:
        if e.log is not None:
            e.log.save(log_path)
            print(f"fail-safe stop ({e.reason}); wrote the log up to the stop to {log_path}", file=sys.stderr)
        raise
    finally:
        rig.close()
    log.save(log_path)
    loop = log.meta["loop"]
    if log.stop_index is not None:
        print(f"GRAINS stopped the probe {log.t_s[log.stop_index]:.2f} s into the run (sample {log.stop_index})")
    else:
        print("GRAINS raised no alarm")
    jit = loop.get("jitter") or {}
    if jit:
        print(f"loop jitter p50 {jit['p50_ms']:.2f} ms, p99 {jit['p99_ms']:.2f} ms, max {jit['max_ms']:.2f} ms")
    print(f"wrote {log_path}")
    set_result(
        args,
        {
            "rig": rig.name,
            "samples": len(log),
            "stop_index": log.stop_index,
            "stop_t_s": float(log.t_s[log.stop_index]) if log.stop_index is not None else None,
            "loop": loop,
            "log": str(log_path),
        },
    )
    return 0
