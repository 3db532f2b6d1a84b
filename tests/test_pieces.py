"""Model only what a scene requires: a scene without energies compiles no energy sums,
and `pdfrac info` lists what a run is made of with measured costs."""

import subprocess
import sys
import warnings

import jax
import numpy as np
import pytest

import pdfrac_jax as pf
from pdfrac_jax.scene import load_scene


def _small(**output):
    d = load_scene("small").to_dict()
    d["output"] = {**d["output"], **output}
    d["time"]["end"] = 20e-6
    return pf.Scene.from_dict(d)


def test_a_simulation_without_energy_sums_compiles_none():
    setup = _small().build()
    sim = setup.simulation
    bare = pf.Simulation(sim.model, sim.lattice, sim.loads, sim.dt, track_energy=False)
    state = pf.advance(bare, setup.state, 30)
    assert float(state.external_work) == 0.0 and float(state.damage_energy) == 0.0

    def ops(s):
        return len(jax.make_jaxpr(lambda st: pf.step(s, st))(setup.state).jaxpr.eqns)

    assert ops(bare) < ops(sim)
    # The mechanics are the same bit for bit.
    ref = pf.advance(sim, setup.state, 30)
    assert np.array_equal(np.asarray(state.u), np.asarray(ref.u))


def test_a_scene_that_saves_no_energies_is_still_checked():
    # The energy sums stay (measured faster, see _cost): the energy check still guards
    # the run, here a dt above the limit whose unstable mode saturates without a NaN.
    d = load_scene("small").to_dict()
    d["load"] = []
    d["initial"] = {"displacement_gradient": [[1e-6, 0.0], [0.0, 0.0]]}
    d["output"] = {"every": 50e-6, "fields": ["damage"], "energies": False}
    d["time"] = {"end": 400e-6, "allow_unstable_dt": True}
    setup = pf.Scene.from_dict(d).build()
    with warnings.catch_warnings():  # the dt misses the save times: expected here
        warnings.simplefilter("ignore", UserWarning)
        unstable = {**d["time"], "dt": 1.01 * setup.dt_limit}
        setup = pf.Scene.from_dict({**d, "time": unstable}).build()
    assert setup.simulation.track_energy
    try:
        sol = pf.solve(setup)
    except pf.SimulationError as exc:
        assert "step" in str(exc)
    else:
        raise AssertionError(f"the unstable run was not stopped: {sol.times[-1]}")
    no_e = pf.solve(_small(energies=False).build())
    assert no_e.energies == {} and "damage" in no_e.fields


def test_describe_lists_the_pieces_of_a_run():
    info = pf.describe(_small(), timing_steps=5)
    names = [r["piece"] for r in info["pieces"]]
    assert names[:3] == ["force + Verlet", "law InstantBreak", "energy accumulators"]
    assert {"frame: u", "frame: damage", "frame: W", "frame: Z", "frame: energies"} <= set(names)
    rows = {r["piece"]: r for r in info["pieces"]}
    assert rows["force + Verlet"]["ms"] > 0 and rows["frame: W"]["calls"] == 3
    off = {r["piece"]: r for r in pf.describe(_small(energies=False), timing_steps=5)["pieces"]}
    assert "frame: energies" not in off and "energy check" in off


@pytest.mark.slow  # verification tier (19 s of the default run)
def test_info_prints_the_pieces(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "pdfrac_jax", "info", "small"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    assert "what the run is made of" in out.stdout
    for piece in ("force + Verlet", "law InstantBreak", "energy accumulators", "frame: W"):
        assert piece in out.stdout
