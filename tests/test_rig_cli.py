"""The command line on a rig with fake devices: run --rig fake --ft ft300:PTY, record."""

from __future__ import annotations

import json

import numpy as np
import pytest

from grains import cli
from grains.calibration import Calibration
from grains.io import read_force
from grains.rig.fakes import FakeFT300

needs_serial = pytest.mark.skipif(
    __import__("importlib.util").util.find_spec("serial") is None, reason="needs the 'serial' extra (pyserial)"
)


def _spike(k):
    """1 N at rest and along the spiral, then 310 N from frame 150 on (over the 300 N limit)."""
    return (1.0 if k < 150 else 310.0, 0.5, 0.0, 0.0, 0.0, 0.0)


@needs_serial
def test_run_on_a_dry_run_arm_with_a_fake_ft300(tmp_path, capsys):
    cal = Calibration.for_material("sand")
    path = tmp_path / "cal.toml"
    cal.save(path)
    with FakeFT300(_spike) as dev:
        argv = ["run", "--rig", "fake", "--ft", f"ft300:{dev.device}", "--calibration", str(path)]
        argv += ["--start", "0.4,-0.1", "--end", "0.5,-0.1", "--zero-s", "0.5", "--out", str(tmp_path), "--json"]
        code = cli.main(argv)
    out = capsys.readouterr()
    assert code == 0, out.err
    doc = json.loads(out.out)
    # the zeroing takes 0.5 s (~50 frames), then the spike at frame 150 stops the probe
    assert doc["stop_index"] is not None and 40 < doc["stop_index"] < 110
    assert doc["loop"]["resampled"] and doc["loop"]["source"]["crc_errors"] == 0
    assert (tmp_path / "rig_run.npz").exists()
    code = cli.main(["replay", str(tmp_path / "rig_run.npz"), "--calibration", str(path), "--json"])
    assert code == 0


@needs_serial
def test_record_a_fake_ft300_then_replay_it(tmp_path, capsys):
    out_csv = tmp_path / "rec.csv"
    with FakeFT300(lambda k: (1.0 + 0.01 * (k % 10), -0.5, 2.0, 0.0, 0.0, 0.0)) as dev:
        code = cli.main(["record", "--source", f"ft300:{dev.device}", "--seconds", "1", "--out", str(out_csv)])
    assert code == 0, capsys.readouterr().err
    rec = read_force(out_csv)
    assert len(rec) >= 58  # 62.5 Hz for 1 s, the filter's start aside
    np.testing.assert_allclose(np.diff(rec.t_s), 0.016)
    assert abs(np.median(rec.force_xy[:, 1]) + 0.5) < 0.01
    cal_path = tmp_path / "cal.toml"
    Calibration.for_material("sand").save(cal_path)
    assert cli.main(["replay", str(out_csv), "--calibration", str(cal_path)]) == 0


@needs_serial
@pytest.mark.injects_fault
def test_run_fault_exit_2_and_partial_log(tmp_path, capsys):
    cal = Calibration.for_material("sand")
    path = tmp_path / "cal.toml"
    cal.save(path)
    with FakeFT300(lambda k: (1.0, 0.5, 0, 0, 0, 0), silence_after=80) as dev:
        argv = ["run", "--rig", "fake", "--ft", f"ft300:{dev.device}", "--calibration", str(path)]
        argv += ["--start", "0.4,-0.1", "--end", "0.5,-0.1", "--zero-s", "0.2", "--out", str(tmp_path)]
        code = cli.main(argv)
    err = capsys.readouterr().err
    assert code == 2 and "silent" in err and "Traceback" not in err
    assert (tmp_path / "rig_run.npz").exists()


