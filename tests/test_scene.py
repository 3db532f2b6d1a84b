"""Scenes: TOML round trip, validation errors, HDF5/XDMF contents, the CLI."""

import pathlib
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

import pdfrac_jax as pf
from pdfrac_jax import Scene, describe, load_scene, run_scene
from pdfrac_jax.scene import BUILTIN_SCENES

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _small(**changes):
    d = load_scene("small").to_dict()
    for key, value in changes.items():
        section, _, field = key.partition("__")
        if field:
            d.setdefault(section, {})[field] = value
        else:
            d[section] = value
    return Scene.from_dict(d)


@pytest.mark.parametrize("name", BUILTIN_SCENES)
def test_toml_round_trip(name):
    scene = load_scene(name)
    again = Scene.from_toml(scene.to_toml())
    assert again == scene
    assert again.to_toml() == scene.to_toml()


def test_paper_scene_contents():
    scene = load_scene("paper_branching")
    setup = scene.build()
    sim = setup.simulation
    assert isinstance(setup, pf.Setup) and setup.scene == scene
    assert sim.lattice.shape == (480, 240) and setup.points.shape == (480, 240, 2)
    assert setup.dt == 5e-7 and setup.dt_limit == pytest.approx(5.36e-7, rel=2e-3)
    assert setup.n_steps == 1800 and setup.saveat.steps[-1] == 1800
    loads = [np.asarray(load.field) for load in sim.loads]
    rows_top = np.nonzero(loads[0][1].any(axis=0))[0]
    rows_bottom = np.nonzero(loads[1][1].any(axis=0))[0]
    assert list(rows_top) == [237, 238, 239] and list(rows_bottom) == [0, 1, 2]  # eps-strips
    assert loads[0][1].max() == pytest.approx(0.3e9)
    pot = sim.model.potential
    assert float(pot.C) == pytest.approx(3 * np.pi * 135.0, rel=1e-6)
    assert float(pot.beta) == pytest.approx(8 * 27e9 / (np.pi * 135.0), rel=1e-6)


@pytest.mark.parametrize(
    "change, pattern",
    [
        (
            dict(material__youngs_modulus=-1.0),
            r"material.youngs_modulus = -1.0 must be a positive number \(Pa\)",
        ),
        (dict(material__fracture_energy=0.0), r"material.fracture_energy = 0.0 must be a positive"),
        (dict(material__density=-5.0), r"material.density"),
        (dict(material__poisson_ratio=0.25), r"nu = 0.3333.*set it to 0.3333"),
        (dict(grid__horizon=0.001), r"grid.horizon = 0.001 m must exceed grid.spacing"),
        (dict(precrack=[{"start": [0.0, 0.05], "end": [0.5, 0.05]}]), r"precrack\[0\].*outside"),
        (dict(model__degradation="instant"), r"Did you mean 'instant_break'"),
        (dict(output__fields=["u", "Q"]), r"output.fields\[\] = 'Q'"),
        (dict(time__safety=1.5), r"time.safety = 1.5 must lie in \(0, 1\]"),
        (dict(precision="float16"), r"precision = 'float16'"),
    ],
)
def test_bad_input_is_refused_with_a_clear_message(change, pattern):
    with pytest.raises(pf.SceneError, match=pattern):
        _small(**change)


def test_unknown_key_gets_a_suggestion():
    text = load_scene("small").to_toml().replace("fracture_energy", "fracture_enrgy")
    with pytest.raises(
        pf.SceneError,
        match=r"unknown key material.'fracture_enrgy'.*"
        r"Did you mean 'fracture_energy'",
    ):
        Scene.from_toml(text)
    with pytest.raises(pf.SceneError, match="missing required key"):
        Scene.from_dict({"grid": {"spacing": 0.002, "horizon": 0.006}})


