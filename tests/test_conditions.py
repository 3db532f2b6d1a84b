"""Scenes that are held, pushed and struck: prescribed motion and its reactions, no-fail
regions, tractions and initial velocities of parts, through every workflow."""

import os
import pathlib
import shutil
import subprocess
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pdfrac_jax as pf

HELD = pathlib.Path(__file__).with_name("held_plate.toml")


def held(precision="float64", **changes) -> dict:
    d = pf.Scene.from_toml(str(HELD)).to_dict()
    d["precision"] = precision
    for key, value in changes.items():
        d[key] = value
    return d


def build(d) -> pf.Setup:
    return pf.Scene.from_dict(d).build()


def _grip(setup, motion=0):
    m = setup.simulation.motions[motion]
    return m.full_mask(setup.simulation.lattice.shape)


@pytest.mark.slow  # verification tier (17 s of the default run)
def test_velocity_condition_holds_its_dofs_then_releases():
    d = held(motion=[dict(held()["motion"][1], release=30e-6)])
    d.pop("traction")
    d["time"]["end"] = 60e-6
    setup = build(d)
    sim, dt = setup.simulation, setup.dt
    grip = _grip(setup)
    ramp = 20e-6
    state = setup.state
    for n in (10, 42):  # inside the ramp, then at 20 us
        state = pf.advance(sim, state, n - int(state.step))
        t = n * dt
        v = np.asarray(state.v)[1][grip]
        np.testing.assert_allclose(v, 0.5 * min(t / ramp, 1.0), rtol=1e-12)
        # The midpoint rule integrates a linear ramp exactly: u = V t^2 / (2 ramp).
        np.testing.assert_allclose(np.asarray(state.u)[1][grip], 0.5 * t**2 / (2 * ramp), rtol=1e-9)
    state = pf.advance(sim, state, 126 - int(state.step))  # 60 us: released at 30 us
    v = np.asarray(state.v)[1][grip]
    assert np.max(np.abs(v - 0.5)) > 1e-3  # the released band moves on its own


def test_displacement_condition_lands_exactly_and_its_velocity_is_consistent():
    d = held()
    d["motion"][1] = dict(
        d["motion"][1], kind="displacement", value=[2e-6], time_function="ramp", duration=40e-6
    )
    setup = build(d)
    sim, state = setup.simulation, setup.state
    grip = _grip(setup, 1)
    before = pf.advance(sim, state, 20)
    after = pf.step(sim, before)
    t = float(after.time)
    assert np.all(np.asarray(after.u)[1][grip] == np.float64(2e-6) * np.float64(t / 40e-6))
    du = np.asarray(after.u)[1][grip] - np.asarray(before.u)[1][grip]
    np.testing.assert_allclose(np.asarray(after.v)[1][grip], du / setup.dt, rtol=1e-12)
    held_still = _grip(setup, 0)
    assert np.all(np.asarray(after.u)[1][held_still] == 0.0)


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_driven_runs_keep_the_energy_balance_of_body_force_runs(precision):
    # Body-force reference: the small scene's residual (measured ~1.5e-4 to 4e-4).
    d = held(precision)
    sol = pf.solve(build(d))
    e = sol.energies
    scale = e["kinetic"] + e["elastic"] + e["damage"] + np.abs(e["external_work"])
    relative = np.abs(e["residual"][1:]) / scale[1:]
    assert relative.max() < 1.5e-3
    assert e["damage"][-1] > 0  # the notch grows: the balance holds through fracture
    assert e["external_work"][-1] > 0.5 * e["elastic"][-1]


def test_residual_of_a_driven_run_is_second_order_in_dt():
    out = []
    for safety in (0.4, 0.2):
        d = held(model={"degradation": "elastic"})
        d.pop("traction")
        d["time"].update(safety=safety, end=60e-6)
        e = pf.solve(build(d)).energies
        out.append(np.max(np.abs(e["residual"][1:])))
    assert 3.0 < out[0] / out[1] < 5.0


