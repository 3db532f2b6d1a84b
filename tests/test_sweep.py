"""Sweeps: members of a scene in vmapped batches, equal to their single runs; the sweep
file and summary; flagged members; refusals; the command line."""

import csv
import subprocess
import sys

import h5py
import numpy as np
import pytest

import pdfrac_jax as pf
from pdfrac_jax.scene import load_scene

VARY = {"load.0.force.1": [0.5e9, 0.6e9], "model.break_ratio": [2.5, 3.0]}


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep")
    sweep = pf.Sweep.from_scene(load_scene("small"), VARY)
    sol = pf.solve_sweep(sweep, output=str(folder / "sweep.h5"), keep_fields=True)
    return sweep, sol, folder


def test_members_are_their_single_runs_bit_for_bit(small_sweep):
    sweep, sol, _ = small_sweep
    assert sweep.n_members == 4 and sol.status == ["completed"] * 4
    # Only the varied arrays carry a member axis: the top load and the break ratio.
    varied = [x.shape for x in pf_leaves(sweep.varied)]
    assert sorted(varied) == [(4,), (4, 2, 100, 50)]
    for i in range(4):
        one = pf.solve(sweep.member_setup(i))
        assert np.array_equal(sol.fields["u"][i], one.fields["u"])
        assert np.array_equal(np.asarray(sol.fields["damage"][i] > 0), one.fields["damage"] > 0)
        # Energies are float32 sums over the grid, reduced in another order under vmap.
        scale = max(float(np.max(np.abs(v))) for v in one.energies.values())
        for key, values in one.energies.items():
            np.testing.assert_allclose(sol.energies[key][i], values, rtol=1e-5, atol=1e-6 * scale)
    # The members differ where they should: a stronger load grows a longer crack.
    assert sol.summary["final_external_work"][2] > sol.summary["final_external_work"][0]


def pf_leaves(tree):
    import jax

    return jax.tree_util.tree_leaves(tree)


def test_sweep_file_and_summary(small_sweep):
    sweep, sol, folder = small_sweep
    data = pf.read_sweep(str(folder / "sweep.h5"))
    assert data.completed and data.n_members == 4
    np.testing.assert_array_equal(data.parameters["load.0.force.1"], [0.5e9, 0.5e9, 0.6e9, 0.6e9])
    np.testing.assert_array_equal(data.parameters["model.break_ratio"], [2.5, 3.0, 2.5, 3.0])
    assert data.units["load.0.force.1"] == "N/m^3" and data.units["model.break_ratio"] == ""
    assert data.status == ["completed"] * 4 and data.finite.all()
    np.testing.assert_array_equal(data.field("u", 3), sol.fields["u"][3])
    for key in sol.energies:
        np.testing.assert_array_equal(data.energies[key], sol.energies[key])
    # Each member's scene is stored: it rebuilds the member exactly.
    scene = pf.Scene.from_toml(data.scenes[2])
    assert scene.load[0].force[1] == 0.6e9 and scene.model.break_ratio == 2.5
    with h5py.File(folder / "sweep.h5") as f:
        assert f["fields/u/values"].shape == (4, 11, 50, 100, 2)
        assert f["energies/kinetic"].attrs["units"] == "J/m"
        assert f["members/load.0.force.1"].attrs["units"] == "N/m^3"
        assert f["summary/crack_length"].attrs["units"] == "m"
    with open(folder / "sweep.csv") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert "load.0.force.1 [N/m^3]" in header and "crack_length [m]" in header
    assert len(rows) == 5
    col = header.index("crack_length [m]")
    assert [float(r[col]) for r in rows[1:]] == pytest.approx(sol.summary["crack_length"])
    # The summary's read-outs are those of the member's own run file.
    run = data.member_run(2)
    result = pf.analysis.analyse(run)
    assert result["final_length"] == pytest.approx(sol.summary["crack_length"][2])
    assert result["final_length"] > 0.01


def test_a_member_that_blows_up_is_flagged_and_the_others_run():
    forces = [0.6e9, 1e37, 1e30]
    sweep = pf.Sweep.from_scene(load_scene("small"), {"load.0.force.1": forces})
    sol = pf.solve_sweep(sweep)
    assert sol.status[0] == "completed"
    assert sol.status[1].startswith("non-finite") and "step" in sol.status[1]
    assert sol.status[2].startswith("non-finite energy at step")
    assert list(sol.finite) == [True, False, False]
    one = pf.solve(sweep.member_setup(0))
    assert np.array_equal(sol.fields["u"][0], one.fields["u"])
    assert np.isnan(sol.summary["crack_length"][1])


