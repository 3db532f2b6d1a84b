"""What accuracy costs: presets, the wave errors of a lattice, the study's variants."""

import pathlib
import subprocess
import sys

import numpy as np
import pytest

import pdfrac_jax as pf
from pdfrac_jax.scene import PRESETS, apply_preset, load_scene
from pdfrac_jax.study import VARIANTS, wave_errors


def test_presets_scale_the_grid_and_a_given_dt():
    paper = load_scene("paper_branching")
    fast = apply_preset(paper, "fast")
    assert fast.grid.spacing == 2 * paper.grid.spacing
    assert fast.grid.horizon == 2 * paper.grid.horizon and fast.time.dt == 2 * paper.time.dt
    accurate = apply_preset(paper, "accurate")
    assert accurate.grid.spacing == 0.5 * paper.grid.spacing and accurate.time.dt == 2.5e-7
    assert apply_preset(paper, "default") == paper
    assert set(PRESETS) == {"fast", "default", "accurate"}
    with pytest.raises(pf.SceneError, match="Did you mean 'fast'"):
        apply_preset(paper, "fsat")


def test_a_preset_in_the_scene_toml_is_applied_at_build():
    d = load_scene("small").to_dict()
    d["preset"] = "fast"
    d["time"]["end"] = 10e-6
    scene = pf.Scene.from_toml(pf.Scene.from_dict(d).to_toml())
    setup = scene.build()
    assert setup.simulation.lattice.shape == (50, 25)  # 0.2 x 0.1 m at 4 mm
    assert setup.scene.preset == "" and setup.scene.grid.spacing == 0.004  # as it ran
    with pytest.raises(pf.SceneError, match="preset = 'slow' is not one of"):
        pf.Scene.from_dict({**d, "preset": "slow"})


def test_command_line_preset(tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "pdfrac_jax",
            "run",
            "small",
            "--preset",
            "fast",
            "-o",
            "f.h5",
            "-q",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    run = pf.read_run(str(tmp_path / "f.h5"))
    assert len(run.x) == 50 and pf.Scene.from_toml(run.scene_toml).grid.spacing == 0.004


@pytest.mark.slow  # verification tier (18 s of the default run)
def test_wave_errors_depend_on_m_only_and_shrink_with_it():
    errors = {}  # the suite runs with 64-bit JAX (conftest)
    for h, m in ((4e-3, 3), (2e-3, 3), (3e-3, 2), (1.5e-3, 4)):
        d = load_scene("small").to_dict()
        d["grid"] = {"spacing": h, "horizon": m * h}
        d["precision"] = "float64"
        d["time"] = {"end": 1e-5}
        setup = pf.Scene.from_dict(d).build()
        mu, rho = 27e9, 2440.0
        errors[(h, m)] = wave_errors(
            setup.simulation.model,
            setup.simulation.lattice,
            np.sqrt(3 * mu / rho),
            np.sqrt(mu / rho),
        )
    a, b = errors[(4e-3, 3)], errors[(2e-3, 3)]
    assert a["c_s_error"] == pytest.approx(b["c_s_error"], abs=1e-12)  # scale-free at fixed m
    assert a["dispersion_2eps_s"] == pytest.approx(b["dispersion_2eps_s"], abs=1e-12)
    s2, s3, s4 = (abs(errors[k]["c_s_error"]) for k in ((3e-3, 2), (2e-3, 3), (1.5e-3, 4)))
    assert s2 > s3 > s4 and s3 == pytest.approx(0.0372, abs=1e-3)
    assert abs(errors[(1.5e-3, 4)]["dispersion_2eps_s"]) < abs(b["dispersion_2eps_s"])


def test_every_variant_builds_a_valid_scene():
    knobs = {v.knob for v in VARIANTS}
    assert {
        "h (m = 3)",
        "m (eps = 6 mm)",
        "dt / limit",
        "precision",
        "influence",
        "break ratio",
        "output cadence",
    } <= knobs
    for v in VARIANTS:
        scene = v.scene(0.3e9)
        assert scene.load[0].force[1] == 0.3e9 and scene.load[1].force[1] == -0.3e9
        assert scene.grid.horizon == pytest.approx(v.ratio * v.spacing)


@pytest.mark.slow
def test_quick_study_runs(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "pdfrac_jax", "study", "accuracy", "--quick", "-o", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "accuracy.csv").exists()
    assert "branch" in out.stdout


def test_convergence_orders_are_fitted_slopes():
    from pdfrac_jax.study import convergence_orders

    nan = float("nan")

    def row(knob, label, c_s, branching, tip):
        return dict(
            knob=knob,
            label=label,
            c_s_error=c_s,
            c_p_error=c_s / 2,
            dispersion_2eps_s=c_s,
            branching_error=branching,
            tip_rms=tip,
        )

    rows = [
        row("baseline", "h = 2 mm", 0.3 / 3**2, 4e-6, 1e-3),
        row("m (eps = 6 mm)", "m = 2 (h = 3 mm)", 0.3 / 2**2, nan, nan),
        row("m (eps = 6 mm)", "m = 4 (h = 1.5 mm)", 0.3 / 4**2, nan, nan),
        row("h (m = 3)", "h = 4 mm", 0.3 / 9, 16e-6, 2e-3),
    ]
    lines = convergence_orders(rows)
    assert "c_s_error: |error| ~ m^-2.00 (3 points)" in lines[0]
    assert any("vs the reference h = 1 mm" in x and "branching_error" in x for x in lines)
    assert any("branching_error: |error| ~ h^2.00 (2 points)" in x for x in lines)
    assert any("tip_rms: |error| ~ h^1.00" in x for x in lines)
    # The quick study's reference is h = 2 mm (float64, half the dt): no order in h.
    from pdfrac_jax.study import QUICK_REFERENCE

    quick = convergence_orders(rows, reference=QUICK_REFERENCE)
    assert not any("~ h^" in x for x in quick)
    assert any(x.startswith("no order in h: the reference (h = 2 mm, dt = 0.5") for x in quick)


def test_the_accuracy_figure_redraws_from_the_studys_table(tmp_path):
    pytest.importorskip("matplotlib")
    from pdfrac_jax.study import plot_accuracy, read_rows

    root = pathlib.Path(__file__).resolve().parents[1]
    rows = read_rows(str(root / "docs" / "accuracy.csv"))
    assert rows and isinstance(rows[0]["label"], str) and rows[0]["wall_s"] > 0
    plot_accuracy(rows, str(tmp_path / "accuracy.png"))
    from matplotlib.image import imread

    image = imread(tmp_path / "accuracy.png")
    assert image.shape[1] > 1000 and image[..., :3].std() > 0.05