def test_momentum_changes_by_the_time_integral_of_the_reactions():
    # Internal forces cancel in pairs; with no body force the body's momentum changes
    # only through what the conditions exert on it.
    d = held()
    d.pop("traction")
    d["motion"][1]["duration"] = 1.0  # a linear ramp throughout: smooth held velocity
    d["output"] = {"every": 1e-6, "fields": ["v"]}
    d["time"]["end"] = 40e-6
    setup = build(d)
    sol = pf.solve(setup)
    rho = float(setup.simulation.model.density)
    volume = float(setup.simulation.lattice.spacing) ** 2
    momentum = rho * volume * sol.fields["v"].sum(axis=(2, 3))
    total = sum(r["force"] for r in sol.reactions.values())
    integral = np.concatenate(
        [[0.0], np.cumsum(0.5 * (total[1:, 1] + total[:-1, 1]) * np.diff(sol.times))]
    )
    change = momentum[:, 1] - momentum[0, 1]
    np.testing.assert_allclose(change[5:], integral[5:], rtol=2e-2)


def test_reaction_of_a_held_grip_is_minus_the_force_on_its_nodes():
    setup = build(held())
    state = pf.advance(setup.simulation, setup.state, 50)
    grip = _grip(setup, 0)
    reaction = pf.Reaction("bottom")(setup.simulation, state)
    free_force = float(setup.simulation.model.density) * np.asarray(state.a)[1][grip].sum()
    h2 = float(setup.simulation.lattice.spacing) ** 2
    np.testing.assert_allclose(float(reaction[1]), -free_force * h2, rtol=1e-12)
    assert float(reaction[0]) == 0.0  # x is not held


@pytest.mark.parametrize(
    "model",
    [
        {"degradation": "instant_break"},
        pytest.param(  # verification tier (16 s of the default run)
            {"degradation": "max_strain", "onset_ratio": 1.0, "break_ratio": 3.0},
            marks=pytest.mark.slow,
        ),
        {"degradation": "time_integrated", "failure_integral": 2e-9},
    ],
    ids=["instant", "max_strain", "time_integrated"],
)
def test_bonds_with_an_end_in_a_no_fail_region_never_degrade(model):
    d = held(model=model)
    d["motion"][1]["value"] = [3.0]  # pulled hard: the bands would fail
    d["time"]["energy_tolerance"] = 0.0
    d["no_fail"] = [{"region": {"shape": "rectangle", "lower": [0.0, 0.0], "upper": [0.2, 0.04]}}]
    setup = build(d)
    sol = pf.solve(setup)
    sim, state = setup.simulation, sol.state
    protected = pf.physics.protected_bonds(sim.lattice, sim.no_fail)
    gamma = pf.physics.bond_gamma(sim.model, sim.lattice, state.intact, state.history)
    intact0 = np.asarray(sim.lattice.intact0)
    for k, p in enumerate(protected):
        p = np.asarray(p) & intact0[k]
        assert np.all(np.asarray(state.intact[k])[p])
        assert np.all(np.asarray(gamma[k])[p] == 1.0)
    damage = sol.fields["damage"][-1]
    assert damage[:, 30:].max() > 0.3  # outside the region the plate breaks
    # The pre-crack's cut stays cut inside the region too.
    cut = ~intact0 & np.asarray(sim.lattice.bonds_in_body())
    assert not np.any(np.asarray(state.intact)[cut])


def test_traction_total_does_not_depend_on_the_spacing():
    totals = []
    for h in (2e-3, 1e-3, 0.5e-3):
        d = held()
        d["grid"] = {"spacing": h, "horizon": 3 * h}
        d["motion"] = []
        d["no_fail"] = []
        d["time"]["end"] = 2e-6
        setup = build(d)
        load = setup.simulation.loads[-1]
        total = np.asarray(load.field).sum(axis=(1, 2)) * h * h
        totals.append(total)
    # 1 MPa on the 0.1 m right edge: 1e5 N/m, at every spacing.
    np.testing.assert_allclose(np.asarray(totals)[:, 0], 1e5, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(totals)[:, 1], 0.0, atol=1e-9)