def test_hdf5_and_xdmf_contents(tmp_path):
    scene = _small(time__end=10e-6, output__every=5e-6)
    path = tmp_path / "run.h5"
    sol = run_scene(scene, str(path))
    with h5py.File(path) as f:
        assert f.attrs["version"] == pf.__version__
        assert Scene.from_toml(f["scene"][()].decode()) == scene
        assert f["time"].attrs["units"] == "s"
        n = f["time"].shape[0]
        # dt is chosen to divide the 5 us save period: frames at 0, 5 and 10 us exactly.
        assert n == 3 and float(sol.state.time) == pytest.approx(10e-6, rel=1e-6)
        np.testing.assert_allclose(f["time"][:], [0.0, 5e-6, 10e-6], rtol=1e-6, atol=1e-15)
        assert bool(f.attrs["completed"]) and f.attrs["status"] == "completed"
        nx, ny = 100, 50
        assert (
            f["fields/u/values"].shape == (n, ny, nx, 2)
            and f["fields/u/values"].attrs["units"] == "m"
        )
        assert f["fields/damage/values"].shape == (n, ny, nx)
        assert f["fields/W/values"].attrs["units"] == "J/m^3"
        assert f["energies/kinetic"].attrs["units"] == "J/m"
        assert f["parameters/dt"].attrs["units"] == "s"
        assert f["grid/x"].shape == (nx,) and f["grid/x"].attrs["units"] == "m"
        # Stored row = y: the top load strip pulls the last rows upward.
        uy = f["fields/u/values"][-1, :, :, 1]
        assert uy[-1].mean() > 0 > uy[0].mean()
        # Pre-crack damage sits on the rows next to y = 0.05 m, left of x = 0.05 m.
        d0 = f["fields/damage/values"][0]
        assert d0[24:26, :20].min() > 0.2 and d0[:, 40:].max() == 0.0
    xdmf = ET.parse(tmp_path / "run.xdmf").getroot()
    grids = xdmf.findall(".//Grid[@GridType='Uniform']")
    assert len(grids) == 3
    assert {a.get("Name") for a in grids[0].findall("Attribute")} == {"u", "damage", "W", "Z"}


def test_describe_reports_sizes():
    info = describe(load_scene("small"), timing_steps=0)
    assert info["nodes"] == 5000 and info["offsets"] == 12
    # The largest dt <= 0.9 x limit that divides the 10 us save period: 21 steps each.
    assert info["dt"] == pytest.approx(10e-6 / 21) and info["dt"] <= 0.9 * info["dt_limit"]
    assert info["n_steps"] == 210


def test_cli_run_and_info(tmp_path, capsys):
    from pdfrac_jax.cli import main

    toml = tmp_path / "tiny.toml"
    toml.write_text(_small(time__end=4e-6, output__every=2e-6).to_toml())
    out = tmp_path / "tiny.h5"
    assert main(["run", str(toml), "-o", str(out), "-q", "--compile-cache", "off"]) == 0
    assert out.exists()
    # the process's peak memory on the CPU (an accelerator's allocator peak on one)
    peak = float(capsys.readouterr().err.split("peak RSS ")[1].split(" MiB")[0])
    assert 100 < peak < 24 * 2**10
    assert main(["info", str(toml), "--no-timing"]) == 0
    printed = capsys.readouterr().out
    assert "stability limit" in printed and "100 x 50" in printed
    bad = tmp_path / "bad.toml"
    bad.write_text(toml.read_text().replace("density", "densty"))
    assert main(["info", str(bad)]) == 2
    assert "Did you mean 'density'" in capsys.readouterr().err


@pytest.mark.slow  # verification tier (23 s of the default run)
def test_cli_run_fills_the_compile_cache_and_reuses_it(tmp_path):
    import subprocess
    import sys

    toml = tmp_path / "tiny.toml"
    toml.write_text(_small(time__end=4e-6, output__every=2e-6).to_toml())
    cache = tmp_path / "cache"
    cmd = [sys.executable, "-m", "pdfrac_jax", "run", str(toml), "-q"]
    cmd += ["-o", str(tmp_path / "a.h5"), "--compile-cache", str(cache)]
    subprocess.run(cmd, check=True, capture_output=True)
    entries = sorted(p.name for p in cache.iterdir())
    assert entries, "the first run wrote no compiled programs"
    cmd[-3] = str(tmp_path / "b.h5")
    subprocess.run(cmd, check=True, capture_output=True)
    assert sorted(p.name for p in cache.iterdir()) == entries  # all loaded, none new


