"""The rise-timing rule is the same for simulations and recordings, and observing a path
samples it at the lab's rate with the stated noise."""

import numpy as np
import pytest

from comtraj import TrajectoryError, observe, rise_duration, rise_window


def _smooth(t, t0, t1):
    s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return 3 * s ** 2 - 2 * s ** 3


def _rise(t, t0, t1, lean=0.0):
    """Height 0.6 -> 1.0 m over [t0, t1]; with ``lean``, the COM first moves forward by that
    much over the first 0.4 s before it rises."""
    x = lean * _smooth(t, t0 - 0.4, t0) if lean else np.zeros_like(t)
    return x, 0.6 + 0.4 * _smooth(t, t0, t1)


def test_rise_window_finds_the_crossings_of_a_known_rise():
    t = np.linspace(0.0, 2.0, 2001)
    onset, end = rise_window(t, *_rise(t, 0.0, 2.0))
    # smoothstep 3s^2 - 2s^3 = 0.05 at s = 0.1354, = 0.95 at s = 0.8646
    assert onset == pytest.approx(2 * 0.13535, abs=1e-3)
    assert end == pytest.approx(2 * 0.86465, abs=1e-3)


def test_the_onset_is_the_first_movement_in_any_direction():
    """A forward lean before the height rises starts the movement: 5 % of the 0.4 m rise is
    2 cm, reached by a 0.2 m lean at smoothstep 0.1, i.e. at 0.1958 of its 0.4 s."""
    t = np.linspace(0.0, 3.0, 3001)
    onset, end = rise_window(t, *_rise(t, 0.5, 2.5, lean=0.2))
    assert onset == pytest.approx(0.1 + 0.4 * 0.1958, abs=2e-3)
    assert end == pytest.approx(0.5 + 2 * 0.86465, abs=1e-3)


def test_quiet_standing_before_and_after_changes_nothing():
    t = np.linspace(0.0, 2.0, 201)
    bare = rise_duration(t, *_rise(t, 0.0, 2.0))
    padded_t = np.linspace(-1.0, 4.0, 501)  # 1 s still before, 2 s standing after
    padded = rise_duration(padded_t, *_rise(padded_t, 0.0, 2.0))
    assert padded == pytest.approx(bare, abs=0.01)
    assert rise_duration(t, *_rise(t, 0.0, 1.0)) < 0.55 * bare  # a faster rise is shorter


def test_rise_timing_rejects_unusable_input():
    t = np.linspace(0, 1, 10)
    with pytest.raises(TrajectoryError, match="never rises"):
        rise_window(t, np.zeros(10), np.full(10, 0.7))
    with pytest.raises(TrajectoryError, match="time must increase"):
        rise_window(t[::-1], np.zeros(10), np.linspace(0, 1, 10))


def test_observe_samples_at_the_rate_with_the_stated_noise():
    t = np.linspace(0.0, 1.5, 76)  # 50 Hz
    com = np.column_stack([0.1 * t, _rise(t, 0.0, 1.5)[1]])
    ts, clean = observe(t, com, 100.0, 0.0, np.random.default_rng(0))
    assert ts.size == 151 and np.allclose(np.diff(ts), 0.01)
    np.testing.assert_allclose(clean[::2], com, atol=1e-12)  # the spline passes the samples
    _, noisy = observe(t, com, 100.0, 0.002, np.random.default_rng(1))
    assert np.std(noisy - clean) == pytest.approx(0.002, rel=0.15)
