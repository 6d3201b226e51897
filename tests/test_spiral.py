"""SpiralTrajectory: the paper's Table 1 periods and the sampled stream."""

from __future__ import annotations

import numpy as np
import pytest

import grains

TABLE_1 = [(0.2, 439), (0.3, 293), (0.4, 220), (0.5, 176), (0.6, 146), (0.7, 125)]


@pytest.mark.parametrize(("mv", "period"), TABLE_1)
def test_periods_match_table_1_within_one_sample(mv, period):
    s = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=mv)
    assert abs(s.period_samples - period) <= 1.0
    # eq:T_equation with the documented l_p.
    assert s.period_samples == pytest.approx(s.loop_length_m / (0.08968 * mv) * 62.5, rel=1e-14)


def test_loop_length_is_the_limit_of_the_chord_sum():
    s = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.2)
    chords = [s.discrete_loop_length_m(h) for h in (20, 100, 1000, 100_000)]
    assert all(a < b for a, b in zip(chords, chords[1:], strict=False))
    assert chords[-1] == pytest.approx(s.loop_length_m, rel=1e-9)
    assert s.loop_length_m == pytest.approx(0.125863, abs=2e-6)


def test_waypoints_written_out_from_eq_path_xi():
    s = grains.SpiralTrajectory(circle_radius_m=0.03, advance_m=0.015, speed_fraction=0.5)
    xs, xe = np.array([0.4, 0.1]), np.array([0.1, 0.3])
    h = 24
    wp = s.waypoints(xs, xe, h)
    u = xe - xs
    uh = u / np.linalg.norm(u)
    th_u = np.arctan2(u[1], u[0])
    th = np.arange(wp.shape[0] - 1) * 2 * np.pi / h
    expect = (
        xs
        + (0.03 + th[:, None] / (2 * np.pi) * 0.015) * uh
        + 0.03 * np.c_[np.cos(th_u + np.pi + th), np.sin(th_u + np.pi + th)]
    )
    np.testing.assert_allclose(wp[:-1], expect, atol=1e-14)
    assert wp.shape[1] == 2


def test_sample_positions_move_at_constant_speed():
    s = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.7)
    pos = s.sample_positions((0.05, 0.05), (0.05, 0.10))
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    ds = s.speed_m_s / s.sample_rate_hz
    assert np.all(step <= ds * (1 + 1e-12)) and np.all(step > ds * (1 - 1e-3))
    # 5 loops of the path: 5 l_p / ds samples.
    assert abs(len(pos) - 1 - 5 * s.loop_length_m / ds) <= 1
    np.testing.assert_allclose(pos[0], (0.05, 0.05))


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(circle_radius_m=0.0, advance_m=0.01, speed_fraction=0.2),
        dict(circle_radius_m=0.02, advance_m=-0.01, speed_fraction=0.2),
        dict(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.0),
        dict(circle_radius_m=0.02, advance_m=0.01, speed_fraction=1.2),
        dict(circle_radius_m=float("nan"), advance_m=0.01, speed_fraction=0.2),
    ],
)
def test_bad_spiral_arguments_raise_value_errors(kwargs):
    with pytest.raises(grains.GrainsError) as info:
        grains.SpiralTrajectory(**kwargs)
    assert isinstance(info.value, ValueError)


def test_bad_points_raise_value_errors():
    s = grains.SpiralTrajectory(circle_radius_m=0.02, advance_m=0.01, speed_fraction=0.2)
    with pytest.raises(ValueError, match="must differ"):
        s.sample_positions((0.1, 0.1), (0.1, 0.1))
    with pytest.raises(ValueError, match="point"):
        s.waypoints((0.1, 0.1, 0.2), (0.2, 0.1), 10)
    with pytest.raises(ValueError, match="finite"):
        s.waypoints((np.nan, 0.1), (0.2, 0.1), 10)
    with pytest.raises(grains.GrainsError):
        s.waypoints((0, 0), (1, 0), 2)
