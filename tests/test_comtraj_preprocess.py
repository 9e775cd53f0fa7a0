"""Section 5.5 preprocessing, area and equation-15 similarity."""

import numpy as np
import pytest

from comtraj import (
    ComTrajectory,
    TrajectoryError,
    area,
    mean_trajectory,
    monotone_subsequence,
    normalise,
    pairwise_similarity,
    resample_many,
    resample_x_of_y,
    select_top_k,
    similarity,
)


def _raw(n=200, lean=0.12, rise=0.45, x0=0.03, y0=0.55):
    s = np.linspace(0.0, 1.0, n)
    y = y0 + rise * (3 * s**2 - 2 * s**3)
    x = x0 + lean * np.sin(np.pi * (y - y0) / rise)
    return x, y


def _transform(x, y, angle, scale, shift):
    c, s = np.cos(angle), np.sin(angle)
    return scale * (c * x - s * y) + shift[0], scale * (s * x + c * y) + shift[1]


def test_normalise_maps_start_and_end():
    x, y = _raw()
    xn, yn = normalise(*_transform(x, y, 0.3, 2.0, (1.0, -4.0)))
    assert (xn[0], yn[0]) == (0.0, 0.0)
    assert (xn[-1], yn[-1]) == (0.0, 1.0)


def test_resample_endpoints_and_shape():
    x, y = _raw()
    r = resample_x_of_y((x, y), 60)
    assert r.shape == (60,)
    assert r[0] == 0.0 and r[-1] == 0.0
    # lean 0.12 m over a 0.45 m rise: peak near 0.12/0.45 at mid height
    assert r.max() == pytest.approx(0.12 / 0.45, rel=0.02)
    assert np.argmax(r) in (29, 30)


@pytest.mark.parametrize("angle,scale,shift", [(0.0, 1.0, (5, 5)), (1.1, 1.0, (0, 0)),
                                               (-2.5, 0.01, (3, -1)), (0.4, 1000.0, (-2, 7))])
def test_resample_invariant_to_similarity_transforms(angle, scale, shift):
    x, y = _raw()
    ref = resample_x_of_y((x, y))
    got = resample_x_of_y(_transform(x, y, angle, scale, shift))
    np.testing.assert_allclose(got, ref, atol=1e-9)


def test_reflection_changes_sign_of_lean():
    x, y = _raw()
    np.testing.assert_allclose(resample_x_of_y((-x, y)), -resample_x_of_y((x, y)), atol=1e-12)
    assert resample_x_of_y((x, y)).max() > 0.2


def test_dip_and_overshoot_give_monotone_result_without_crash():
    s = np.linspace(0, 1, 300)
    y = 1.1 * s - 0.05 * np.sin(6 * np.pi * s)  # dips, overshoots above the end height...
    y[-40:] = np.linspace(y[-41], 1.0, 40)  # ...and settles back to 1.0
    y[:10] = np.linspace(0.0, -0.02, 10)  # starts by going down
    x = 0.2 * np.sin(np.pi * np.clip(s, 0, 1))
    xn, yn = normalise(x, y)
    idx = monotone_subsequence(yn)
    assert idx[0] == 0 and idx[-1] == len(y) - 1
    assert np.all(np.diff(yn[idx]) > 0)
    assert yn[idx].min() == 0.0 and yn[idx].max() == 1.0
    r = resample_x_of_y((x, y))
    assert np.all(np.isfinite(r)) and r[0] == 0 and r[-1] == 0


def test_never_monotone_interior_degrades_to_line():
    y = np.array([0.0, -0.1, -0.2, -0.1, 1.0])
    x = np.array([0.0, 0.1, 0.2, 0.1, 0.0])
    np.testing.assert_array_equal(resample_x_of_y((x, y), 10), np.zeros(10))


def test_near_duplicate_heights_do_not_blow_up():
    x, y = _raw(400)
    y = np.round(y, 3)  # plateaus of equal y with different x
    r = resample_x_of_y((x, y))
    assert np.abs(r).max() < 0.4


def test_coincident_endpoints_raise():
    with pytest.raises(TrajectoryError):
        normalise(np.array([0.0, 1.0, 0.0]), np.array([0.0, 1.0, 0.0]))


def test_accepts_com_trajectory_and_batch():
    x, y = _raw()
    t = ComTrajectory(np.arange(x.size) * 0.01, x, y, source="mem")
    np.testing.assert_array_equal(resample_x_of_y(t), resample_x_of_y((x, y)))
    b = resample_many([t, (x, y)], 30)
    assert b.shape == (2, 30)
    np.testing.assert_allclose(mean_trajectory(b), b[0])


def test_area_of_known_shapes():
    yy = np.linspace(0, 1, 2001)
    # half circle of radius 0.5 centred on (0, 0.5): area pi/8
    circle = np.sqrt(np.clip(0.25 - (yy - 0.5) ** 2, 0, None))
    assert area(circle) == pytest.approx(np.pi / 8, rel=1e-3)
    # sine bump a*sin(pi y): area 2a/pi; via the full pipeline at 60 points
    a = 0.3
    r = resample_x_of_y((a * np.sin(np.pi * yy), yy), 60)
    assert area(r) == pytest.approx(2 * a / np.pi, rel=1e-3)
    # signed vs absolute on a curve crossing the axis
    s = np.sin(2 * np.pi * yy)
    assert area(s) == pytest.approx(0.0, abs=1e-9)
    assert area(s, absolute=True) == pytest.approx(2 / np.pi, rel=1e-3)
    both = area(np.stack([circle, -circle]))
    np.testing.assert_allclose(both, [np.pi / 8, -np.pi / 8], rtol=1e-3)


def test_similarity_is_equation_15():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=60), rng.normal(size=60)
    assert similarity(a, b) == pytest.approx(sum(abs(ai - bi) for ai, bi in zip(a, b)))
    assert similarity(a, a) == 0.0
    A, B = rng.normal(size=(7, 60)), rng.normal(size=(3, 60))
    D = pairwise_similarity(A, B, chunk=2)
    for i in range(7):
        for j in range(3):
            assert D[i, j] == pytest.approx(np.abs(A[i] - B[j]).sum())
    np.testing.assert_allclose(pairwise_similarity(A, B, reduction="mean"), D / 60)


def test_select_top_k():
    r = np.array([1.0, 5.0, np.nan, 3.0, 5.0, -1.0])
    np.testing.assert_array_equal(select_top_k(r, 3), [1, 4, 3])
    np.testing.assert_array_equal(select_top_k(r, 10), [1, 4, 3, 0, 5])
    assert select_top_k(r, 0).size == 0
