"""The command line on a rig with fake devices: run --rig fake --ft ft300:PTY, record."""

from __future__ import annotations

import json

import numpy as np
import pytest

from grains import cli
from grains.calibration import Calibration
from grains.io import read_force
from grains.rig.fakes import FakeFT300

pytest.importorskip("serial", reason="needs the 'serial' extra (pyserial)")


def _spike(k):
    """1 N at rest and along the spiral, then 310 N from frame 150 on (over the 300 N limit)."""
    return (1.0 if k < 150 else 310.0, 0.5, 0.0, 0.0, 0.0, 0.0)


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


def test_record_a_fake_ft300_then_replay_it(tmp_path, capsys):
    out_csv = tmp_path / "rec.csv"
    with FakeFT300(lambda k: (1.0 + 0.01 * (k % 10), -0.5, 2.0, 0.0, 0.0, 0.0)) as dev:
        code = cli.main(["record", "--source", f"ft300:{dev.device}", "--seconds", "1", "--out", str(out_csv)])
    assert code == 0, capsys.readouterr().err
    rec = read_force(out_csv)
    assert len(rec) >= 58  # 62.5 Hz for 1 s, the filter's start aside
    np.testing.assert_allclose(np.diff(rec.t_s), 0.016)
    assert abs(np.median(rec.force_xy[:, 1]) + 0.5) < 0.01
    assert cli.main(["replay", str(out_csv), "--threshold", "3.9", "--periodicity", "439"]) == 0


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
