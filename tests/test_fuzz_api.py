"""Property-based tests over the Python API (issue 12): constructors and methods called with
random arguments — NaN, ±Inf, negative, huge and wrong-type values among plausible ones.

The property: nothing escapes but a :class:`grains.GrainsError` (a user error) or a
``TypeError`` (a wrong type), and no panic (pyo3's ``PanicException`` derives from
``BaseException``, so every example catches ``BaseException`` and fails on anything else), and
each example returns within :data:`EXAMPLE_BUDGET_S`. The outcome of every example (``ok`` or
the type of the error that ended it) is counted per test; the counts are printed at the end of
the module (``pytest -s``) and written as JSON where ``GRAINS_FUZZ_COUNTS`` points;
``GRAINS_FUZZ_MESSAGES=1`` also prints the commonest error messages per test, and
``GRAINS_FUZZ_EXAMPLES=N`` draws N examples per test instead of 200 (a longer hunt by hand).

Counts within i64 that loop (``discrete_loop_length_m``, ``waypoints``, ``sample_positions``)
are kept small here: their time budget is the core's (issue 12, item 4), not this property's.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import grains
from grains import Calibration, GrainsError

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

EXAMPLE_BUDGET_S = 10.0
FUZZ = settings(
    max_examples=int(os.environ.get("GRAINS_FUZZ_EXAMPLES", 200)),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
OUTCOMES: dict[str, Counter] = defaultdict(Counter)
SLOWEST: dict[str, float] = defaultdict(float)
MESSAGES: dict[str, Counter] = defaultdict(Counter)

SPECIAL_FLOATS = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e-300, 5e-324, 1e300, 1.7e308, -1e300]
HUGE_INTS = [10**20, -(10**20), 2**63, -(2**63) - 1, 2**64, 10**400]

floats = st.one_of(st.sampled_from(SPECIAL_FLOATS), st.floats(-1e6, 1e6), st.floats())
wrong = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=4),
    st.lists(st.floats(), max_size=3),
    st.just(object()),
    st.just(b"\x00"),
)
#: A bad value of any kind: NaN, ±Inf, zero, negative, tiny, huge (floats and ints beyond i64),
#: or the wrong type.
bad = st.one_of(st.sampled_from(SPECIAL_FLOATS), st.sampled_from(HUGE_INTS), st.integers(-(10**6), 0), wrong, floats)
#: Without ints beyond a float's or an i64's range (those are tested for the filters below).
bad_in_range = st.one_of(st.sampled_from(SPECIAL_FLOATS), st.integers(-(2**63), 0), wrong, floats)
anything = st.one_of(bad, st.integers(-5, 300))


def mostly(valid, bad_values=bad):
    """A plausible value five times in six, else a bad one, so that most examples get past the
    constructor and exercise the methods."""
    # (st.one_of(valid, valid, ..., bad) would not do: Hypothesis does not pick its branches evenly)
    return st.integers(0, 5).flatmap(lambda k: bad_values if k == 5 else valid)


def arrays_of(n: int, valid, bad_values=bad):
    """A float array of ``n`` plausible values with, now and then, NaN/Inf planted or the whole
    argument replaced by something else."""
    base = st.lists(valid, min_size=n, max_size=n).map(lambda v: np.asarray(v, dtype=np.float64))
    planted = st.tuples(base, st.integers(0, max(0, n - 1)), st.sampled_from(SPECIAL_FLOATS)).map(_plant)
    return st.integers(0, 5).flatmap(lambda k: [base, base, base, planted, bad_values, st.just(np.zeros((3, 2)))][k])


def _sorted(a):
    return np.sort(a) if isinstance(a, np.ndarray) and a.ndim == 1 else a


def _plant(a):
    arr, k, v = a
    if len(arr):
        arr = arr.copy()
        arr[k] = v
    return arr


class Stop(Exception):
    """Ends an example after an allowed error (internal)."""


def _run(test: str, steps) -> None:
    """Runs the example's steps in order; the first error ends it. Records the outcome; fails on
    anything outside GrainsError / TypeError, a panic included."""
    t0 = time.perf_counter()
    outcome = "ok"
    try:
        steps()
    except GrainsError as exc:
        outcome = type(exc).__name__
        MESSAGES[test][str(exc)[:70]] += 1
    except TypeError as exc:
        outcome = "TypeError"
        MESSAGES[test][str(exc)[:70]] += 1
    except BaseException as exc:  # noqa: B036 -- a PanicException is a BaseException
        OUTCOMES[test][f"ESCAPED {type(exc).__name__}"] += 1
        pytest.fail(f"{test}: {type(exc).__name__} escaped: {exc!r:.300}")
    dt = time.perf_counter() - t0
    SLOWEST[test] = max(SLOWEST[test], dt)
    OUTCOMES[test][outcome] += 1
    assert dt < EXAMPLE_BUDGET_S, f"{test}: an example took {dt:.1f} s"


def _kwargs(draw_map: dict) -> dict:
    return {k: v for k, v in draw_map.items() if v is not _ABSENT}


_ABSENT = object()


def _maybe(strategy):
    return st.one_of(st.just(_ABSENT), strategy, strategy, strategy)


def _sane_spiral(s) -> bool:
    """Whether sample_positions on a ≤ 0.05 m path stays under 10⁵ samples (see the module's
    note on counts)."""
    try:
        per_m = s.sample_rate_hz / s.speed_m_s * (s.loop_length_m / s.advance_m + 1)
    except (ZeroDivisionError, OverflowError):
        return False
    return math.isfinite(per_m) and 0.05 * per_m < 1e5


# -- SpiralTrajectory --------------------------------------------------------------------------

start_point = mostly(st.tuples(st.floats(-0.05, 0.0), st.floats(-0.01, 0.01)))
end_point = mostly(st.tuples(st.floats(0.01, 0.05), st.floats(-0.01, 0.01)))


@FUZZ
@given(
    kw=st.fixed_dictionaries(
        {
            "circle_radius_m": mostly(st.floats(0.005, 0.05)),
            "advance_m": mostly(st.floats(0.002, 0.02)),
            "speed_fraction": mostly(st.floats(0.05, 1.0)),
        },
        optional={"max_speed_m_s": mostly(st.floats(0.01, 0.2)), "sample_rate_hz": mostly(st.floats(10.0, 500.0))},
    ),
    ppl=mostly(st.integers(3, 2000)),
    start=start_point,
    end=end_point,
)
def test_spiral_trajectory(kw, ppl, start, end):
    def steps():
        s = grains.SpiralTrajectory(**kw)
        _ = (s.period_samples, s.loop_length_m, s.speed_m_s, repr(s))
        if isinstance(ppl, int) and ppl > 10**5:
            return  # loops over the count: the core's time budget (module note)
        s.discrete_loop_length_m(ppl)
        if _sane_spiral(s):
            s.waypoints(start, end, ppl)
            s.sample_positions(start, end)

    _run("SpiralTrajectory", steps)


# -- GaussianProcess ---------------------------------------------------------------------------


def _bounds(lo, hi):
    return mostly(st.one_of(st.none(), st.tuples(st.floats(lo, hi), st.floats(lo, hi)).map(sorted)))


def _pick(*options):
    """One of ``options`` (strategies), evenly."""
    return st.integers(0, len(options) - 1).flatmap(lambda k: options[k])


@st.composite
def gp_data(draw):
    n = draw(st.integers(0, 40))
    t = np.arange(n, dtype=np.float64)
    y = np.sin(2 * np.pi * t / 10) + 0.1 * np.random.default_rng(n).standard_normal(n)
    t = draw(
        _pick(st.just(t), st.just(t), st.just(t), st.just(t[::-1].copy()), st.just(_plant((t, n // 2, math.nan))), bad)
    )
    y = draw(_pick(st.just(y), st.just(y), st.just(y), st.just(_plant((y, n // 3, math.inf))), st.just(y[:-1])))
    return t, y


@FUZZ
@given(
    kw=st.fixed_dictionaries(
        {"periodicity": mostly(st.floats(2.0, 50.0), st.one_of(st.none(), bad))},
        optional={
            "variance": mostly(st.floats(1e-3, 10.0)),
            "length_scale": mostly(st.floats(1e-2, 10.0)),
            "noise_level": mostly(st.floats(1e-4, 1.0)),
            "alpha": mostly(st.floats(1e-12, 1e-2)),
            "periodicity_bounds": _bounds(2.0, 60.0),
            "variance_bounds": _bounds(1e-3, 1e2),
            "length_scale_bounds": _bounds(1e-2, 1e2),
            "noise_level_bounds": _bounds(1e-5, 1e1),
            "normalize_y": mostly(st.booleans()),
            "engine": mostly(st.sampled_from(["auto", "dense", "features"])),
            "max_iter": mostly(st.integers(0, 30)),
        },
    ),
    data=gp_data(),
    t_star=arrays_of(5, st.floats(-10, 50)),
    theta=st.one_of(st.none(), st.lists(st.floats(-5, 5), min_size=4, max_size=4), bad),
    grad=mostly(st.booleans()),
)
def test_gaussian_process(kw, data, t_star, theta, grad):
    def steps():
        gp = grains.GaussianProcess(**kw)
        try:
            gp.predict(t_star)
        except grains.NotFittedError:
            pass
        gp.fit(*data)
        gp.predict(t_star, return_std=True)
        gp.log_marginal_likelihood(theta, eval_gradient=grad)

    _run("GaussianProcess", steps)


# -- ProximityDetector, ForceThresholdDetector ---------------------------------------------------


@st.composite
def detector_kwargs(draw):
    window = draw(mostly(st.integers(8, 64)))
    w = window if isinstance(window, int) and 1 <= window <= 64 else 32
    horizon = draw(mostly(st.integers(1, w)))
    h = horizon if isinstance(horizon, int) and 1 <= horizon <= w else w
    kw = {
        "threshold": draw(mostly(st.floats(1.0, 10.0))),
        "period_samples": draw(mostly(st.floats(2.0, 30.0))),
        "window": window,
        "horizon": horizon,
    }
    optional = {
        "stride": mostly(st.one_of(st.none(), st.integers(1, h))),
        "optimize": mostly(st.booleans()),
        "max_gap_s": mostly(st.one_of(st.none(), st.floats(0.05, 10.0))),
        "force_limit_n": mostly(st.one_of(st.none(), st.floats(1.0, 100.0))),
        "gp": mostly(
            st.one_of(
                st.none(),
                st.builds(
                    lambda v, ls, nl: grains.GaussianProcess(variance=v, length_scale=ls, noise_level=nl),
                    mostly(st.floats(1e-2, 10.0)),
                    mostly(st.floats(1e-2, 10.0)),
                    mostly(st.floats(1e-4, 1.0)),
                ),
            )
        ),
    }
    for k, strat in optional.items():
        if draw(st.booleans()):
            kw[k] = draw(strat)
    return kw


def _push_stream(det, n: int, dt: float, seed: int, bad_sample) -> None:
    rng = np.random.default_rng(seed)
    for k in range(n):
        f = 1.5 + 0.4 * math.sin(2 * math.pi * k / 20) + 0.02 * rng.standard_normal()
        det.push(k * dt, f, 0.3)
    det.push(*bad_sample)


@FUZZ
@given(
    kw=detector_kwargs(),
    dt=mostly(st.sampled_from([0.016, 0.01])),
    bad_sample=st.tuples(mostly(st.floats(0, 1e3)), mostly(st.floats(-50, 50)), mostly(st.floats(-50, 50))),
    run_args=st.tuples(arrays_of(30, st.floats(0, 1)).map(_sorted), arrays_of(30, floats), arrays_of(30, floats)),
    seed=st.integers(0, 3),
)
def test_proximity_detector(kw, dt, bad_sample, run_args, seed):
    def steps():
        det = grains.ProximityDetector(**kw)
        _ = (det.threshold, det.window, det.horizon, det.stride, det.last_fit, det.last_refit_error)
        n = min(2 * det.window + 5, 200)
        try:
            _push_stream(det, n, dt, seed, bad_sample)
        finally:
            det.reset()
        det.run(*run_args)

    _run("ProximityDetector", steps)


sample = st.tuples(mostly(st.floats(0, 1e3)), mostly(st.floats(-50, 50)), mostly(st.floats(-50, 50)))


@FUZZ
@given(
    kw=st.fixed_dictionaries(
        {},
        optional={
            "threshold_n": mostly(st.floats(0.1, 100.0)),
            "max_gap_s": mostly(st.one_of(st.none(), st.floats(0.01, 10.0))),
        },
    ),
    samples=st.lists(sample, max_size=20),
    run_args=st.tuples(arrays_of(20, st.floats(0, 1)).map(_sorted), arrays_of(20, floats), arrays_of(20, floats)),
)
def test_force_threshold_detector(kw, samples, run_args):
    def steps():
        det = grains.ForceThresholdDetector(**kw)
        for s in sorted(samples, key=lambda v: v[0] if isinstance(v[0], float) else 0.0):
            try:
                det.push(*s)
            except (GrainsError, TypeError):
                pass  # a bad sample raises and changes nothing; go on
        det.reset()
        det.run(*run_args)

    _run("ForceThresholdDetector", steps)


# -- Zeroing, ButterworthLowPass ----------------------------------------------------------------
# Their integer and float arguments stay within i64 and a float's range here: beyond them see
# the test below.

f64_sample = mostly(st.floats(-50, 50), bad_in_range)


@FUZZ
@given(
    n_still=mostly(st.integers(1, 300), bad_in_range), samples=st.lists(st.tuples(f64_sample, f64_sample), max_size=30)
)
def test_zeroing(n_still, samples):
    def steps():
        z = grains.Zeroing(n_still=n_still)
        for s in samples:
            try:
                z.push(*s)
            except (GrainsError, TypeError):
                pass
        _ = (z.offset, z.is_ready, z.remaining_still)
        z.reset()

    _run("Zeroing", steps)


@FUZZ
@given(
    order=mostly(st.integers(1, 8), bad_in_range),
    cutoff=mostly(st.floats(0.1, 30.0), bad_in_range),
    rate=mostly(st.floats(62.5, 500.0), bad_in_range),
    steady=mostly(st.booleans(), bad_in_range),
    xs=st.lists(f64_sample, max_size=30),
    freq=mostly(st.floats(0.0, 100.0), bad_in_range),
    arr=arrays_of(10, st.floats(-50, 50), bad_in_range),
)
def test_butterworth_low_pass(order, cutoff, rate, steady, xs, freq, arr):
    def steps():
        lp = grains.ButterworthLowPass(order=order, cutoff_hz=cutoff, sample_rate_hz=rate, steady_state_start=steady)
        _ = (lp.sos, lp.order, lp.samples_seen)
        lp.gain_at_hz(freq)
        for x in xs:
            try:
                lp.process(x)
            except (GrainsError, TypeError):
                pass
        lp.reset()
        lp.filter(arr)

    _run("ButterworthLowPass", steps)


@pytest.mark.parametrize(
    "make",
    [
        lambda: grains.Zeroing(n_still=10**20),
        lambda: grains.ButterworthLowPass(order=10**20, cutoff_hz=5.0, sample_rate_hz=62.5),
        lambda: grains.ButterworthLowPass(order=4, cutoff_hz=10**400, sample_rate_hz=62.5),
        lambda: grains.ButterworthLowPass(order=4, cutoff_hz=5.0, sample_rate_hz=62.5).process(10**400),
        lambda: grains.Zeroing(n_still=2).push(10**400, 0.0),
    ],
    ids=["Zeroing-n_still", "ButterworthLowPass-order", "ButterworthLowPass-cutoff", "process", "Zeroing-push"],
)
def test_filter_arguments_beyond_i64_or_f64_are_invalid_input(make):
    with pytest.raises(grains.InvalidInputError):
        make()


# -- Calibration.load on random bytes -------------------------------------------------------------

_DIR = Path(tempfile.mkdtemp(prefix="grains-fuzz-"))
_VALID = Calibration.for_material("sand").to_toml()


def _forged(table_key: tuple[str, str], value) -> bytes:
    """The shipped sand calibration with one value replaced and the checksum recomputed, as an
    attacker would: only the plausibility checks stand in the way."""
    from grains.calibration import _checksum, _to_toml

    content = Calibration.for_material("sand")._content()
    table, key = table_key
    content[table][key] = value
    try:
        return _to_toml(content, _checksum(content)).encode()
    except (GrainsError, TypeError):
        return b"not writable"


FIELDS = [
    ("calibration", "speed_fraction"),
    ("calibration", "period_samples"),
    ("calibration", "threshold"),
    ("trajectory", "circle_radius_m"),
    ("trajectory", "advance_m"),
    ("trajectory", "max_speed_m_s"),
    ("trajectory", "sample_rate_hz"),
    ("detector", "window"),
    ("detector", "horizon"),
    ("detector", "pattern_loops"),
    ("kernel", "variance"),
    ("kernel", "length_scale"),
    ("kernel", "noise_level"),
    ("context", "material"),
]
forged_value = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False),
    st.integers(-(10**30), 10**30),
    st.sampled_from([0, 1, 2, 3, -1, 0.0, 1e-300, 1e300, 51.0, 0.99, 125.3, 10**20]),
    st.text(max_size=8),
    st.booleans(),
)


def _mutate(text: str, pos: int, junk: str) -> str:
    k = pos % max(1, len(text))
    return text[:k] + junk + text[k + len(junk) :]


@FUZZ
@given(
    data=_pick(
        st.tuples(st.sampled_from(FIELDS), forged_value).map(lambda a: _forged(*a)),
        st.tuples(st.sampled_from(FIELDS), forged_value).map(lambda a: _forged(*a)),
        st.binary(max_size=2000),
        st.text(max_size=300).map(str.encode),
        st.tuples(st.integers(0, 10**6), st.text(max_size=12)).map(lambda a: _mutate(_VALID, *a).encode()),
        st.tuples(st.integers(0, 10**6), st.sampled_from(["1e300", "-1", "0", "nan", "inf", "[", "=", "\n"])).map(
            lambda a: _mutate(_VALID, *a).encode()
        ),
    ),
    trajectory=st.one_of(st.none(), anything, st.just(Calibration.for_material("sand").trajectory())),
    rate=st.one_of(st.none(), st.just(62.5), anything),
    material=st.one_of(st.none(), st.sampled_from(["sand", "soybean", "../x"]), anything),
)
def test_calibration_load_on_random_bytes(data, trajectory, rate, material):
    p = _DIR / "c.toml"
    p.write_bytes(data)

    def steps():
        Calibration.load(p, trajectory=trajectory, sample_rate_hz=rate, material=material)

    _run("Calibration.load", steps)


@FUZZ
@given(name=st.one_of(st.text(max_size=30), anything), folder=st.one_of(st.none(), st.just(_DIR), anything))
def test_calibration_for_material(name, folder):
    _run("Calibration.for_material", lambda: Calibration.for_material(name, folder=folder))


# -- the test bed's constructors ---------------------------------------------------------------
# Building a bed only checks its description (nothing is settled), so it is cheap to fuzz.

_SAND = dict(
    name="fuzz",
    grain_diameter_m=0.006,
    diameter_spread=0.15,
    density_kg_m3=2650.0,
    friction=0.6,
    restitution=0.1,
    angular_damping=1.0,
    clump_aspect=None,
    coarse_grain_factor=4.5,
)


_MATERIAL_FIELDS = [*_SAND, "angular_spheres", "roundness", "core"]
_MATERIAL_FIELDS += ["rolling_friction", "rolling_stiffness", "rolling_damping"]


def _testbed():
    return pytest.importorskip("grains.testbed", exc_type=ImportError)


@FUZZ
@given(
    change=mostly(
        st.just(None),
        st.tuples(st.sampled_from(_MATERIAL_FIELDS), anything),
    ),
    size=mostly(st.tuples(st.floats(0.1, 0.2), st.floats(0.1, 0.2), st.floats(0.07, 0.12))),
    fill=mostly(st.floats(0.03, 0.06)),
    seed=mostly(st.integers(0, 10)),
    obj=st.sampled_from(["cylinder", "box", "sphere"]),
    xy=mostly(st.tuples(st.floats(0.04, 0.06), st.floats(0.04, 0.06))),
    r=mostly(st.floats(0.005, 0.02)),
    depth=mostly(st.floats(0.0, 0.02)),
    sim_key=st.sampled_from(["dt_s", "substeps", "contact_hz", "contact_damping_ratio", "max_settle_steps", "x"]),
    sim_value=anything,
)
def test_testbed_constructors(change, size, fill, seed, obj, xy, r, depth, sim_key, sim_value):
    tb = _testbed()

    def steps():
        material = tb.Material(**(_SAND if change is None else {**_SAND, change[0]: change[1]}))
        if obj == "cylinder":
            o = tb.BuriedCylinder(center_xy_m=xy, radius_m=r, top_depth_m=depth)
        elif obj == "box":
            o = tb.BuriedBox(center_xy_m=xy, size_m=(r, r, r), top_depth_m=depth)
        else:
            o = tb.BuriedSphere(center_xy_m=xy, radius_m=r, top_depth_m=depth)
        tb.GranularBed(material=material, size_m=size, fill_height_m=fill, seed=seed, objects=[o])
        tb.GranularBed(material="sand", sim={sim_key: sim_value})

    _run("testbed constructors", steps)


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    lines = ["fuzz outcomes (examples ending in each outcome):"]
    for test in sorted(OUTCOMES):
        parts = ", ".join(f"{k} {v}" for k, v in OUTCOMES[test].most_common())
        lines.append(f"  {test}: {parts}; slowest example {SLOWEST[test]:.2f} s")
    print("\n" + "\n".join(lines))
    if os.environ.get("GRAINS_FUZZ_MESSAGES"):
        for test in sorted(MESSAGES):
            print(test, MESSAGES[test].most_common(4))
    target = os.environ.get("GRAINS_FUZZ_COUNTS")
    if target:
        Path(target).write_text(json.dumps({k: dict(v) for k, v in OUTCOMES.items()}, indent=1))
