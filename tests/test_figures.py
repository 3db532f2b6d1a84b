"""Figures and read-outs from a run file (matplotlib)."""

import os

import numpy as np
import pytest

import pdfrac_jax as pf
from pdfrac_jax.analysis import rayleigh_speed, read_run, summary_lines, write_figures

pytest.importorskip("matplotlib")


def test_rayleigh_speed_closed_form():
    # c_p^2 = 3 c_s^2 (bond-based 2D): xi^2 = 2 - 2/sqrt(3) exactly.
    assert rayleigh_speed(np.sqrt(3.0), 1.0) == pytest.approx(np.sqrt(2 - 2 / np.sqrt(3)))
    assert rayleigh_speed(5762.0, 3326.0) == pytest.approx(3058.0, abs=1.0)


def test_figures_from_a_small_run(tmp_path):
    scene = pf.load_scene("small")
    path = tmp_path / "small.h5"
    pf.run_scene(scene, str(path))
    run = read_run(str(path))
    memory = pf.run_scene(scene)
    np.testing.assert_allclose(run.fields["damage"], memory.fields["damage"])
    np.testing.assert_allclose(run.fields["u"], memory.fields["u"])
    result = write_figures(str(path), str(tmp_path / "figs"), contour_times=(50e-6, 100e-6))
    # dt divides the 10 us save period, so frames land on 50 and 100 us exactly; the u_y
    # figures at 450 and 700 us lie beyond the 100 us run and are skipped, not faked.
    assert set(result["written"]) == {
        "crack_path.png",
        "energies.png",
        "tips.png",
        "W_contours_50us.png",
        "W_contours_100us.png",
        "Z_contours_50us.png",
        "Z_contours_100us.png",
    }
    assert sorted(os.listdir(tmp_path / "figs")) == sorted(result["written"])
    assert [s.split(":")[0] for s in result["skipped"]] == ["u at 450 us", "u at 700 us"]
    again = write_figures(str(path), str(tmp_path / "f2"), contour_times=(50e-6, 50.1e-6))
    assert [n for n in again["written"] if n.startswith("W_")] == ["W_contours_50us.png"]
    for name in result["written"]:
        assert (tmp_path / "figs" / name).stat().st_size > 5000
    lines = summary_lines(result)
    assert lines[0].startswith("branching:") and any("W peak" in s for s in lines)
    assert len(result["peaks"]) == len(run.field_times["W"]) - 1  # t = 0 has no W


def test_cli_figures(tmp_path, capsys):
    from pdfrac_jax.cli import main

    d = pf.load_scene("small").to_dict()
    d["time"]["end"] = 20e-6
    toml = tmp_path / "s.toml"
    toml.write_text(pf.Scene.from_dict(d).to_toml())
    h5 = tmp_path / "s.h5"
    assert main(["run", str(toml), "-o", str(h5), "-q", "--compile-cache", "off"]) == 0
    assert main(["figures", str(h5), "-o", str(tmp_path / "f"), "--times", "10e-6,20e-6"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert (tmp_path / "f" / "crack_path.png").exists()
