"""The research scripts in examples/ run and print what they promise."""

import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _run(script, *args, timeout=300):
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), *args],
        check=True,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    return out.stdout


def test_custom_scene_example(tmp_path):
    out = _run("custom_scene.py", "--end", "30e-6", "--out", str(tmp_path / "hole.h5"))
    assert "(80, 40) nodes" in out
    residual = float(re.search(r"external work: ([0-9.e+-]+)", out).group(1))
    assert residual < 1e-2
    assert (tmp_path / "hole.h5").exists() and (tmp_path / "hole.xdmf").exists()


def test_parameter_study_example():
    out = _run("parameter_study.py", "--ratios", "2.5,3", "--end", "60e-6")
    rows = [line.split() for line in out.splitlines()[1:]]
    assert [float(r[0]) for r in rows] == [2.5, 3.0]
    damage = [float(r[2]) for r in rows]
    assert all(d > 0 for d in damage) and damage[0] != damage[1]


@pytest.mark.slow  # verification tier (22 s of the default run)
def test_gradient_example_matches_finite_differences():
    out = _run("gradient.py", "--steps", "40")
    match = re.search(r"autodiff ([0-9.e+-]+), central differences ([0-9.e+-]+)", out)
    grad, fd = (float(x) for x in match.groups())
    assert grad > 0 and abs(grad / fd - 1) < 1e-6


@pytest.mark.slow  # verification tier (18 s of the default run)
def test_branching_threshold_example_runs_its_sweeps(tmp_path):
    # 50 us of the paper plate: no crack grows yet, so nothing branches and nothing is refined.
    out = _run(
        "branching_threshold.py",
        "--end",
        "50e-6",
        "--members",
        "2",
        "--rounds",
        "2",
        "--out",
        str(tmp_path),
    )
    assert "round 0: 2 members" in out and "nothing to refine" in out
    table = (tmp_path / "branching_threshold.txt").read_text().splitlines()
    assert len(table) == 3 and "none" in table[1]
    assert (tmp_path / "branching_threshold_round0.h5").exists()
    assert (tmp_path / "branching_threshold_round0.csv").exists()


@pytest.mark.slow  # verification tier (44 s of the default run)
def test_tension_test_example_finds_the_lattice_modulus(tmp_path):
    out = _run("tension_test.py", "--transits", "8", "--out", str(tmp_path))
    error = float(re.search(r"error ([+-][0-9.]+)%", out).group(1))
    assert abs(error) < 1.0
    arrival, transit = (
        float(x)
        for x in re.search(r"grip: ([0-9.]+) us; P-wave transit .* ([0-9.]+) us", out).groups()
    )
    assert transit <= arrival < 1.2 * transit  # the wave's transit shows in the force record
    assert float(re.search(r"energy residual: max ([0-9.e+-]+)", out).group(1)) < 1e-5
    assert (tmp_path / "tension_test.png").exists()


@pytest.mark.slow  # verification tier (16 s of the default run)
def test_kalthoff_winkler_example_grows_cracks_at_a_steep_outward_angle(tmp_path):
    out = _run("kalthoff_winkler.py", "--spacing", "1e-3", "--out", str(tmp_path))
    angles = [float(a) for a in re.findall(r"crack at ([0-9.+-]+) deg", out)]
    assert len(angles) == 2 and all(40 < a < 80 for a in angles)
    assert abs(angles[0] - angles[1]) < 10  # the two notches mirror each other
    assert float(re.search(r"energy residual: max ([0-9.e+-]+)", out).group(1)) < 3e-3
    assert (tmp_path / "kalthoff_winkler.png").exists()


