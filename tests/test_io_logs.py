"""grains.io: ROS bags (written here with rosbags), ur_rtde recordings, mapped CSVs, stdin;
and the command line around them (replay BAG --topic, record, --json, --version)."""

from __future__ import annotations

import io
import json
import sys

import numpy as np
import pytest

import grains
from grains import cli
from grains.io import DEFAULT_WRENCH_TOPIC, LogFormatError, read_bag, read_csv, read_force, wrench_topics
from grains.replay import write_force_csv

T = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.2).period_samples
N = 1200


def _stream(n=N, seed=0):
    k = np.arange(n)
    phase = 2 * np.pi * k / T
    mag = 1.2 + 0.25 * np.sin(phase) + 0.03 * np.random.default_rng(seed).standard_normal(n)
    mag += np.where(k >= 1100, 0.02 * (k - 1100), 0.0)  # a ramp after the 880-sample window
    w = np.column_stack([mag * np.cos(phase), mag * np.sin(phase), 2.0 + 0 * k, 0.01 + 0 * k, -0.02 + 0 * k, 0 * k])
    return k * 16_000_000, w  # t in ns: exactly 16 ms apart


def _write_bag(path, kind, topics):
    """A bag of kind 'ros2' (sqlite3), 'mcap' or 'ros1' with {topic: wrench array} plus a
    distracting String topic."""
    from rosbags.typesys import Stores, get_typestore

    t_ns, _ = _stream()
    ts = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
    ws_t = "geometry_msgs/msg/WrenchStamped"
    WS, H, Tm = ts.types[ws_t], ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    W, V, S = (
        ts.types["geometry_msgs/msg/Wrench"],
        ts.types["geometry_msgs/msg/Vector3"],
        ts.types["std_msgs/msg/String"],
    )
    base_ns = 100 * 10**9

    def header(k, t):
        stamp = Tm(sec=int((base_ns + t) // 10**9), nanosec=int((base_ns + t) % 10**9))
        return H(seq=k, stamp=stamp, frame_id="tool0") if kind == "ros1" else H(stamp=stamp, frame_id="tool0")

    if kind == "ros1":
        from rosbags.rosbag1 import Writer

        writer, ser = Writer(path), ts.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer, ser = Writer(path, version=9, storage_plugin=plugin), ts.serialize_cdr
    with writer as w:
        conns = {topic: w.add_connection(topic, ws_t, typestore=ts) for topic in topics}
        chat = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        for k, t in enumerate(t_ns):
            t = int(t)
            recv = base_ns + t + 3_000_000  # received 3 ms after the stamp
            for topic, arr in topics.items():
                v = arr[k]
                msg = WS(
                    header=header(k, t), wrench=W(force=V(x=v[0], y=v[1], z=v[2]), torque=V(x=v[3], y=v[4], z=v[5]))
                )
                w.write(conns[topic], recv, ser(msg, ws_t))
            if k % 50 == 0:
                w.write(chat, recv, ser(S(data=f"noise {k}"), "std_msgs/msg/String"))


def _detector_opts(tmp_path, window=880, horizon=440):
    """``--calibration FILE`` of a calibration for the generated stream (z̄ 3.9, T, M, M*)."""
    from test_rig_loop import _cal

    path = tmp_path / "generated.toml"
    _cal(window=window, horizon=horizon).save(path)
    return ["--calibration", str(path)]


def _run_cli(argv, capsys):
    code = cli.main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(params=["ros2", "mcap", "ros1"])
def bag(request, tmp_path):
    pytest.importorskip("rosbags", reason="needs the 'ros' extra (rosbags)")
    _, w = _stream()
    name = {"ros2": "run_bag", "mcap": "run.mcap", "ros1": "run.bag"}[request.param]
    path = tmp_path / name
    _write_bag(path, request.param, {DEFAULT_WRENCH_TOPIC: w})
    return path


def test_bag_reads_the_same_arrays_and_replays_like_the_csv(bag, tmp_path, capsys):
    t_ns, w = _stream()
    rec = read_bag(bag)
    assert rec.meta["topic"] == DEFAULT_WRENCH_TOPIC and rec.meta["stamps"] == "header"
    np.testing.assert_allclose(rec.t_s, t_ns * 1e-9, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(rec.wrench, w)
    recv = read_bag(bag, stamps="receive")
    np.testing.assert_allclose(recv.t_s, rec.t_s, atol=1e-9)  # the same 3 ms lag throughout
    csv_path = tmp_path / "same.csv"
    write_force_csv(csv_path, t_ns * 1e-9, w[:, :2])
    opts = [*_detector_opts(tmp_path), "--json"]
    c1, out1, _ = _run_cli(["replay", str(bag), *opts], capsys)
    c2, out2, _ = _run_cli(["replay", str(csv_path), *opts], capsys)
    assert c1 == c2 == 0
    r1, r2 = json.loads(out1), json.loads(out2)
    assert r1.pop("stop_t_s") == pytest.approx(r2.pop("stop_t_s"), abs=1e-9)
    assert r1 == r2 and r1["stop_index"] is not None


def test_two_wrench_topics_without_topic_is_exit_2_with_the_list(tmp_path, capsys):
    pytest.importorskip("rosbags")
    _, w = _stream()
    path = tmp_path / "two.mcap"
    _write_bag(path, "mcap", {"/left/wrench": w, "/right/wrench": w * 2})
    assert wrench_topics(path) == {"/left/wrench": N, "/right/wrench": N}
    code, out, err = _run_cli(["replay", str(path), *_detector_opts(tmp_path)], capsys)
    assert code == 2 and "Traceback" not in err
    assert "/left/wrench" in err and "/right/wrench" in err and "--topic" in err
    rec = read_force(path, topic="/right/wrench")
    np.testing.assert_array_equal(rec.force_xy, 2 * w[:, :2])
    with pytest.raises(LogFormatError, match="not a WrenchStamped"):
        read_bag(path, "/chatter")
    with pytest.raises(LogFormatError, match="no topic '/nope'"):
        read_bag(path, "/nope")


def test_ur_rtde_recording_and_column_mapping(tmp_path):
    t_ns, w = _stream(50)
    t = 1234.5 + t_ns * 1e-9
    p = tmp_path / "robot_data.csv"
    cols = ["timestamp"] + [f"actual_TCP_force_{i}" for i in range(6)] + ["actual_q_0"]
    lines = [",".join(cols)] + [",".join(repr(float(x)) for x in [t[k], *w[k], 0.1]) for k in range(50)]
    p.write_text("\n".join(lines) + "\n")
    rec = read_force(p)
    assert rec.meta["format"] == "ur_rtde"
    np.testing.assert_array_equal(rec.t_s, t)
    np.testing.assert_array_equal(rec.wrench, w)
    q = tmp_path / "other.csv"
    q.write_text("time;x\n".replace(";", ",") + "".join(f"{float(t[k])!r},{float(w[k, 0])!r}\n" for k in range(50)))
    with pytest.raises(LogFormatError, match="--columns"):
        read_csv(q)
    q.write_text(
        "time,Fx,Fy\n" + "".join(f"{float(t[k])!r},{float(w[k, 0])!r},{float(w[k, 1])!r}\n" for k in range(50))
    )
    m = read_csv(q, "t_s=time,fx_n=Fx,fy_n=Fy")
    np.testing.assert_array_equal(m.force_xy, w[:, :2])
    with pytest.raises(LogFormatError, match="unknown key"):
        read_csv(q, "time=t_s")
    with pytest.raises(LogFormatError, match="missing column"):
        read_csv(q, "t_s=time,fx_n=FX,fy_n=Fy")


def test_stdin(monkeypatch):
    text = "# material: sand\nt_s,fx_n,fy_n\n0.0,1.0,2.0\n0.016,1.5,2.5\n"
    monkeypatch.setattr(sys, "stdin", io.StringIO(text))
    rec = read_force("-")
    assert rec.material == "sand" and rec.force_xy.tolist() == [[1.0, 2.0], [1.5, 2.5]]


def test_cli_version_bad_input_and_record_conversion(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["--version"])
    assert e.value.code == 0 and grains.__version__ in capsys.readouterr().out
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    code, _, err = _run_cli(["replay", str(bad), *_detector_opts(tmp_path)], capsys)
    assert code == 2 and "Traceback" not in err and "--columns" in err
    code, out, _ = _run_cli(["replay", str(bad), "--json", *_detector_opts(tmp_path)], capsys)
    assert code == 2 and "error" in json.loads(out)
    code, _, err = _run_cli(["run", "--rig", "nope:1"], capsys)
    assert code == 2 and "unknown arm" in err
    code, _, err = _run_cli(["run", "--rig", "ur:192.0.2.1"], capsys)
    assert code == 2 and "--calibration" in err
    # record converts a recorded log to the CSV replay reads
    t_ns, w = _stream(30)
    src = tmp_path / "robot.csv"
    cols = ["timestamp"] + [f"actual_TCP_force_{i}" for i in range(6)]
    src.write_text(
        ",".join(cols)
        + "\n"
        + "".join(",".join(repr(float(x)) for x in [t_ns[k] * 1e-9, *w[k]]) + "\n" for k in range(30))
    )
    out_csv = tmp_path / "rec.csv"
    code, out, _ = _run_cli(["record", "--source", str(src), "--out", str(out_csv), "--json"], capsys)
    assert code == 0 and json.loads(out)["samples"] == 30
    back = read_force(out_csv)
    np.testing.assert_array_equal(back.force_xy, w[:, :2])
