"""The preprocessing stages against scipy.signal (butter, sosfilt, sosfilt_zi)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grains._errors import GrainsError, InvalidInputError
from grains.preprocess import ButterworthLowPass, Zeroing

signal = pytest.importorskip("scipy.signal")

FS_HZ = 62.5
DESIGNS = [
    (order, cutoff_hz, fs_hz)
    for order in (1, 2, 4, 5)
    for cutoff_hz, fs_hz in (
        (0.5, FS_HZ),
        (5.0, FS_HZ),
        (15.0, FS_HZ),
        (30.0, FS_HZ),
        (40.0, 1000.0),
    )
]


def force_like(rng: np.random.Generator, n: int) -> np.ndarray:
    """A biased, periodic, noisy force-like signal in N, with a ramp."""
    t = np.arange(n) / FS_HZ
    return (
        8.0
        + 3.0 * np.sin(2 * np.pi * 0.15 * t)
        + 0.5 * np.sin(2 * np.pi * 9.0 * t)
        + 0.02 * np.maximum(t - 10.0, 0.0) ** 2
        + rng.normal(0.0, 0.4, n)
    )


@pytest.mark.parametrize(("order", "cutoff_hz", "fs_hz"), DESIGNS)
def test_sos_equals_scipy_butter(order: int, cutoff_hz: float, fs_hz: float) -> None:
    ours = ButterworthLowPass(order=order, cutoff_hz=cutoff_hz, sample_rate_hz=fs_hz).sos
    want = signal.butter(order, cutoff_hz, btype="low", fs=fs_hz, output="sos")
    assert ours.shape == want.shape == ((order + 1) // 2, 6)
    assert ours.dtype == np.float64
    # Relative per coefficient: the gain section's numerator is tiny at low cutoffs.
    np.testing.assert_allclose(ours, want, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(ours[0, :3], want[0, :3], rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("order", range(1, 17))
def test_every_order_matches_scipy(order: int) -> None:
    for cutoff_hz in (1.0, 7.0, 20.0):
        ours = ButterworthLowPass(order=order, cutoff_hz=cutoff_hz, sample_rate_hz=FS_HZ).sos
        want = signal.butter(order, cutoff_hz, btype="low", fs=FS_HZ, output="sos")
        np.testing.assert_allclose(ours, want, rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize(("order", "cutoff_hz", "fs_hz"), DESIGNS)
@pytest.mark.parametrize("seed", [0, 1])
def test_filter_equals_sosfilt(order: int, cutoff_hz: float, fs_hz: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = force_like(rng, 3000)
    sos = signal.butter(order, cutoff_hz, btype="low", fs=fs_hz, output="sos")
    want = signal.sosfilt(sos, x)
    lp = ButterworthLowPass(order=order, cutoff_hz=cutoff_hz, sample_rate_hz=fs_hz)
    got = lp.filter(x)
    scale = np.max(np.abs(x))
    np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-10 * scale)


@pytest.mark.parametrize(("order", "cutoff_hz"), [(1, 5.0), (2, 2.0), (4, 5.0), (5, 12.0)])
def test_per_sample_equals_batch_and_batch_continues_state(order: int, cutoff_hz: float) -> None:
    x = force_like(np.random.default_rng(42), 1000)
    lp = ButterworthLowPass(order=order, cutoff_hz=cutoff_hz, sample_rate_hz=FS_HZ)
    per_sample = np.array([lp.process(float(v)) for v in x])
    assert lp.samples_seen == len(x)
    lp.reset()
    assert lp.samples_seen == 0
    batch = lp.filter(x)
    np.testing.assert_array_equal(per_sample, batch)
    lp.reset()
    pieces = np.concatenate([lp.filter(x[:333]), lp.filter(x[333:700]), lp.filter(x[700:])])
    np.testing.assert_array_equal(per_sample, pieces)
    lp.reset()
    mixed = np.concatenate([lp.filter(x[:10]), [lp.process(float(v)) for v in x[10:20]], lp.filter(x[20:])])
    np.testing.assert_array_equal(per_sample, mixed)


def test_filter_accepts_lists_ints_and_strided_arrays() -> None:
    x = force_like(np.random.default_rng(3), 400)
    lp = ButterworthLowPass(order=4, cutoff_hz=5.0, sample_rate_hz=FS_HZ)
    want = lp.filter(x[::2])
    lp.reset()
    np.testing.assert_array_equal(lp.filter(x[::2].tolist()), want)
    lp.reset()
    np.testing.assert_array_equal(lp.filter(np.ascontiguousarray(x[::2])), want)
    lp.reset()
    ints = np.arange(50)
    sos = signal.butter(4, 5.0, fs=FS_HZ, output="sos")
    np.testing.assert_allclose(lp.filter(ints), signal.sosfilt(sos, ints), rtol=0, atol=1e-10 * 50)
    assert lp.filter(np.array([])).shape == (0,)


def test_steady_state_start_equals_sosfilt_zi() -> None:
    x = force_like(np.random.default_rng(5), 2000)
    sos = signal.butter(4, 5.0, fs=FS_HZ, output="sos")
    want, _ = signal.sosfilt(sos, x, zi=signal.sosfilt_zi(sos) * x[0])
    lp = ButterworthLowPass(order=4, cutoff_hz=5.0, sample_rate_hz=FS_HZ, steady_state_start=True)
    assert lp.steady_state_start
    np.testing.assert_allclose(lp.filter(x), want, rtol=0, atol=1e-10 * np.max(np.abs(x)))
    # reset() restarts from the steady state of the next first sample.
    lp.reset()
    assert lp.process(-4.0) == pytest.approx(-4.0, abs=1e-12)
    # A constant does not ring; with the default zero state it starts from zero.
    lp.reset()
    np.testing.assert_allclose(lp.filter(np.full(300, 12.5)), 12.5, rtol=1e-12)
    assert ButterworthLowPass(order=4, cutoff_hz=5.0, sample_rate_hz=FS_HZ).process(12.5) < 0.1


@pytest.mark.parametrize(("order", "cutoff_hz"), [(1, 5.0), (4, 5.0), (8, 20.0), (16, 1.0)])
def test_gain_is_one_at_dc_and_half_power_at_cutoff(order: int, cutoff_hz: float) -> None:
    lp = ButterworthLowPass(order=order, cutoff_hz=cutoff_hz, sample_rate_hz=FS_HZ)
    assert lp.gain_at_hz(0.0) == pytest.approx(1.0, abs=1e-9)
    assert lp.gain_at_hz(cutoff_hz) == pytest.approx(1 / math.sqrt(2), abs=1e-9)
    _, h = signal.sosfreqz(lp.sos, worN=[cutoff_hz / 2, cutoff_hz * 1.2], fs=FS_HZ)
    assert lp.gain_at_hz(cutoff_hz / 2) == pytest.approx(abs(h[0]), rel=1e-9)
    assert lp.gain_at_hz(cutoff_hz * 1.2) == pytest.approx(abs(h[1]), rel=1e-9)


def test_low_pass_properties_and_repr() -> None:
    lp = ButterworthLowPass(order=4, cutoff_hz=5.0, sample_rate_hz=FS_HZ)
    assert (lp.order, lp.cutoff_hz, lp.sample_rate_hz, lp.steady_state_start) == (
        4,
        5.0,
        FS_HZ,
        False,
    )
    assert repr(lp) == "ButterworthLowPass(order=4, cutoff_hz=5.0, sample_rate_hz=62.5)"
    sos = lp.sos
    sos[0, 0] = 123.0  # a copy: the filter is not changed
    assert lp.sos[0, 0] != 123.0
    assert type(lp).__module__ == "grains._grains"


@pytest.mark.parametrize(
    "kwargs",
    [
        {"order": 0, "cutoff_hz": 5.0, "sample_rate_hz": FS_HZ},
        {"order": -2, "cutoff_hz": 5.0, "sample_rate_hz": FS_HZ},
        {"order": 17, "cutoff_hz": 5.0, "sample_rate_hz": FS_HZ},
        {"order": 4, "cutoff_hz": 0.0, "sample_rate_hz": FS_HZ},
        {"order": 4, "cutoff_hz": -1.0, "sample_rate_hz": FS_HZ},
        {"order": 4, "cutoff_hz": FS_HZ / 2, "sample_rate_hz": FS_HZ},
        {"order": 4, "cutoff_hz": 50.0, "sample_rate_hz": FS_HZ},
        {"order": 4, "cutoff_hz": math.nan, "sample_rate_hz": FS_HZ},
        {"order": 4, "cutoff_hz": 5.0, "sample_rate_hz": 0.0},
        {"order": 4, "cutoff_hz": 5.0, "sample_rate_hz": math.inf},
    ],
)
def test_bad_design_raises(kwargs: dict[str, float]) -> None:
    with pytest.raises(InvalidInputError) as info:
        ButterworthLowPass(**kwargs)
    assert isinstance(info.value, GrainsError)
    assert isinstance(info.value, ValueError)


def test_nyquist_message_says_what_to_do() -> None:
    with pytest.raises(ValueError, match="Nyquist"):
        ButterworthLowPass(order=2, cutoff_hz=40.0, sample_rate_hz=FS_HZ)


def test_arguments_are_keyword_only() -> None:
    with pytest.raises(TypeError):
        ButterworthLowPass(4, 5.0, FS_HZ)  # type: ignore[misc]
    with pytest.raises(TypeError):
        Zeroing(10)  # type: ignore[misc]


def test_non_finite_samples_raise_and_keep_state() -> None:
    x = force_like(np.random.default_rng(9), 200)
    lp = ButterworthLowPass(order=4, cutoff_hz=5.0, sample_rate_hz=FS_HZ)
    ref = ButterworthLowPass(order=4, cutoff_hz=5.0, sample_rate_hz=FS_HZ)
    lp.filter(x[:50])
    ref.filter(x[:50])
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match="non-finite"):
            lp.process(bad)
        y = x[50:].copy()
        y[17] = bad
        with pytest.raises(GrainsError, match="index 17"):
            lp.filter(y)
    np.testing.assert_array_equal(lp.filter(x[50:]), ref.filter(x[50:]))


def test_filter_rejects_2d_input() -> None:
    lp = ButterworthLowPass(order=2, cutoff_hz=5.0, sample_rate_hz=FS_HZ)
    with pytest.raises(InvalidInputError, match="1-D"):
        lp.filter(np.zeros((3, 2)))


def test_zeroing_averages_still_period_then_subtracts() -> None:
    rng = np.random.default_rng(7)
    fx = 3.0 + rng.normal(0, 0.1, 100)
    fy = -1.5 + rng.normal(0, 0.1, 100)
    zero = Zeroing(n_still=20)
    assert zero.offset is None and not zero.is_ready and zero.remaining_still == 20
    out = [zero.push(float(a), float(b)) for a, b in zip(fx, fy, strict=True)]
    assert all(o is None for o in out[:20])
    assert zero.is_ready and zero.remaining_still == 0
    off = zero.offset
    assert off == pytest.approx((fx[:20].mean(), fy[:20].mean()), rel=1e-14)
    got = np.array(out[20:])
    np.testing.assert_allclose(got[:, 0], fx[20:] - off[0], rtol=0, atol=1e-14)
    np.testing.assert_allclose(got[:, 1], fy[20:] - off[1], rtol=0, atol=1e-14)
    zero.reset()
    assert zero.offset is None
    assert zero.push(1.0, 2.0) is None
    assert repr(zero) == "Zeroing(n_still=20)" and zero.n_still == 20


def test_zeroing_single_still_sample_and_bad_input() -> None:
    zero = Zeroing(n_still=1)
    assert zero.push(2.0, 4.0) is None
    assert zero.push(3.0, 3.0) == (1.0, -1.0)
    for n in (0, -3):
        with pytest.raises(InvalidInputError, match="n_still"):
            Zeroing(n_still=n)
    # A NaN during the still period is refused and does not poison the offset.
    zero = Zeroing(n_still=2)
    zero.push(1.0, 1.0)
    with pytest.raises(ValueError, match="non-finite"):
        zero.push(math.nan, 0.0)
    zero.push(3.0, 5.0)
    assert zero.offset == (2.0, 3.0)


def test_pipeline_zero_then_low_pass_equals_scipy() -> None:
    rng = np.random.default_rng(11)
    fx, fy = force_like(rng, 1500), -0.5 * force_like(rng, 1500)
    n_still = 125
    zero = Zeroing(n_still=n_still)
    lps = [ButterworthLowPass(order=4, cutoff_hz=5.0, sample_rate_hz=FS_HZ) for _ in range(2)]
    out = []
    for a, b in zip(fx, fy, strict=True):
        z = zero.push(float(a), float(b))
        if z is not None:
            out.append((lps[0].process(z[0]), lps[1].process(z[1])))
    got = np.array(out)
    sos = signal.butter(4, 5.0, fs=FS_HZ, output="sos")
    for c, f in enumerate((fx, fy)):
        want = signal.sosfilt(sos, f[n_still:] - f[:n_still].mean())
        np.testing.assert_allclose(got[:, c], want, rtol=0, atol=1e-10 * np.max(np.abs(f)))