@pytest.mark.slow  # 180 steps of a 20 k-node 3D block (~25 s)
def test_kalthoff_winkler_example_in_3d_grows_the_same_cracks_through_the_thickness():
    out = _run("kalthoff_winkler.py", "--spacing", "2e-3", "--thickness", "9e-3")
    assert "(50, 100, 4) nodes" in out
    angles = [float(a) for a in re.findall(r"crack at ([0-9.+-]+) deg", out)]
    assert len(angles) == 2 and all(35 < a < 75 for a in angles)
    assert abs(angles[0] - angles[1]) < 10
    for low, high in re.findall(r"layers: ([0-9.+-]+) to ([0-9.+-]+) deg", out):
        assert float(high) - float(low) < 5  # a through-thickness crack: each layer alike
    assert float(re.search(r"energy residual: max ([0-9.e+-]+)", out).group(1)) < 1e-2


def test_glass_impact_example_keeps_its_energy_balance(tmp_path):
    out = _run("glass_impact.py", "--end", "60e-6", "--out", str(tmp_path))
    drift = float(re.search(r"max \|K \+ E \+ D - K\(0\)\| = ([0-9.e+-]+)", out).group(1))
    assert drift < 1e-2
    assert float(re.search(r"D / K\(0\) = ([0-9.]+)", out).group(1)) > 0.05  # it breaks


@pytest.mark.slow  # verification tier (66 s of the default run)
def test_penny_crack_example_opens_as_sneddon_says(tmp_path):
    out = _run("penny_crack.py", "--out", str(tmp_path))
    scale = float(re.search(r"profile scale: .* \(([+-][0-9.]+)%\)", out).group(1))
    radius = float(re.search(r"effective radius ([0-9.]+) mm for a = 6.00 mm", out).group(1))
    # A 24^3 block: the finite block opens the crack a few per cent more than Sneddon's
    # infinite body; the nonlocal crack reaches a fraction of a spacing past its cut.
    assert 2.0 < scale < 12.0 and 6.0 < radius < 6.5
    assert (tmp_path / "penny_crack.png").exists()


def _growth_rows(out):
    """The table rows of penny_growth.py: block, a, sigma_c, sigma_G, initiation, peak."""
    number = r"\s+([0-9.]+)"
    rows = re.findall(r"^(\d+)\^3" + 5 * number, out, re.M)
    return [tuple(float(x) for x in row) for row in rows]


def test_penny_growth_brackets_initiation_and_peak_below_griffith():
    out = _run("penny_growth.py", "--sizes", "12", "--tolerance", "0.02", timeout=600)
    ((nodes, a, sneddon, griffith, initiation, peak),) = _growth_rows(out)
    assert (nodes, a) == (12, 3.0)
    # a = 3 h is far below the cohesive length: the crack starts and runs below Griffith's,
    # the finite block's Griffith load below Sneddon's infinite body's.
    assert 0.4 * griffith < initiation <= peak < griffith < sneddon


@pytest.mark.slow  # two blocks, 24^3 and 32^3, loaded until the crack runs (~8 min)
def test_penny_growth_follows_griffith_slope_with_a_process_zone(tmp_path):
    out = _run("penny_growth.py", "--sizes", "24,32", "--out", str(tmp_path), timeout=1800)
    rows = _growth_rows(out)
    ratios = [peak / griffith for *_, griffith, _, peak in rows]
    assert 0.6 < ratios[0] < ratios[1] < 1.0  # nearer Griffith's as a grows against eps
    k = float(re.search(r"k / Griffith = ([0-9.]+)", out).group(1))
    assert abs(k - 1) < 0.1  # 1/sigma^2 against a: Griffith's slope
    assert (tmp_path / "penny_growth.png").exists()


@pytest.mark.slow  # the thin slab's step is slow (a 3-node minor axis; ~45 s)
def test_glass_slab_example_branches_near_the_plate():
    out = _run("glass_slab.py", "--spacing", "8e-3", "--layers", "3", "--end", "450e-6")
    times = [float(t) for t in re.findall(r"branching: ([0-9]+) us", out)]
    assert len(times) == 2 and abs(times[0] - times[1]) <= 60  # 2D plate, 3D slab
    assert "(120, 60, 3) nodes" in out