def test_a_preset_says_when_it_changes_a_body_force_band():
    d = pf.load_scene("small").to_dict()
    d["load"][0]["region"]["lower"] = [0.0, 0.0988]  # 1.2 mm: one row at 2 mm and at 1 mm
    d["preset"] = "accurate"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pf.Scene.from_dict(d).build()
    lines = [str(w.message) for w in caught if "changes load[0]" in str(w.message)]
    assert lines and "traction" in lines[0]


def test_initial_parts_start_with_their_velocity():
    d = pf.load_scene("small").to_dict()
    d["precision"] = "float64"
    d["load"] = []
    region = {"shape": "circle", "center": [0.1, 0.1], "radius": 0.01}
    d["initial"] = {"parts": [{"region": region, "velocity": [0.0, -5.0]}]}
    d["time"]["safety"] = 0.45  # the velocity jumps at the rim (README, "Impact")
    setup = build(d)
    inside = pf.Circle((0.1, 0.1), 0.01).contains(setup.points)
    v = np.asarray(setup.state.v)
    assert np.all(v[1][inside] == -5.0) and np.all(v[:, ~inside] == 0.0)
    k0 = 0.5 * 2440.0 * 25.0 * inside.sum() * 0.002**2
    e = pf.energies(setup.simulation, setup.state)
    np.testing.assert_allclose(float(e["kinetic"]), k0, rtol=1e-12)
    sol = pf.solve(setup)
    total = sol.energies["kinetic"] + sol.energies["elastic"] + sol.energies["damage"]
    # Verlet's error in the grid-scale modes that the jump at the rim excites: an offset
    # in the first step (1.5% here, at 0.45 of the limit), then the balance holds.
    assert abs(total[1] - k0) < 3e-2 * k0
    assert np.max(np.abs(total[1:] - total[1])) < 3e-3 * k0


def test_run_file_keeps_reactions_no_fail_mask_and_figures(tmp_path):
    out = tmp_path / "held.h5"
    setup = build(held("float32"))
    sol = pf.solve(setup, output=str(out), keep_frames=True)
    run = pf.read_run(str(out))
    assert set(run.reactions) == {"bottom", "top"}
    assert run.reactions["top"]["kind"] == "velocity" and run.reactions["top"]["components"] == "y"
    assert run.reactions["top"]["force"].shape == (len(run.times), 2)
    assert run.reactions["top"]["force"][-1, 1] > 0 and run.reactions["bottom"]["force"][-1, 1] < 0
    shape = setup.simulation.lattice.shape
    np.testing.assert_array_equal(
        run.no_fail, np.asarray(setup.simulation.no_fail.full_mask(shape))
    )
    assert "no_fail" in (tmp_path / "held.xdmf").read_text()
    import h5py

    with h5py.File(out) as f:
        assert f["reactions/force"].attrs["units"] == "N/m"
        assert f["reactions/displacement"].attrs["units"] == "m"
    assert sol.reactions["top"]["force"].shape == run.reactions["top"]["force"].shape
    pytest.importorskip("matplotlib")
    result = pf.analysis.write_figures(str(out), str(tmp_path / "figs"))
    assert {"reactions.png", "reaction_displacement.png"} <= set(result["written"])
    assert any(line.startswith("reaction top") for line in pf.analysis.summary_lines(result))


def test_resume_of_a_held_run_is_bit_identical(tmp_path):
    setup = build(held("float32"))
    whole = pf.solve(setup, output=str(tmp_path / "whole.h5"))
    calls = {"n": 0}

    def stop_after_three(t, frame):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt

    part = tmp_path / "part.h5"
    with pytest.raises(KeyboardInterrupt):
        pf.solve(setup, output=str(part), on_frame=stop_after_three, restart_every=None)
    pf.solve(setup, output=str(part), resume=True)
    a, b = pf.read_run(str(tmp_path / "whole.h5")), pf.read_run(str(part))
    for name in ("bottom", "top"):
        np.testing.assert_array_equal(a.reactions[name]["force"], b.reactions[name]["force"])
    np.testing.assert_array_equal(a.fields["u"], b.fields["u"])
    np.testing.assert_array_equal(np.asarray(whole.state.u), np.asarray(b.fields["u"][-1]))