@needs_serial
def test_rig_file_dry_run_plot_and_ctrl_c(tmp_path, capsys, monkeypatch):
    pytest.importorskip("matplotlib")
    cal = Calibration.for_material("sand")
    cal_path = tmp_path / "cal.toml"
    cal.save(cal_path)
    with FakeFT300(_spike) as dev:
        rig = tmp_path / "rig.toml"
        rig.write_text(
            f'[arm]\nkind = "fake"\n[sensor]\nkind = "ft300"\nport = "{dev.device}"\nsilence_ms = 80\n'
            "[probe]\nsurface_z_m = 0.1\ndepth_m = 0.03\nstart_xy_m = [0.4, -0.1]\nend_xy_m = [0.5, -0.1]\n"
            "zero_s = 0.3\n"
        )
        code = cli.main(["run", "--rig", str(rig), "--calibration", str(cal_path), "--out", str(tmp_path), "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert json.loads(out.out)["rig"] == "fake+ft300"
    png = tmp_path / "run.png"
    assert cli.main(["plot", str(tmp_path / "rig_run.npz"), "--out", str(png), "--calibration", str(cal_path)]) == 0
    assert png.stat().st_size > 1000
    # Ctrl-C in the loop: the arm is stopped, then the command exits 130.
    from grains.rig.fakes import FakeArm

    stops = []
    real_stop = FakeArm.stop

    def servo(self, xyz, dt_s):
        if self.servos >= 5:
            raise KeyboardInterrupt
        self.servos += 1
        return True

    def stop(self):
        stops.append(1)
        return real_stop(self)

    monkeypatch.setattr(FakeArm, "servo", servo)
    monkeypatch.setattr(FakeArm, "stop", stop)
    with FakeFT300(_spike) as dev:
        argv = ["run", "--rig", "fake", "--ft", f"ft300:{dev.device}", "--calibration", str(cal_path)]
        argv += ["--start", "0.4,-0.1", "--end", "0.5,-0.1", "--zero-s", "0.2", "--out", str(tmp_path)]
        assert cli.main(argv) == 130
    assert stops


def test_bad_rig_files_are_exit_2(tmp_path, capsys):
    for text, msg in (
        ("[arm]\nkind = 'robot'\n", "kind must be one of"),
        ("[arm]\nkind = 'ur'\nhots = 'x'\n", "unknown key"),
        ("not toml [", "not a TOML rig file"),
        ("[arm]\nkind = 'fake'\n", "needs a sensor"),
        # A bound that is not a finite positive time would never call a dead sensor silent.
        ("[arm]\nkind = 'fake'\n[sensor]\nkind = 'ft300'\nport = 'x'\nsilence_ms = nan\n", "silence_ms"),
        ("[arm]\nkind = 'fake'\n[sensor]\nkind = 'ft300'\nport = 'x'\nsilence_ms = -5\n", "silence_ms"),
        ("[arm]\nkind = 'fake'\n[sensor]\nkind = 'ft300'\nport = 'x'\nsilence_ms = 'soon'\n", "silence_ms"),
        ("[arm]\nkind = 'fake'\n[probe]\nmax_missed_periods = 2.5\n", "max_missed_periods"),
        ("[arm]\nkind = 'fake'\n[probe]\nmax_missed_periods = -1\n", "max_missed_periods"),
    ):
        rig = tmp_path / "rig.toml"
        rig.write_text(text)
        argv = ["run", "--rig", str(rig), "--calibration", "x.toml", "--start", "0,0", "--end", "1,0"]
        code = cli.main(argv)
        err = capsys.readouterr().err
        assert code == 2 and msg in err and "Traceback" not in err, (text, err)
    code = cli.main(["run", "--ft", "ft300:/dev/null"])
    assert code == 2 and "--rig" in capsys.readouterr().err
    for flags, msg in (
        (["--rig", "sim:sand", "--silence-ms", "80"], "for a real arm"),
        (["--max-missed-periods", "5"], "for a real arm"),
        (["--rig", "fake", "--ft", "ft300:/dev/null", "--silence-ms", "inf"], "silence_ms"),
        (["--rig", "fake", "--ft", "ft300:/dev/null", "--silence-ms", "0"], "silence_ms"),
        (["--rig", "fake", "--ft", "ft300:/dev/null", "--max-missed-periods", "-2"], "max_missed_periods"),
        (["--rig", "fake", "--silence-ms", "80"], "needs a sensor"),
    ):
        code = cli.main(["run", *flags, "--calibration", "x.toml", "--start", "0,0", "--end", "1,0"])
        err = capsys.readouterr().err
        assert code == 2 and msg in err and "Traceback" not in err, (flags, err)


@needs_serial
@pytest.mark.injects_fault
def test_run_silence_ms_flag_sets_the_sensors_bound(tmp_path, capsys):
    cal_path = tmp_path / "cal.toml"
    Calibration.for_material("sand").save(cal_path)
    # The sensor falls silent after 80 frames: with a 150 ms bound the stop names that bound.
    with FakeFT300(lambda k: (1.0, 0.5, 0, 0, 0, 0), silence_after=80) as dev:
        argv = ["run", "--rig", "fake", "--ft", f"ft300:{dev.device}", "--calibration", str(cal_path)]
        argv += ["--start", "0.4,-0.1", "--end", "0.5,-0.1", "--zero-s", "0.2", "--out", str(tmp_path)]
        code = cli.main([*argv, "--silence-ms", "150", "--max-missed-periods", "6"])
    err = capsys.readouterr().err
    assert code == 2 and "silent" in err and "bound 150 ms" in err, err


def test_calibrate_json(tmp_path, capsys):
    import grains

    paths = []
    for mv in (0.5, 0.7):
        period = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=mv).period_samples
        k = np.arange(int(6 * period))
        mag = 1.5 + 0.4 * np.sin(2 * np.pi * k / period) + 0.03 * np.random.default_rng(0).standard_normal(k.size)
        p = tmp_path / f"mv{mv}.csv"
        from grains.replay import write_force_csv

        write_force_csv(p, k / 62.5, np.column_stack([mag * np.cos(2 * np.pi * k / period), mag * 0]))
        paths += ["--log", f"{mv}={p}"]
    out = tmp_path / "cal.toml"
    code = cli.main(
        [
            "calibrate",
            *paths,
            "--material",
            "gravel",
            "--threshold-rule",
            "paper_max",
            "--out",
            str(out),
            "--json",
            "--quiet",
        ]
    )
    res = capsys.readouterr()
    assert code == 0, res.err
    doc = json.loads(res.out)
    assert doc["material"] == "gravel" and doc["speed_fraction"] in (0.5, 0.7) and len(doc["rows"]) == 2
    assert "wrote" in res.err  # the human text went to stderr


def test_material_choices_metavars_and_log_level(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["run", "--material", "gravel"])
    assert e.value.code == 2 and "invalid choice" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["replay", "--help"])
    text = capsys.readouterr().out
    assert "--threshold Z" in text and "--window SAMPLES" in text and "--topic TOPIC" in text
    assert cli.main(["-v", "--log-level", "debug", "info"]) == 0
