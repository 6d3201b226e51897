"""Recorded logs (CSV), replay, and the ``grains`` command line (no test bed needed)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import grains
from grains import Calibration, InvalidInputError
from grains.calibration import score_stream
from grains.cli import EXIT_OK, EXIT_USER_ERROR, main
from grains.replay import read_force_log, replay, write_force_csv


def _stream(n: int, period: float, seed: int, ramp_at: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    ph = 2 * np.pi * k / period
    mag = 1.5 + 0.4 * np.sin(ph) + 0.15 * np.cos(2 * ph) + 0.03 * rng.standard_normal(n)
    if ramp_at is not None:
        mag[ramp_at:] += 0.01 * (k[ramp_at:] - ramp_at)
    return k / 62.5, np.column_stack([mag * np.cos(ph), mag * np.sin(ph)])


T = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.7).period_samples


def test_csv_round_trip(tmp_path):
    t, f = _stream(300, T, 0)
    p = write_force_csv(tmp_path / "log.csv", t, f, material="sand")
    t2, f2, material = read_force_log(p)
    assert material == "sand"
    np.testing.assert_array_equal(t, t2)
    np.testing.assert_array_equal(f, f2)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty CSV"),
        ("a,b,c\n1,2,3\n", "missing column"),
        ("t_s,fx_n,fy_n\n", "no samples"),
        ("t_s,fx_n,fy_n\n0,1,2\n0.016,x,2\n", "line 3"),
        ("t_s,fx_n\n0,1\n", "fy_n"),
    ],
)
def test_bad_csv(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(InvalidInputError, match=match):
        read_force_log(p)


def test_missing_file(tmp_path):
    with pytest.raises(InvalidInputError, match="no such file"):
        read_force_log(tmp_path / "nope.csv")


def test_replay_equals_the_live_push_loop():
    t, f = _stream(1200, T, 1, ramp_at=900)

    def det():
        return grains.ProximityDetector(threshold=4.0, period_samples=T, window=250, horizon=125)

    live = det()
    decisions = [live.push(float(t[k]), float(f[k, 0]), float(f[k, 1])) for k in range(len(t))]
    r = replay(t, f, det())
    np.testing.assert_array_equal(r.z, np.array([d.z for d in decisions]))
    assert r.state == [d.state for d in decisions]
    assert r.stop_index is not None and r.stop_index > 900 and r.stop_reason == "z_score"
    assert "alarm (z_score)" in r.summary()


def test_cli_replay_csv_with_explicit_settings(tmp_path, capsys):
    t, f = _stream(1200, T, 2, ramp_at=900)
    p = write_force_csv(tmp_path / "log.csv", t, f)
    out = tmp_path / "decisions.csv"
    code = main(
        ["replay", str(p), "--threshold", "4", "--period-samples", str(T), "--window", "250", "--out", str(out)]
    )
    assert code == EXIT_OK
    text = capsys.readouterr().out
    assert "alarm (z_score)" in text
    lines = out.read_text().splitlines()
    assert lines[0] == "t_s,force_magnitude_n,mean_n,std_n,z,state" and len(lines) == 1201


def test_cli_user_errors_exit_2_without_traceback(tmp_path, capsys):
    p = write_force_csv(tmp_path / "log.csv", *_stream(100, T, 3))
    assert main(["replay", str(tmp_path / "missing.csv")]) == EXIT_USER_ERROR
    assert main(["replay", str(p), "--threshold", "4"]) == EXIT_USER_ERROR  # no --period-samples
    assert main(["replay", str(p)]) == EXIT_USER_ERROR  # no material, no calibration
    bad = tmp_path / "bad.toml"
    bad.write_text("schema = 1")
    assert main(["replay", str(p), "--calibration", str(bad)]) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("grains: error:") == 4
    with pytest.raises(SystemExit) as info:
        main(["replay"])  # argparse: usage error
    assert info.value.code == 2


def test_cli_calibrate_from_recorded_logs(tmp_path, capsys):
    args = ["calibrate", "--material", "generated", "--pattern-loops", "2"]
    streams = {}
    for i, mv in enumerate((0.6, 0.7)):
        period = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=mv).period_samples
        t, f = _stream(int(6 * period), period, 10 + i)
        streams[mv] = (f, period)
        args += ["--log", f"{mv}={write_force_csv(tmp_path / f'mv{mv}.csv', t, f)}"]
    out = tmp_path / "cal.toml"
    # without further empty runs the default (rate) rule cannot choose z̄: a user error
    assert main([*args, "--out", str(out), "--quiet"]) == EXIT_USER_ERROR
    assert "null_streams" in capsys.readouterr().err
    # five more empty runs at MV* (another packing each), for 60 false alarms an hour
    period = streams[0.7][1]
    for k in range(5):
        t, f = _stream(int(12 * period), period, 100 + k)
        args += ["--null-log", str(write_force_csv(tmp_path / f"null{k}.csv", t, f))]
    assert main([*args, "--false-alarms-per-hour", "60", "--out", str(out), "--quiet"]) == EXIT_OK
    text = capsys.readouterr().out
    assert "D = {MV*" in text and "*" in text and "60 false alarm(s) per hour" in text
    cal = Calibration.load(out, material="generated")
    assert cal.threshold_rule == "gumbel_block_maxima" and cal.threshold_fit["n_packings"] == 5
    # The table written beside the file: one row per MV, each RMSE the one score_stream gives
    # for that log on its own, and MV* the argmin of the RMSE: 0.7 (RMSE 1.044 against 1.064
    # at MV 0.6, for these two seeded logs).
    with out.with_suffix(".csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["speed_fraction"]) for r in rows] == [0.6, 0.7]
    for r in rows:
        f, period = streams[float(r["speed_fraction"])]
        alone = score_stream(f, period_samples=period, pattern_loops=2)
        assert float(r["rmse"]) == pytest.approx(alone.rmse, rel=1e-9)
    best = min(rows, key=lambda r: float(r["rmse"]))
    assert [r["best"] for r in rows] == [str(r is best) for r in rows]
    assert cal.speed_fraction == float(best["speed_fraction"]) == 0.7
    # the written file drives replay
    t, f = _stream(1000, cal.period_samples, 5)
    log = write_force_csv(tmp_path / "new.csv", t, f)
    assert main(["replay", str(log), "--calibration", str(out)]) == EXIT_OK
    assert main(["calibrate", "--log", "zero.csv"]) == EXIT_USER_ERROR
    # Without --quiet, and stderr not a terminal (a log file, as under nohup), calibrate still
    # says where it is: one line per MV with its RMSE, the threshold's rule and z̄.
    capsys.readouterr()
    assert main([*args, "--false-alarms-per-hour", "60", "--out", str(out)]) == EXIT_OK
    err = capsys.readouterr().err
    assert "[1/2] MV 0.6" in err and "[2/2] MV 0.7" in err and err.count("RMSE") == 2
    assert f"z̄ = {cal.threshold:.2f} by gumbel_block_maxima" in err and "\r" not in err


def test_cli_info(capsys):
    assert main(["info"]) == EXIT_OK
    assert grains.__version__ in capsys.readouterr().out