def test_sweep_over_a_condition_value_matches_single_runs():
    scene = pf.Scene.from_dict(held("float32"))
    sweep = pf.Sweep.from_scene(scene, {"motion.1.value.0": [0.3, 0.5]})
    assert sweep.varied.motions[1].values.shape[0] == 2  # only the varied array is batched
    sol = pf.solve_sweep(sweep)
    for i, value in enumerate((0.3, 0.5)):
        d = held("float32")
        d["motion"][1]["value"] = [value]
        single = pf.solve(build(d))
        np.testing.assert_array_equal(sol.fields["u"][i], single.fields["u"])


@pytest.mark.slow  # two reverse-mode compiles (~26 s); tests/test_reversible.py's grip test too
def test_gradients_with_respect_to_grip_displacement_and_impact_speed():
    d = held()
    d.pop("traction")
    d["model"] = {"degradation": "time_integrated", "failure_integral": 2e-9}
    d["motion"][1] = dict(
        d["motion"][1], kind="displacement", value=[1e-5], time_function="ramp", duration=40e-6
    )
    part = {"shape": "circle", "center": [0.2, 0.05], "radius": 0.01}
    d["initial"] = {"parts": [{"region": part, "velocity": [-1.0, 0.0]}]}
    setup = build(d)
    grip = setup.simulation.motions[1].values
    v0 = setup.state.v
    probe = pf.Probe.at(setup.simulation.lattice, [[0.15, 0.05]], "u")

    def observed(params):
        scale, speed = params
        s = eqx.tree_at(lambda s: s.simulation.motions[1].values, setup, grip * scale)
        state = pf.initial_state(s.simulation, velocity=v0 * speed)
        obs = pf.observe(
            s,
            {"R": pf.Reaction("top"), "u": probe},
            every=20,
            n_steps=60,
            state=state,
            checkpoint_steps=False,  # a smaller program to compile; memory is no issue here
        )
        return obs["R"][-1, 1] + 1e10 * obs["u"][-1, 0, 0]  # N/m, and 1e10 N/m^2 x m

    x = jnp.asarray([1.0, 1.0])
    grad = np.asarray(jax.jit(jax.grad(observed))(x))  # one compiled program each
    forward = jax.jit(observed)
    for i, step in enumerate((1e-5, 1e-5)):
        e = np.zeros(2)
        e[i] = step
        fd = (float(forward(x + e)) - float(forward(x - e))) / (2 * step)
        assert grad[i] != 0 and abs(grad[i] / fd - 1) < 1e-5


@pytest.mark.slow  # verification tier (20 s of the default run)
def test_info_lists_the_conditions_and_what_they_cost():
    info = pf.describe(pf.Scene.from_dict(held("float32")), timing_steps=5)
    text = "\n".join(info["conditions"])
    assert "motion 'top': velocity of y on" in text and "motion 'bottom'" in text
    assert "traction[0]" in text and "no-fail:" in text
    assert any(r["piece"] == "conditions" for r in info["pieces"])


def test_nondimensional_run_of_a_held_scene_is_the_si_run():
    from pdfrac_jax import nondim

    setup = build(held())
    sim = setup.simulation
    scales = nondim.Scales(length=0.1, time=1e-5, energy=float(sim.model.potential.C_plus))
    sim_nd = nondim.to_nondimensional(sim, scales)
    assert [m.kind for m in sim_nd.motions] == ["displacement", "velocity"]
    state_nd = nondim.state_to_nondimensional(setup.state, scales, sim)
    si = pf.advance(sim, setup.state, 60)
    back = nondim.state_to_dimensional(pf.advance(sim_nd, state_nd, 60), scales, sim)
    np.testing.assert_allclose(np.asarray(back.u), np.asarray(si.u), rtol=1e-8, atol=1e-16)
    np.testing.assert_allclose(np.asarray(back.v), np.asarray(si.v), rtol=1e-8, atol=1e-12)


