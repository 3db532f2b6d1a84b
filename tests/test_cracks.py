"""Crack analysis on synthetic damage fields with known answers."""

import numpy as np
import pytest

import pdfrac_jax as pf

H = 1e-3
NX, NY = 120, 60
X = (np.arange(NX) + 0.5) * H
Y = (np.arange(NY) + 0.5) * H


def _line(d, c0, c1, row0, slope, value=0.45):
    """Two rows of damage (like the nodes either side of a crack) from column c0 to c1."""
    for c in range(c0, c1 + 1):
        r = int(round(row0 + slope * (c - c0)))
        d[c, r] = d[c, r + 1] = value
    return d


def straight(tip_col):
    return _line(np.zeros((NX, NY)), 0, tip_col, 29, 0.0)


def y_shape(split_col, tip_col):
    d = _line(np.zeros((NX, NY)), 0, split_col, 29, 0.0)
    _line(d, split_col, tip_col, 29, 1.0)
    _line(d, split_col, tip_col, 29, -1.0)
    return d


def test_straight_crack_path_tip_and_length():
    d = straight(70)
    d[100, 10] = 0.9  # an isolated damaged node is noise, not a crack
    paths = pf.analysis.trace_crack_paths(d, X, Y)
    assert len(paths) == 1
    tips = pf.analysis.crack_tips(paths)
    np.testing.assert_allclose(tips, [[X[70], 0.5 * (Y[29] + Y[30])]])
    assert pf.analysis.crack_length(paths) == pytest.approx(X[70] - X[0])
    assert pf.analysis.crack_length(paths, start_x=X[20]) == pytest.approx(X[70] - X[20])


def test_y_shape_has_two_tips_and_a_branch_point():
    d = y_shape(50, 75)
    paths = pf.analysis.trace_crack_paths(d, X, Y)
    tips = pf.analysis.crack_tips(paths)
    assert len(tips) == 2
    np.testing.assert_allclose(tips[:, 0], [X[75], X[75]])
    np.testing.assert_allclose(tips[:, 1], [Y[29 - 25] + 0.5 * H, Y[29 + 25] + 0.5 * H], atol=H)
    roots = [p for p in paths if p.parent < 0]
    assert len(roots) == 1 and roots[0].points[-1][0] == pytest.approx(X[50], abs=1.5 * H)
    expected = (X[50] - X[0]) + 2 * np.hypot(25 * H, 25 * H)
    assert pf.analysis.crack_length(paths) == pytest.approx(expected, rel=0.03)


def test_tip_speed_and_branching_time_from_a_growing_y():
    times = np.arange(40) * 1e-6
    frames = []
    for i in range(40):
        tip = 10 + 2 * i  # two columns per microsecond: 2000 m/s along x
        frames.append(straight(tip) if tip <= 60 else y_shape(60, tip))
    hist = pf.analysis.crack_history(frames, times, X, Y, start_x=X[5], speed_window=5)
    # Branching when the tip passes column 60 (frame 25) and the branches are long enough.
    assert hist.branching_time is not None
    assert 25e-6 <= hist.branching_time <= 27e-6
    assert hist.branching_point[0] == pytest.approx(X[60], abs=2 * H)
    # Before branching the tip moves at 2000 m/s; after, each branch at 2000 sqrt(2) m/s.
    np.testing.assert_allclose(hist.tip_speed[5:20, 0], 2000.0, rtol=1e-6)
    late = hist.tip_speed[30:37]
    np.testing.assert_allclose(late, 2000.0 * np.sqrt(2), rtol=1e-6)
    assert np.all(np.isfinite(hist.tip_x[-1])) and hist.tip_x.shape[1] == 2
    assert hist.length[10] == pytest.approx(X[30] - X[5])


def test_no_crack_gives_no_tips():
    hist = pf.analysis.crack_history(
        [np.zeros((NX, NY))] * 3, np.arange(3) * 1e-6, X, Y, start_x=0.0
    )
    assert hist.branching_time is None and np.all(np.isnan(hist.tip_x))
    assert np.all(hist.length == 0)


def test_griffith_ratio_and_energy_density_peak():
    assert pf.analysis.griffith_ratio(135.0 * 0.5, 135.0, 0.5) == pytest.approx(1.0)
    d = straight(70)
    W = np.zeros((NX, NY))
    W[75, 30] = 5.0  # ahead of the tip, intact
    W[50, 29] = 9.0  # larger, but on the crack: excluded
    (px, py), dist, ahead = pf.analysis.energy_density_peak(
        W, d, X, Y, pf.analysis.crack_tips(pf.analysis.trace_crack_paths(d, X, Y))
    )
    assert (px, py) == (pytest.approx(X[75]), pytest.approx(Y[30]))
    assert ahead and dist == pytest.approx(np.hypot(5 * H, 0.5 * H))