def test_geometry_union_and_difference():
    ring = pf.ShapeDifference(pf.Circle((0.0, 0.0), 1.0), pf.Circle((0.0, 0.0), 0.5))
    shape = pf.ShapeUnion(ring, pf.Rectangle((2.0, -0.1), (3.0, 0.1)))
    pts = np.array([[0.0, 0.0], [0.75, 0.0], [1.2, 0.0], [2.5, 0.0], [2.5, 0.5]])
    assert list(shape.contains(pts)) == [False, True, False, True, False]
    lo, hi = shape.bounds()
    assert list(lo) == [-1.0, -1.0] and list(hi) == [3.0, 1.0]


def test_initial_conditions_from_toml():
    scene = _small(initial={"velocity": [1.5, -0.5], "displacement_gradient": [[1e-5, 0], [0, 0]]})
    setup = scene.build()
    state = setup.state
    # The uniform velocity is the frame's; the state's velocity is relative to it.
    np.testing.assert_allclose(np.asarray(setup.simulation.frame_velocity), [1.5, -0.5])
    assert float(np.abs(np.asarray(state.v)).max()) == 0.0
    v = pf.compute_frame(setup.simulation, state, ("v",), energies=False)["v"]
    np.testing.assert_allclose(np.asarray(v[:, 10, 10]), [1.5, -0.5])
    x = scene.build().points[..., 0]
    np.testing.assert_allclose(np.asarray(state.u[0]), 1e-5 * x, rtol=1e-6)
    assert Scene.from_toml(scene.to_toml()) == scene


def test_extra_save_schedule(tmp_path):
    scene = _small(
        time__end=10e-6,
        output={"every": 5e-6, "fields": ["u"], "extra": [{"every": 2.5e-6, "fields": ["damage"]}]},
    )
    assert Scene.from_toml(scene.to_toml()) == scene
    path = tmp_path / "sched.h5"
    sol = run_scene(scene, str(path))
    memory = run_scene(scene)  # frames kept in memory instead
    dt = 0.9 * describe(scene, timing_steps=0)["dt_limit"]
    with h5py.File(path) as f:
        t_u = f["fields/u/time"][:]
        t_d = f["fields/damage/time"][:]
        assert len(t_d) > len(t_u) >= 3
        assert set(np.round(t_u / dt)).issubset(set(np.round(t_d / dt)))
        assert f["time"].shape[0] == len(t_d) == f["energies/kinetic"].shape[0]
        assert f["fields/damage/values"].shape[0] == len(t_d)
    xdmf = ET.parse(tmp_path / "sched.xdmf").getroot()
    grids = xdmf.findall(".//Grid[@GridType='Uniform']")
    assert len(grids) == len(t_d)
    assert sum(1 for g in grids if g.find("Attribute[@Name='u']") is not None) == len(t_u)
    assert sol.fields == {} and sol.field_times == {}
    np.testing.assert_allclose(memory.field_times["damage"], t_d)
    assert memory.fields["u"].shape == (len(t_u), 2, 100, 50)


@pytest.mark.parametrize(
    "change, pattern",
    [
        (dict(time__end=True), r"^time.end = true is not a number"),
        (dict(grid__spacing=True), r"^grid.spacing = true is not a number"),
        (dict(material__density="2440"), r'^material.density = "2440" is not a number'),
        (dict(output__energies="no"), r'^output.energies = "no" is not true or false'),
        (dict(time__allow_unstable_dt="no"), r"^time.allow_unstable_dt = \"no\" is not true or"),
        (dict(time__check_every="10"), r'^time.check_every = "10" is not an integer'),
        (dict(time__check_every=1.5), r"^time.check_every = 1.5 is not an integer"),
        (dict(output__fields="damage"), r'^output.fields = "damage" is not a list of strings'),
        (dict(output__energies=1), r"^output.energies = 1 is not true or false"),
        (
            dict(model__influence_exponents=[1.0, 1.0, 1.0]),
            r"^model.influence_exponents = \[1.0, 1.0, 1.0\] is not a list of 2 numbers",
        ),
        (dict(initial={"velocity": [1.0, 0.0, 0.0]}), r"initial.velocity .* needs 2 components"),
        (
            dict(initial={"displacement_gradient": [[1e-5, 0.0]]}),
            r"initial.displacement_gradient .* must be a 2 x 2 matrix",
        ),
        (dict(initial={"velocity": [float("nan"), 0.0]}), r"initial.velocity = \[nan, 0.0\] must"),
        (dict(title=3), r"^title = 3 is not a string"),
        (dict(grid=[0.002]), r"^grid = \[0.002\] is not a table"),
    ],
)
def test_wrong_types_are_refused_with_key_value_and_expectation(change, pattern):
    with pytest.raises(pf.SceneError, match=pattern):
        _small(**change)


