"""3D crack read-outs against a crack drawn by hand, and `pdfrac figures` of a 3D run."""

import os
import subprocess
import sys

import numpy as np
import pytest

import pdfrac_jax as pf
from pdfrac_jax.analysis import crack_history_3d, crack_normal_axis, parse_slice

H = 1e-3
X = (np.arange(60) + 0.5) * H
Y = (np.arange(30) + 0.5) * H
Z = (np.arange(12) + 0.5) * H


def _through_crack(front, normal_axis=1):
    """Damage 1 on the two node layers beside the plane y = 15 mm (or z = 6 mm), for
    x below front[k] in layer k; the notch runs to x = 10 mm."""
    d = np.zeros((len(X), len(Y), len(Z)))
    for k, a in enumerate(front):
        behind = X < a
        if normal_axis == 1:
            d[behind, 14:16, k] = 1.0
        else:
            d[behind, k % len(Y), 5:7] = 1.0
    return d


def test_area_front_and_speed_of_a_crack_drawn_by_hand():
    times = np.arange(8) * 1e-6
    speed = 1000.0  # m/s: a node a frame
    tunnel = 0.002 * np.cos(np.pi * (Z - Z.mean()) / (Z[-1] - Z[0]))  # the centre leads
    frames = [_through_crack(0.010 + speed * t + tunnel) for t in times]
    hist = crack_history_3d(np.asarray(frames), times, (X, Y, Z), start_x=0.010)
    assert hist.normal_axis == 1 and hist.layer_axis == 2
    # Each layer's grown length is the front's advance to the grid (the last node behind
    # the front); the area sums it times h.
    last_node = np.asarray([[X[X < 0.010 + speed * t + s].max() for s in tunnel] for t in times])
    grown = last_node > 0.010
    np.testing.assert_allclose(hist.front, np.where(grown, last_node, np.nan), atol=1e-12)
    expected_area = H * np.sum(np.where(grown, last_node - 0.010, 0.0), axis=1)
    np.testing.assert_allclose(hist.area, expected_area, rtol=1e-9)
    assert np.nanmean(hist.front_speed) == pytest.approx(speed, rel=0.1)
    assert hist.branching_time is None and not hist.branched.any()


def test_a_branched_section_and_the_normal_axis():
    d = _through_crack(np.full(len(Z), 0.03))
    for k in range(len(Z)):  # two branches from x = 30 mm, at +-45 degrees
        for i in range(30, 40):
            d[i, 15 + (i - 29), k] = d[i, 14 - (i - 29), k] = 1.0
    frames = np.stack([_through_crack(np.full(len(Z), 0.02)), d, d])
    hist = crack_history_3d(frames, np.arange(3) * 1e-6, (X, Y, Z), start_x=0.010)
    assert hist.branching_time == pytest.approx(1e-6) and hist.branched[-1] == len(Z)
    # Branches at 45 degrees count by their length: 2 x 10 sqrt(2) nodes beyond the split.
    grown = 0.020 + 2 * 0.010 * np.sqrt(2)
    assert hist.area[-1] == pytest.approx(grown * len(Z) * H, rel=0.1)
    assert crack_normal_axis(_through_crack(np.full(len(Z), 0.05), normal_axis=2)) == 2
    assert crack_normal_axis(d) == 1


def test_slices_are_parsed_or_refused():
    assert parse_slice("z=0.01") == (2, 0.01)
    assert parse_slice(" X = 2e-3") == (0, 0.002)
    with pytest.raises(ValueError, match="give an axis and a coordinate"):
        parse_slice("w=1")


@pytest.mark.slow  # verification tier (35 s of the default run)
def test_pdfrac_figures_of_a_3d_run(tmp_path):
    pytest.importorskip("matplotlib")
    scene = pf.load_scene("notched_block").to_dict()
    scene["grid"]["horizon"] = 2 * scene["grid"]["spacing"]  # m = 2: quick to compile
    scene["time"]["end"] = 60e-6
    path = tmp_path / "block.toml"
    path.write_text(pf.Scene.from_dict(scene).to_toml())
    run = tmp_path / "block.h5"
    cli = [sys.executable, "-m", "pdfrac_jax"]
    subprocess.run([*cli, "run", str(path), "-q", "-o", str(run)], check=True)
    done = subprocess.run(
        [*cli, "figures", str(run), "-o", str(tmp_path / "figs"), "--slice", "x=0.06"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert sorted(os.listdir(tmp_path / "figs")) == [
        "crack_front.png",
        "crack_surface.png",
        "damage_x_59.0mm.png",
        "energies.png",
    ]
    assert "crack faces normal to y; sections across z" in done.stdout
    assert "Griffith ratio F / (Gc A)" in done.stdout
    bad = subprocess.run(
        [*cli, "figures", str(run), "--slice", "q=1"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "give an axis and a coordinate" in bad.stderr