def test_prescribed_motion_in_python_refuses_what_it_cannot_hold():
    setup = pf.load_scene("small").build()
    lat = setup.simulation.lattice
    mask = jnp.zeros(lat.shape, bool)
    with pytest.raises(pf.SceneError, match="one row per held component"):
        pf.PrescribedMotion("velocity", (0, 1), mask, jnp.zeros((1,) + lat.shape))
    with pytest.raises(pf.SceneError, match="is not one of"):
        pf.PrescribedMotion("force", (0,), mask, jnp.zeros((1,) + lat.shape))
    m = pf.PrescribedMotion("velocity", (0,), mask, jnp.zeros((1,) + lat.shape))
    with pytest.raises(pf.SceneError, match="cannot be combined with prescribed motion"):
        pf.Simulation(
            setup.simulation.model,
            lat,
            (),
            setup.simulation.dt,
            frame_velocity=jnp.ones(2, jnp.float32),
            motions=(m,),
        )


@pytest.mark.skipif(shutil.which("pvbatch") is None, reason="ParaView (pvbatch) is not installed")
@pytest.mark.parametrize("reader", ["XDMFReader", "Xdmf3ReaderS"])
def test_paraview_shows_the_no_fail_mask(tmp_path, reader):
    out = tmp_path / "held.h5"
    d = held("float32")
    d["time"]["end"] = 20e-6
    setup = build(d)
    pf.solve(setup, output=str(out))
    names = "FileNames" if reader == "XDMFReader" else "FileName"
    script = tmp_path / "read.py"
    script.write_text(
        "from paraview.simple import *\n"
        f"r = {reader}({names}=[{str(tmp_path / 'held.xdmf')!r}])\n"
        "r.UpdatePipelineInformation()\n"
        "r.UpdatePipeline(r.TimestepValues[-1])\n"
        "from paraview import servermanager as sm\n"
        "data = sm.Fetch(r)\n"
        "block = data.GetBlock(0) if data.IsA('vtkMultiBlockDataSet') else data\n"
        "arr = block.GetPointData().GetArray('no_fail')\n"
        "print('NOFAIL', sum(arr.GetValue(i) for i in range(arr.GetNumberOfTuples())))\n"
    )
    command = ["pvbatch", str(script)]
    if shutil.which("xvfb-run") and not os.environ.get("DISPLAY"):
        command = ["xvfb-run", "-a", *command]
    for _ in range(3):  # xvfb-run's server is sometimes not up yet under load
        done = subprocess.run(command, capture_output=True, text=True, timeout=300)
        text = done.stdout + done.stderr
        if "bad X server connection" not in text:
            break
    assert done.returncode == 0 and "HDF5-DIAG" not in text and "Error" not in text, text
    count = int(float(next(x for x in text.splitlines() if x.startswith("NOFAIL")).split()[1]))
    assert count == int(np.asarray(setup.simulation.no_fail.mask).sum()) > 0


def test_a_linear_profile_and_a_user_time_function_drive_the_held_nodes():
    # A shear of the top band, u_x = 1e-4 (y - 0.05) f(t), with f a user function of t.
    d = held()
    d.pop("traction")
    d["motion"][1] = dict(
        d["motion"][1],
        kind="displacement",
        components=["x"],
        value=[0.0],
        gradient=[[0.0, 1e-4]],
        reference=[0.0, 0.05],
    )
    setup = build(d)
    sim = setup.simulation
    top = sim.motions[1]
    f = pf.UserTimeFunction(lambda t: jnp.sin(2 * jnp.pi * t / 80e-6))
    sim = eqx.tree_at(lambda s: s.motions[1].time_function, sim, f)
    state = pf.advance(sim, setup.state, 37)
    grip = top.full_mask(sim.lattice.shape)
    y = setup.points[..., 1][grip]
    t = float(state.time)
    expected = 1e-4 * (y - 0.05) * np.sin(2 * np.pi * t / 80e-6)
    np.testing.assert_allclose(np.asarray(state.u)[0][grip], expected, rtol=1e-12, atol=1e-22)
    # y of the top band is free: it moves with the plate, not with the condition.
    assert np.any(np.asarray(state.u)[1][grip] != 0.0)