@pytest.mark.slow  # verification tier (20 s of the default run)
def test_batches_of_one_give_the_same_members():
    sweep = pf.Sweep.from_scene(
        load_scene("small"), {"material.fracture_energy": [100.0, 135.0, 170.0]}
    )
    whole = pf.solve_sweep(sweep)
    split = pf.solve_sweep(sweep, batch_size=2)
    assert whole.batches == [(0, 3)] and split.batches == [(0, 2), (2, 3)]
    assert np.array_equal(whole.fields["u"], split.fields["u"])


def test_stiffness_sweep_shares_the_stiffest_members_step():
    sweep = pf.Sweep.from_scene(load_scene("small"), {"material.youngs_modulus": [72e9, 144e9]})
    stiff = load_scene("small").to_dict()
    stiff["material"]["youngs_modulus"] = 144e9
    assert sweep.template.dt == pf.Scene.from_dict(stiff).build().dt
    assert sweep.dt_limits[0] > sweep.dt_limits[1]


@pytest.mark.parametrize(
    "vary, message",
    [
        ({"grid.spacing": [0.002, 0.001]}, "differs from member 0 in grid shape"),
        ({"time.end": [1e-4, 2e-4]}, "step count"),
        ({"model.degradation": ["instant_break", "max_strain"]}, "in components"),
        ({"material.fracture_enrgy": [1.0]}, "Did you mean 'fracture_energy'"),
        ({"load.3.force.1": [1.0]}, "load is a list of 2; index it with 0 to 1"),
        ({"materal.density": [1.0]}, "Did you mean 'material'"),
        ({"material.density": [-1.0]}, "material.density = -1.0 must be a positive number"),
        ({}, "at least one --vary"),
    ],
)
def test_refusals_name_the_key_and_the_fix(vary, message):
    with pytest.raises(pf.SceneError, match=message) as info:
        pf.Sweep.from_scene(load_scene("small"), vary)
    assert "\n" not in str(info.value)


def test_zipped_values_must_pair_up():
    with pytest.raises(pf.SceneError, match="same number of values"):
        pf.Sweep.from_scene(
            load_scene("small"),
            {"load.0.force.1": [1.0, 2.0], "load.1.force.1": [1.0]},
            zipped=True,
        )


def test_value_syntax():
    parse_vary = pf.Sweep.parse_vary
    assert parse_vary("load.0.force.1=0.2e9:0.3e9:3") == ("load.0.force.1", [0.2e9, 0.25e9, 0.3e9])
    assert parse_vary("model.degradation=instant_break,max_strain")[1] == [
        "instant_break",
        "max_strain",
    ]
    assert parse_vary("time.check_every=10,20")[1] == [10, 20]
    for bad in ("novalue", "k=1,,2", "k=1:2:x", "k=1:2:0"):
        with pytest.raises(pf.SceneError):
            parse_vary(bad)


def _pdfrac(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "pdfrac_jax", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )


@pytest.mark.slow  # verification tier (36 s of the default run)
def test_command_line_sweep_and_info(tmp_path):
    vary = ["--vary", "load.0.force.1=0.5e9:0.6e9:2", "--vary", "load.1.force.1=-0.5e9,-0.6e9"]
    out = _pdfrac("sweep", "small", *vary, "--zip", "-o", "s.h5", "-q", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "2 members in 1 batch(es)" in out.stderr and "0 flagged" in out.stderr
    data = pf.read_sweep(str(tmp_path / "s.h5"))
    np.testing.assert_array_equal(data.parameters["load.1.force.1"], [-0.5e9, -0.6e9])
    assert (tmp_path / "s.csv").exists()
    again = _pdfrac("sweep", "small", *vary, "--zip", "-o", "s.h5", "-q", cwd=tmp_path)
    assert again.returncode == 2 and "exists; pass --overwrite" in again.stderr
    assert "--resume s.h5 to continue it" in again.stderr
    info = _pdfrac("info", "small", *vary, "--zip", "--batch", "1", cwd=tmp_path)
    assert info.returncode == 0, info.stderr
    assert "batches:          2 of up to 1 members" in info.stdout
    assert "ms per member in a batch" in info.stdout
    bad = _pdfrac("sweep", "small", "--vary", "grid.spacing=0.002,0.001", cwd=tmp_path)
    assert bad.returncode == 2 and "grid shape" in bad.stderr
