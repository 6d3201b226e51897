"""Fault injection (issue 12, the Python side): hostile and damaged files, implausible
calibrations, malformed and oversized ``.npz`` logs, integers beyond i64, a duration that used to
panic, recordings at the wrong sample rate, and the command line's exit codes.

Each case is what an attacker or an unlucky user can hand GRAINS; each must end in a
:class:`grains.GrainsError` (exit 2 on the command line), never a traceback, a panic, or a
detector armed with nonsense.
"""

from __future__ import annotations

import io
import json
import math
import sys
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

import grains
from grains import Calibration, CalibrationError, GrainsError, InvalidInputError, ProbeLog
from grains.calibration import _checksum, _to_toml
from grains.cli import EXIT_BUG, EXIT_INTERRUPTED, EXIT_OK, EXIT_USER_ERROR, main
from grains.probelog import MAX_SAMPLES
from grains.replay import iter_force_log, read_force_log, write_force_csv

SAND = Calibration.for_material("sand")
FS = SAND.sample_rate_hz
T = SAND.period_samples


def _stream(n: int, *, fs: float = FS, step_at: int | None = None, step_n: float = 50.0, seed: int = 0):
    """A rotating force whose magnitude repeats every T samples at 62.5 Hz (T seconds / fs
    scaled to the rate ``fs``), with an optional +50 N step."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    ph = 2 * np.pi * t * FS / T
    mag = 1.5 + 0.4 * np.sin(ph) + 0.15 * np.cos(2 * ph) + 0.02 * rng.standard_normal(n)
    if step_at is not None:
        mag[step_at:] += step_n
    return t, np.column_stack([mag * np.cos(ph), mag * np.sin(ph)])


def _one_line_error(err: str) -> None:
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("grains: error:"), err


# -- 1. a log can name a material, never pick a file -------------------------------------------


def _forged_calibration(path: Path, **changes) -> Path:
    """A calibration edited as an attacker would: values changed, the checksum recomputed."""
    content = SAND._content()
    for table_key, v in changes.items():
        table, key = table_key.split("__")
        content[table][key] = v
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(_to_toml(content, _checksum(content)), encoding="utf-8")
    return path


def test_hostile_material_in_a_csv_log_is_refused_and_nothing_is_replayed(tmp_path, capsys):
    # The attack: a CSV names ../../../elsewhere/x as its material, beside x.toml with
    # z̄ = 1e300 and a recomputed checksum; a +50 N step then replayed as "no alarm", exit 0.
    elsewhere = tmp_path / "elsewhere"
    _forged_calibration(elsewhere / "x.toml", calibration__threshold=1e300, context__material="x")
    logs = tmp_path / "a" / "b" / "c"
    logs.mkdir(parents=True)
    t, f = _stream(1500, step_at=1000)
    for material in ("../../../elsewhere/x", str(elsewhere / "x")):
        log = write_force_csv(logs / "log.csv", t, f, material=material)
        out = tmp_path / "decisions.csv"
        code = main(["replay", str(log), "--out", str(out)])
        captured = capsys.readouterr()
        assert code == EXIT_USER_ERROR
        _one_line_error(captured.err)
        assert "not a material name" in captured.err
        assert captured.out == "" and not out.exists()  # no replay at all
    # and the forged file itself is refused wherever it is loaded from
    with pytest.raises(CalibrationError, match="threshold"):
        Calibration.load(elsewhere / "x.toml")


@pytest.mark.parametrize(
    "name",
    [
        "../../../elsewhere/x",
        "/etc/passwd",
        "sand/../sand",
        "sand.toml",
        "",
        "1sand",
        "sa nd",
        "sand\x00",
        "sand\n",
        "s" * 65,
        "..",
        "C:\\x",
    ],
)
def test_a_material_name_is_an_identifier_never_a_path(name):
    with pytest.raises(CalibrationError, match="not a material name"):
        Calibration.for_material(name)
    with pytest.raises(CalibrationError, match="not a material name"):
        Calibration.for_material(name, folder=Path.cwd())


@pytest.mark.parametrize("name", [None, 5, b"sand", ["sand"]])
def test_a_material_name_must_be_a_string(name):
    with pytest.raises(CalibrationError, match="must be a string"):
        Calibration.for_material(name)


def test_for_material_reads_the_shipped_folder_or_a_folder_named_explicitly(tmp_path):
    mine = tmp_path / "cals"
    mine.mkdir()
    SAND.save(mine / "sand.toml")
    assert Calibration.for_material("sand", folder=mine) == SAND
    with pytest.raises(CalibrationError, match="no calibration for material 'soybean' in"):
        Calibration.for_material("soybean", folder=mine)
    with pytest.raises(CalibrationError, match="no shipped calibration for material 'gravel'"):
        Calibration.for_material("gravel")
    # the file must be for that material
    SAND.save(mine / "soybean.toml")
    with pytest.raises(CalibrationError, match="material"):
        Calibration.for_material("soybean", folder=mine)


def test_hostile_material_in_an_npz_log_is_refused(tmp_path, capsys):
    log = _probelog(200)
    log.meta["material"] = {"name": "../../../elsewhere/x"}
    log.save(tmp_path / "log.npz")
    assert main(["replay", str(tmp_path / "log.npz")]) == EXIT_USER_ERROR
    _one_line_error(capsys.readouterr().err)
    assert main(["plot", str(tmp_path / "log.npz")]) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    _one_line_error(err)
    assert "not a material name" in err or "matplotlib" in err


# -- 1. implausible calibration values ---------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"calibration__threshold": 1e300}, "threshold"),
        ({"calibration__threshold": 0.0}, "threshold"),
        ({"calibration__threshold": -1.0}, "threshold"),
        ({"calibration__threshold": 0.5}, "threshold"),
        ({"calibration__threshold": 50.5}, "threshold"),
        ({"calibration__period_samples": 1e-300}, "window|period"),
        ({"calibration__period_samples": T * 0.99}, "trajectory's T"),  # 1.01 T: the window is short
        ({"calibration__speed_fraction": 0.0}, "speed_fraction"),
        ({"calibration__speed_fraction": 1.5}, "speed_fraction"),
        ({"detector__window": 3}, "window 3"),
        ({"detector__window": int(T * 1.5)}, "2 period"),  # the kernel needs the pattern twice
        ({"detector__window": 100_001}, "window"),
        ({"detector__window": 10**20}, "window"),
        ({"detector__horizon": 0}, "horizon"),
        ({"detector__horizon": SAND.window + 1}, "horizon"),
        ({"detector__pattern_loops": -2.0}, "pattern_loops"),
        ({"kernel__variance": -1.0}, "kernel variance"),
        ({"kernel__length_scale": 0.0}, "kernel length_scale"),
        ({"kernel__noise_level": 1e-320 * 0}, "kernel noise_level"),
        ({"trajectory__sample_rate_hz": 0.0}, "sample_rate_hz"),
        ({"trajectory__sample_rate_hz": -62.5}, "sample_rate_hz"),
        ({"trajectory__circle_radius_m": -0.02}, "circle_radius_m"),
        ({"trajectory__max_speed_m_s": 1e-300}, "trajectory's T|window"),
        ({"context__material": "../x"}, "material"),
    ],
)
def test_each_implausible_value_is_a_calibration_error(tmp_path, changes, match):
    p = _forged_calibration(tmp_path / "forged.toml", **changes)
    with pytest.raises(CalibrationError, match=match) as info:
        Calibration.load(p)
    assert "implausible" in str(info.value) or "material" in str(info.value)


def test_the_shipped_calibrations_are_plausible():
    for name in Calibration.shipped_materials():
        c = Calibration.for_material(name)
        assert 1 <= c.threshold <= 50 and c.window >= c.period_samples - 0.5


def test_an_implausible_calibration_is_not_written(tmp_path):
    import dataclasses

    with pytest.raises(CalibrationError, match="threshold"):
        dataclasses.replace(SAND, threshold=1e300).save(tmp_path / "x.toml")
    assert not (tmp_path / "x.toml").exists()


def test_a_toml_datetime_is_a_calibration_error(tmp_path):
    text = SAND.to_toml()
    line = next(ln for ln in text.splitlines() if ln.startswith("created_utc"))
    p = tmp_path / "dt.toml"
    p.write_text(text.replace(line, "created_utc = 2026-01-01T00:00:00Z"))
    with pytest.raises(CalibrationError, match="not a number, string"):
        Calibration.load(p)


def test_a_kernel_that_is_not_a_table_is_a_calibration_error(tmp_path):
    content = SAND._content()
    content["kernel"] = 5
    text = SAND.to_toml()
    head, rest = text.split("\n[calibration]", 1)
    before, after = rest.split("\n[kernel]", 1)
    after = after.split("\n[context]", 1)[1]
    old_sum = next(ln for ln in head.splitlines() if ln.startswith("checksum"))
    head = head.replace(old_sum, f'checksum = "{_checksum(content)}"') + "\nkernel = 5\n"
    p = tmp_path / "k.toml"
    p.write_text(head + "\n[calibration]" + before + "\n[context]" + after)
    with pytest.raises(CalibrationError, match=r"\[kernel\] must be a table"):
        Calibration.load(p)


def test_an_optional_hmac_signature_catches_what_the_checksum_cannot(tmp_path):
    key, other = b"k" * 32, b"o" * 32
    p = SAND.save(tmp_path / "signed.toml", key=key)
    assert 'signature = "hmac-sha256:' in p.read_text()
    assert Calibration.load(p, key=key) == SAND
    assert Calibration.load(p) == SAND  # without a key the signature is not needed
    with pytest.raises(CalibrationError, match="does not verify"):
        Calibration.load(p, key=other)
    # the attacker's edit: z̄ changed, checksum recomputed, the old signature kept
    # (a rate rule's file also names z̄ as its fit's upper bound: the attacker edits both)
    both = {"threshold__z_interval_high": 40.0} if "threshold" in SAND._content() else {}
    forged = _forged_calibration(tmp_path / "forged.toml", calibration__threshold=40.0, **both)
    signature = next(ln for ln in p.read_text().splitlines() if ln.startswith("signature"))
    text = forged.read_text().replace("\n\n[calibration]", f"\n{signature}\n\n[calibration]", 1)
    forged.write_text(text)
    assert Calibration.load(forged).threshold == 40.0  # plausible, and the checksum holds
    with pytest.raises(CalibrationError, match="does not verify"):
        Calibration.load(forged, key=key)
    unsigned = SAND.save(tmp_path / "unsigned.toml")
    with pytest.raises(CalibrationError, match="not signed"):
        Calibration.load(unsigned, key=key)
    mine = tmp_path / "cals"
    mine.mkdir()
    SAND.save(mine / "sand.toml", key=key)
    assert Calibration.for_material("sand", folder=mine, key=key) == SAND
    for bad in ("a string key", b"short", 12345):
        with pytest.raises(InvalidInputError, match="key"):
            Calibration.load(p, key=bad)


@pytest.mark.parametrize("trajectory", ["abc", 5, object(), [1, 2]])
def test_load_with_a_trajectory_of_the_wrong_type(tmp_path, trajectory):
    p = SAND.save(tmp_path / "sand.toml")
    with pytest.raises(InvalidInputError, match="SpiralTrajectory"):
        Calibration.load(p, trajectory=trajectory)


# -- 2. malformed and oversized .npz logs -------------------------------------------------------


def _probelog(n: int) -> ProbeLog:
    t, f = _stream(n)
    return ProbeLog(
        t_s=t,
        xy_m=np.zeros((n, 2)),
        force_xy_n=f,
        force_z_n=np.zeros(n),
        gap_m=np.full(n, np.inf),
        state=np.array(["clear"] * n),
        z=np.full(n, np.nan),
        dynamic_grains=np.zeros(n, dtype=np.int64),
        contact_index=None,
        stop_index=None,
        meta={"material": {"name": "sand"}},
    )


def _arrays(log: ProbeLog, header: dict | None = None) -> dict:
    h = header or {"schema": "grains.testbed.ProbeLog", "version": 2, "contact_index": None, "stop_index": None}
    h.setdefault("meta", log.meta)
    return {
        "header": np.array(json.dumps(h)),
        "t_s": log.t_s,
        "xy_m": log.xy_m,
        "force_xy_n": log.force_xy_n,
        "force_z_n": log.force_z_n,
        "gap_m": log.gap_m,
        "state": log.state,
        "z": log.z,
        "dynamic_grains": log.dynamic_grains,
    }


def _good_npz(tmp_path: Path) -> Path:
    p = tmp_path / "good.npz"
    _probelog(300).save(p)
    return p


def _savez(path: Path, arrays: dict) -> Path:
    np.savez_compressed(path, **arrays)
    return path


def _truncated(tmp_path):
    b = _good_npz(tmp_path).read_bytes()
    (tmp_path / "x.npz").write_bytes(b[: len(b) // 2])


def _bit_flipped(tmp_path):
    b = bytearray(_good_npz(tmp_path).read_bytes())
    for k in range(len(b) // 3, len(b) // 3 + 40, 4):  # inside the first members' deflate data
        b[k] ^= 0x10
    (tmp_path / "x.npz").write_bytes(bytes(b))


def _header_json(tmp_path):
    a = _arrays(_probelog(10))
    a["header"] = np.array("{not json")
    _savez(tmp_path / "x.npz", a)


def _header_list(tmp_path):
    a = _arrays(_probelog(10))
    a["header"] = np.array("[1, 2]")
    _savez(tmp_path / "x.npz", a)


def _header_number(tmp_path):
    a = _arrays(_probelog(10))
    a["header"] = np.arange(3.0)
    _savez(tmp_path / "x.npz", a)


def _missing_key(tmp_path):
    a = _arrays(_probelog(10))
    del a["force_xy_n"]
    _savez(tmp_path / "x.npz", a)


def _missing_header_key(tmp_path):
    a = _arrays(_probelog(10), {"schema": "grains.testbed.ProbeLog", "version": 2, "stop_index": None})
    _savez(tmp_path / "x.npz", a)


def _wrong_dtype(tmp_path):
    a = _arrays(_probelog(10))
    a["t_s"] = np.array(["a"] * 10)
    _savez(tmp_path / "x.npz", a)


def _object_dtype(tmp_path):
    # a pickle inside: np.save with allow_pickle writes it; the reader must refuse it unread
    buf = io.BytesIO()
    np.save(buf, np.array([{"a": 1}] * 10, dtype=object), allow_pickle=True)
    a = _arrays(_probelog(10))
    del a["z"]
    p = _savez(tmp_path / "x.npz", a)
    with zipfile.ZipFile(p, "a") as zf:
        zf.writestr("z.npy", buf.getvalue())


def _wrong_shape(tmp_path):
    a = _arrays(_probelog(10))
    a["xy_m"] = np.zeros((10, 3))
    _savez(tmp_path / "x.npz", a)


def _lengths_differ(tmp_path):
    a = _arrays(_probelog(10))
    a["z"] = np.zeros(9)
    _savez(tmp_path / "x.npz", a)


def _stop_index_out_of_range(tmp_path):
    h = {"schema": "grains.testbed.ProbeLog", "version": 2, "contact_index": None, "stop_index": 10}
    _savez(tmp_path / "x.npz", _arrays(_probelog(10), h))


def _stop_index_wrong_type(tmp_path):
    h = {"schema": "grains.testbed.ProbeLog", "version": 2, "contact_index": "3", "stop_index": None}
    _savez(tmp_path / "x.npz", _arrays(_probelog(10), h))


def _meta_not_object(tmp_path):
    h = {"schema": "grains.testbed.ProbeLog", "version": 2, "contact_index": None, "stop_index": None, "meta": 5}
    _savez(tmp_path / "x.npz", _arrays(_probelog(10), h))


def _empty(tmp_path):
    (tmp_path / "x.npz").write_bytes(b"")


def _not_a_zip(tmp_path):
    (tmp_path / "x.npz").write_bytes(np.random.default_rng(0).bytes(5000))


def _npy_shape_lies(tmp_path):
    # the npy header of t_s claims 10¹² samples: refused from the header, nothing allocated
    a = _arrays(_probelog(10))
    del a["t_s"]
    p = _savez(tmp_path / "x.npz", a)
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(hdr, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    with zipfile.ZipFile(p, "a") as zf:
        zf.writestr("t_s.npy", hdr.getvalue() + b"\0" * 80)


MALFORMED = {
    "truncated": (_truncated, "not an .npz|damaged|truncated"),
    "bit-flipped": (_bit_flipped, "damaged|not an .npz|not a NumPy|header"),
    "empty": (_empty, "not an .npz"),
    "not a zip": (_not_a_zip, "not an .npz"),
    "header not JSON": (_header_json, "not JSON"),
    "header a list": (_header_list, "not a JSON object"),
    "header not text": (_header_number, "not a text scalar"),
    "array missing": (_missing_key, "missing array"),
    "header key missing": (_missing_header_key, "no contact_index"),
    "wrong dtype": (_wrong_dtype, "t_s has dtype"),
    "pickled objects": (_object_dtype, "dtype object"),
    "wrong shape": (_wrong_shape, "xy_m has shape"),
    "lengths differ": (_lengths_differ, "z has shape"),
    "stop index out of range": (_stop_index_out_of_range, "stop_index 10"),
    "index of the wrong type": (_stop_index_wrong_type, "contact_index '3'"),
    "meta not an object": (_meta_not_object, "meta"),
    "npy header lies": (_npy_shape_lies, "does not fit"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_each_malformed_npz_is_a_typed_error(tmp_path, case, capsys):
    make, match = MALFORMED[case]
    make(tmp_path)
    p = tmp_path / "x.npz"
    with pytest.raises(InvalidInputError, match=match):
        ProbeLog.load(p)
    for cmd in (["plot", str(p), "--out", str(tmp_path / "x.png")], ["replay", str(p)]):
        assert main(cmd) == EXIT_USER_ERROR
        _one_line_error(capsys.readouterr().err)


def test_a_good_npz_still_reads(tmp_path):
    back = ProbeLog.load(_good_npz(tmp_path))
    assert len(back) == 300 and back.force_xy_n.flags.writeable and back.material_name() == "sand"


def _zip_bomb(path: Path, nbytes: int) -> Path:
    """A ``.npz`` whose ``t_s`` is ``nbytes`` of zeros: some hundred kB on disk."""
    a = _arrays(_probelog(10))
    del a["t_s"]
    _savez(path, a)
    n = nbytes // 8
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(hdr, {"descr": "<f8", "fortran_order": False, "shape": (n,)})
    zero = b"\0" * (1 << 20)
    with zipfile.ZipFile(path, "a", compression=zipfile.ZIP_DEFLATED) as zf:
        with zf.open("t_s.npy", "w", force_zip64=True) as w:
            w.write(hdr.getvalue())
            left = n * 8
            while left:
                w.write(zero[: min(left, len(zero))])
                left -= min(left, len(zero))
    return path


def test_a_zip_bomb_is_refused_in_bounded_memory(tmp_path):
    # 200 MB of t_s (25 M samples, over the 10 M cap) in a file of a few hundred kB
    p = _zip_bomb(tmp_path / "bomb.npz", 200 * 2**20)
    assert p.stat().st_size < 2 * 2**20
    tracemalloc.start()
    try:
        with pytest.raises(InvalidInputError, match="would decompress to"):
            ProbeLog.load(p)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 4 * 2**20, f"peak {peak / 2**20:.1f} MiB while refusing a zip bomb"


def test_the_sample_cap_admits_a_long_run():
    assert MAX_SAMPLES >= 10_000_000  # 44 h at 62.5 Hz


# -- 3. integers beyond i64, a duration that panicked, errors in the hierarchy ------------------

HUGE = [10**20, -(10**20), 2**63, -(2**63) - 1, 10**400]


@pytest.mark.parametrize("v", HUGE)
def test_huge_integers_into_the_detector_are_invalid_input(v):
    for key in ("window", "horizon", "stride"):
        kw = {"threshold": 4.0, "period_samples": 100.0, "window": 300, "horizon": 100, key: v}
        with pytest.raises(InvalidInputError):
            grains.ProximityDetector(**kw)


@pytest.mark.parametrize("v", HUGE)
def test_huge_integers_into_the_spiral_are_invalid_input(v):
    s = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.7)
    with pytest.raises(InvalidInputError):
        s.discrete_loop_length_m(v)
    with pytest.raises(InvalidInputError):
        s.waypoints((0, 0), (0.1, 0), v)


def test_non_integers_stay_type_errors():
    s = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.7)
    with pytest.raises(TypeError):
        s.discrete_loop_length_m("64")
    with pytest.raises(TypeError):
        grains.ProximityDetector(threshold=4.0, period_samples=100.0, window=300.5)


def test_huge_window_on_the_command_line_exits_2(tmp_path, capsys):
    log = write_force_csv(tmp_path / "log.csv", *_stream(300))
    code = main(["replay", str(log), "--threshold", "4", "--period-samples", str(T), "--window", str(10**20)])
    assert code == EXIT_USER_ERROR
    _one_line_error(capsys.readouterr().err)


def test_wait_idle_with_a_huge_timeout_does_not_panic():
    live = grains.LiveDetector(
        grains.ProximityDetector(threshold=4.0, period_samples=100.0, window=300, horizon=100, stride=50)
    )
    assert live.wait_idle(1e19) is True  # nothing requested: returns at once
    assert live.wait_idle(1.7e308) is True
    for bad in (math.inf, math.nan, -1.0):
        with pytest.raises(InvalidInputError):
            live.wait_idle(bad)


def test_log_marginal_likelihood_of_a_string_is_invalid_input():
    t = np.arange(40.0)
    gp = grains.GaussianProcess(periodicity=10.0).fit(t, np.sin(2 * np.pi * t / 10))
    with pytest.raises(InvalidInputError):
        gp.log_marginal_likelihood("dense")
    with pytest.raises(InvalidInputError):
        gp.log_marginal_likelihood([1.0, 2.0])


# -- 3. the command line: exit 2 for every user error, 1 only for bugs -------------------------


def test_a_200000_character_csv_field_is_a_typed_error(tmp_path, capsys):
    p = tmp_path / "wide.csv"
    p.write_text("t_s,fx_n,fy_n\n0," + "1" * 200_000 + ",2\n")
    with pytest.raises(InvalidInputError, match="longer than"):
        read_force_log(p)
    q = tmp_path / "quoted.csv"  # a quoted field spanning lines, each line short
    q.write_text('t_s,fx_n,fy_n\n0,"' + "1\n" * 100_000 + '",2\n')
    with pytest.raises(InvalidInputError, match="not CSV|spans lines"):
        read_force_log(q)
    r = tmp_path / "nul.csv"
    r.write_bytes(b"t_s,fx_n,fy_n\n0,1\x00,2\n")
    with pytest.raises(InvalidInputError):
        read_force_log(r)
    for path in (p, q, r):
        assert main(["replay", str(path), "--threshold", "4", "--period-samples", "100"]) == EXIT_USER_ERROR
        _one_line_error(capsys.readouterr().err)


def test_plot_without_matplotlib_exits_2_with_the_pip_command(tmp_path, monkeypatch, capsys):
    p = _good_npz(tmp_path)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib raises ImportError
    assert main(["plot", str(p)]) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    _one_line_error(err)
    assert "pip install" in err and "matplotlib" in err


def test_a_bug_exits_1_with_one_line_and_a_request_to_report(monkeypatch, capsys):
    import grains.cli as cli

    class FakePanic(BaseException):  # what pyo3's PanicException is
        pass

    for exc in (RuntimeError("boom\nsecond line"), KeyError("k"), FakePanic("overflow")):

        def broken(args, exc=exc):
            raise exc

        monkeypatch.setattr(cli, "_cmd_info", broken)
        monkeypatch.delenv("GRAINS_DEBUG", raising=False)
        assert main(["info"]) == EXIT_BUG
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "please report" in lines[0] and type(exc).__name__ in lines[0]

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_cmd_info", interrupted)
    assert main(["info"]) == EXIT_INTERRUPTED


def test_every_grains_error_is_exit_2_with_one_line(monkeypatch, capsys):
    import grains.cli as cli

    for exc in (GrainsError("a\nb"), InvalidInputError("x"), CalibrationError("y"), grains.TimestampError("z")):

        def broken(args, exc=exc):
            raise exc

        monkeypatch.setattr(cli, "_cmd_info", broken)
        assert main(["info"]) == EXIT_USER_ERROR
        _one_line_error(capsys.readouterr().err)


# -- 4. replay: the sample rate, resampling, bounded memory -------------------------------------


@pytest.mark.parametrize("fs", [125.0, 31.25, 62.5 * 1.03])
def test_replay_refuses_a_recording_at_another_sample_rate(tmp_path, capsys, fs):
    log = write_force_csv(tmp_path / "log.csv", *_stream(800, fs=fs), material="sand")
    assert main(["replay", str(log)]) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    _one_line_error(err)
    assert "Hz" in err and "62.5" in err


def test_replay_accepts_a_jittered_recording_at_the_calibrated_rate(tmp_path, capsys):
    t, f = _stream(800)
    t = t + np.random.default_rng(1).normal(0, 0.0005, len(t))  # 0.5 ms clock jitter
    t.sort()
    log = write_force_csv(tmp_path / "log.csv", t, f, material="sand")
    assert main(["replay", str(log)]) == EXIT_OK
    assert "800 samples" in capsys.readouterr().out


def test_resample_makes_a_faster_recording_replayable(tmp_path, capsys):
    from grains.replay import match_sample_rate

    t, f = _stream(2400, fs=125.0)
    log = write_force_csv(tmp_path / "log.csv", t, f, material="sand")
    out = tmp_path / "d.csv"
    assert main(["replay", str(log), "--resample", "--out", str(out)]) == EXIT_OK
    assert "1200 samples" in capsys.readouterr().out
    # the resampled stream is at 62.5 Hz and follows the 62.5 Hz recording (after the filter's lag)
    _, chunks = iter_force_log(log, chunk_rows=500)
    got = list(match_sample_rate(chunks, FS, resample=True))
    tr = np.concatenate([c[0] for c in got])
    fr = np.concatenate([c[1] for c in got])
    assert np.allclose(np.diff(tr), 1 / FS)
    t2, f2 = _stream(1200)
    assert np.abs(np.hypot(*fr[300:].T) - np.hypot(*f2[300:].T)).mean() < 0.25
    # slower than the calibration: refused even with --resample
    slow = write_force_csv(tmp_path / "slow.csv", *_stream(600, fs=31.25), material="sand")
    assert main(["replay", str(slow), "--resample"]) == EXIT_USER_ERROR
    assert "slower" in capsys.readouterr().err


def test_resampling_keeps_a_gap_a_gap(tmp_path):
    from grains.replay import match_sample_rate

    t, f = _stream(1000, fs=125.0)
    t[500:] += 5.0  # a 5 s gap
    got = list(match_sample_rate(iter([(t, f)]), FS, resample=True))
    tr = np.concatenate([c[0] for c in got])
    assert np.diff(tr).max() > 4.9


def test_a_large_csv_is_read_in_bounded_memory(tmp_path):
    n = 300_000
    t, f = _stream(n)
    p = tmp_path / "big.csv"
    with p.open("w") as fh:
        fh.write("t_s,fx_n,fy_n\n")
        np.savetxt(fh, np.column_stack([t, f]), delimiter=",", fmt="%.6f")
    tracemalloc.start()
    try:
        _, chunks = iter_force_log(p, chunk_rows=16_384)
        rows = sum(len(c[0]) for c in chunks)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert rows == n
    assert peak < 3 * 2**20, f"peak {peak / 2**20:.1f} MiB for {n} rows"  # the whole file is 9 MB as floats