def test_type_errors_in_lists_of_tables_name_the_entry():
    d = load_scene("small").to_dict()
    d["load"][1]["force"] = [0.0, "big"]
    with pytest.raises(pf.SceneError, match=r'^load\[1\].force\[1\] = "big" is not a number'):
        Scene.from_dict(d)
    d = load_scene("small").to_dict()
    d["load"][0]["region"]["shape"] = "rectangel"
    with pytest.raises(pf.SceneError, match=r"^load\[0\].region.shape = 'rectangel'.*'rectangle'"):
        Scene.from_dict(d)
    d = load_scene("small").to_dict()
    d["load"][0]["time_function"] = "ramp"
    del d["load"][0]["duration"]
    with pytest.raises(pf.SceneError, match=r"^load\[0\].time_function = 'ramp' needs duration in"):
        Scene.from_dict(d)


def test_python_built_specs_are_checked_like_toml():
    with pytest.raises(pf.SceneError, match="time.end = true is not a number"):
        pf.scene.TimeSpec(end=True)
    assert pf.scene.TimeSpec(end=1).end == 1  # an integer is a number


def test_every_builtin_scene_is_one_file_printed_by_the_cli(capsys):
    from pdfrac_jax.cli import main

    assert main(["scene"]) == 0
    listing = capsys.readouterr().out
    assert all(name in listing for name in BUILTIN_SCENES)
    for name in BUILTIN_SCENES:
        assert main(["scene", name]) == 0
        text = capsys.readouterr().out
        assert text == pf.scene.builtin_scene_text(name) and "#" in text or name == "small"
        assert Scene.from_toml(text) == load_scene(name)
    assert not list((ROOT / "examples").glob("*.toml"))


def test_registry_names_build_their_components():
    d = load_scene("small").to_dict()
    for name, entry in pf.scene.DEGRADATIONS.items():
        d["model"] = {"degradation": name, "failure_integral": 1e-9}
        law = Scene.from_dict(d).build().simulation.model.degradation
        assert isinstance(law, pf.AbstractDegradation) and entry.component.__name__ in repr(law)
    d["model"] = {"degradation": "instant_brake"}
    with pytest.raises(pf.SceneError, match="Did you mean 'instant_break'"):
        Scene.from_dict(d)


def test_setup_is_a_pytree_that_solve_runs_with_overrides():
    import equinox as eqx

    setup = _small(time__end=6e-6, output__every=2e-6).build()
    energy = eqx.filter_jit(lambda s: pf.energies(s.simulation, s.state)["kinetic"])
    assert float(energy(setup)) == 0.0  # the whole Setup goes through jit
    full = pf.solve(setup)
    assert list(full.steps) == list(setup.saveat.steps) and full.steps[-1] == setup.n_steps
    short = pf.solve(setup, n_steps=4, saveat=pf.SaveAt(steps=(0, 4), fields=("u",)))
    assert list(short.steps) == [0, 4] and int(short.state.step) == 4
    again = pf.solve(pf.Setup.from_simulation(setup.simulation, 4, state=setup.state))
    np.testing.assert_array_equal(np.asarray(again.state.u), np.asarray(short.state.u))
    # Arrays of the Setup are leaves: doubling the loads doubles the first step's work.
    doubled = eqx.tree_at(
        lambda s: [load.field for load in s.simulation.loads],
        setup,
        [2 * load.field for load in setup.simulation.loads],
    )
    # (energy_tolerance=0: the 1-step balance false alarm is issue 14's)
    w1 = float(pf.solve(setup, n_steps=1, energy_tolerance=0.0).state.external_work)
    w2 = float(pf.solve(doubled, n_steps=1, energy_tolerance=0.0).state.external_work)
    assert w2 == pytest.approx(4 * w1, rel=1e-5)
