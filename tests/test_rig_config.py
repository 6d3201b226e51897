"""Rig files are untrusted: every value is checked when the file is read.

The property: a rig file whose keys are the allowed ones and whose values are anything TOML can
hold (huge integers, NaN, Inf, strings, booleans, dates, arrays, tables) either loads, with every
number finite and in its range, or is a :class:`RigConfigError` naming the key. Nothing else
escapes, so no value can reach the arm, the sensor or a ``float()`` deep in the run unchecked.
"""

from __future__ import annotations

import datetime as dt
import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from grains import cli
from grains.rig._base import RigConfigError
from grains.rig._config import _ARM_VALUES, _LOG_VALUES, _PROBE_VALUES, _SENSOR_VALUES, load_rig_file

TABLES = {"arm": _ARM_VALUES, "sensor": _SENSOR_VALUES, "probe": _PROBE_VALUES, "log": _LOG_VALUES}


def _toml(v):
    """``v`` as a TOML value."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string takes JSON's escapes
    if isinstance(v, dt.date):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml(x)}" for k, x in v.items()) + "}"


scalars = st.one_of(
    st.integers(),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(),
    st.booleans(),
    st.text(max_size=12),
    st.dates(),
    st.sampled_from([0, 1, -1, 0.0, 0.02, 0.1, 150.0, 500, 65535, 65536, "sand", "127.0.0.1", ""]),
)
values = st.one_of(scalars, st.lists(scalars, max_size=3), st.dictionaries(st.text(max_size=4), scalars, max_size=2))


@st.composite
def rig_files(draw):
    tables = {}
    for name, checks in TABLES.items():
        if draw(st.booleans()):
            keys = draw(st.lists(st.sampled_from(sorted(checks)), unique=True, max_size=5))
            table = {k: draw(values) for k in keys}
            if name == "arm":
                table["kind"] = draw(st.sampled_from(["sim", "ur", "fake"]))
            if name == "sensor":
                table["kind"] = draw(st.sampled_from(["ft300", "urcap", "ati", "onrobot", "ur"]))
            tables[name] = table
    return tables


def _write(path, tables):
    text = "".join(f"[{t}]\n" + "".join(f"{k} = {_toml(v)}\n" for k, v in kv.items()) for t, kv in tables.items())
    path.write_text(text, encoding="utf-8")


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tables=rig_files())
def test_a_rig_file_loads_checked_or_is_a_rig_config_error(tmp_path, tables):
    path = tmp_path / "rig.toml"
    _write(path, tables)
    try:
        spec = load_rig_file(path)
    except RigConfigError as e:
        # The message names the table and the offending key (or the table that is wrong).
        assert str(path) in str(e)
        return
    for name, table in (("arm", spec.arm), ("sensor", spec.sensor or {}), ("probe", spec.probe), ("log", spec.log)):
        for key, v in table.items():
            assert key in TABLES[name]
            if isinstance(v, float):
                assert math.isfinite(v), (name, key, v)
            elif isinstance(v, list):
                assert len(v) == 2 and all(isinstance(c, float) and math.isfinite(c) for c in v), (name, key, v)
            else:
                assert isinstance(v, str | bool | int), (name, key, v)
    for key in ("clearance_m", "depth_m", "speed_m_s", "frequency_hz", "sample_rate_hz", "watchdog_hz"):
        for table in (spec.arm, spec.sensor or {}, spec.probe):
            if key in table:
                assert table[key] > 0


@pytest.mark.parametrize(
    ("line", "table", "msg"),
    [
        ('depth_m = "deep"', "probe", "depth_m must be a finite number > 0, got 'deep'"),
        ("depth_m = 1e999", "probe", "depth_m must be a finite number > 0, got inf"),
        ("zero_s = 1" + "0" * 400, "probe", "zero_s must be a finite number >= 0, got 1000"),
        ("clearance_m = true", "probe", "clearance_m must be a finite number > 0, got True"),
        ("surface_z_m = 1979-05-27", "probe", "surface_z_m must be a finite number"),
        ('start_xy_m = [0.1, "a"]', "probe", "start_xy_m must be [x, y] in metres"),
        ("end_xy_m = [0.1, 0.2, 0.3]", "probe", "end_xy_m must be [x, y] in metres"),
        ("max_missed_periods = 1e400", "probe", "max_missed_periods must be an integer"),
        ("gain = 5000", "arm", "gain must be a number from 100 to 2000, got 5000"),
        ("lookahead_time_s = nan", "arm", "lookahead_time_s must be a number from 0.03 to 0.2"),
        ("seed = -1", "arm", "seed must be a whole number >= 0"),
        ("upper_range_registers = 1", "arm", "upper_range_registers must be true or false"),
        ("port = 70000", "sensor", "port must be a whole number from 1 to 65535"),
        ("sample_rate_hz = 0", "sensor", "sample_rate_hz must be a finite number > 0"),
        ("topic = 5", "log", "topic must be a non-empty string"),
        ("topics = '/wrench'", "log", "unknown key(s) topics"),
    ],
)
def test_a_bad_value_in_a_rig_file_is_exit_2_naming_the_key(tmp_path, capsys, line, table, msg):
    tables = {
        "arm": "[arm]\nkind = 'fake'\n",
        "sensor": "[sensor]\nkind = 'ati'\nhost = '127.0.0.1'\n",
        "probe": "[probe]\n",
        "log": "[log]\n",
    }
    tables[table] += line + "\n"
    rig = tmp_path / "rig.toml"
    rig.write_text("".join(tables.values()))
    code = cli.main(["run", "--rig", str(rig), "--calibration", "x.toml", "--start", "0,0", "--end", "1,0"])
    err = capsys.readouterr().err
    assert code == 2 and f"[{table}]: {msg}" in err and "Traceback" not in err, err
    assert len(err) < 400  # a 400-digit number is cut short


def test_the_ft300_port_is_a_device_path_and_a_network_port_a_number(tmp_path):
    rig = tmp_path / "rig.toml"
    rig.write_text("[arm]\nkind = 'fake'\n[sensor]\nkind = 'ft300'\nport = '/dev/ttyUSB0'\n")
    assert load_rig_file(rig).sensor == {"kind": "ft300", "port": "/dev/ttyUSB0"}
    rig.write_text("[arm]\nkind = 'fake'\n[sensor]\nkind = 'urcap'\nhost = 'h'\nport = '63351'\n")
    with pytest.raises(RigConfigError, match="port must be a whole number"):
        load_rig_file(rig)
    rig.write_text("[arm]\nkind = 'ur'\nhost = 'h'\ngain = 300\nspeed_m_s = 1\n[probe]\nstart_xy_m = [0, 1]\n")
    spec = load_rig_file(rig)
    assert spec.arm["gain"] == 300.0 and isinstance(spec.arm["speed_m_s"], float)
    assert spec.probe["start_xy_m"] == [0.0, 1.0]


def test_a_port_out_of_range_in_a_rig_string_is_refused(capsys):
    code = cli.main(
        ["run", "--rig", "fake", "--ft", "ati:host:70000", "--calibration", "x", "--start", "0,0", "--end", "1,0"]
    )
    err = capsys.readouterr().err
    assert code == 2 and "port must be 1 to 65535, got 70000" in err
