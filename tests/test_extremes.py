"""Numerical stability at the extremes: the time step either side of its limit over 1e5
steps, energy drift, fragmentation under the seed's energy bound, impact, a plate
travelling far in float32, and materials and stencils far from the seed's."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import glass_model, plate, simulation

import pdfrac_jax as pf
from pdfrac_jax.scene import load_scene


def _plate_run(fraction, dtype, steps, amplitude=1e-7, n=24, tolerance=0.05):
    """A free elastic 24 x 24 plate from a smooth initial field (1e-7 m: strains ~7e-6)."""
    model = glass_model(dtype=dtype, degradation=pf.NoDegradation())
    lat = plate(n, n, m=3, dtype=dtype)
    sim = simulation(lat, model, dt=fraction * float(pf.stable_time_step(model, lat)))
    x, y = np.meshgrid(*lat.coordinates(), indexing="ij")
    L = n * float(lat.spacing)
    u0 = amplitude * np.stack(
        [np.sin(np.pi * x / L) * np.cos(np.pi * y / L), np.sin(np.pi * y / L)]
    )
    state = pf.initial_state(sim, jnp.asarray(u0, dtype))
    saves = tuple(range(0, steps + 1, steps // 20))
    setup = pf.Setup.from_simulation(
        sim, steps, saveat=pf.SaveAt(steps=saves, fields=("u",)), state=state
    )
    return pf.solve(setup, energy_tolerance=tolerance, check_every=1000)


@pytest.mark.slow  # verification tier (42 s of the default run)
@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_099_of_the_limit_stays_bounded_for_1e5_steps(dtype):
    sol = _plate_run(0.99, dtype, 100_000)
    e = sol.energies
    e0 = e["kinetic"][0] + e["elastic"][0]
    assert np.max(np.abs(e["residual"])) < 0.05 * e0  # Verlet's bounded error near the limit
    u = np.abs(sol.fields["u"]).reshape(len(sol.times), -1).max(axis=1)
    assert u.max() < 3 * u[0]


@pytest.mark.parametrize("dtype", [jnp.float32, jnp.float64])
def test_101_of_the_limit_is_stopped_with_the_step(dtype):
    # The unstable mode grows until the bonds soften, then saturates: no NaN ever comes
    # (checked with the energy check off below); the energy check is what stops it.
    with pytest.raises(pf.SimulationError, match=r"energy balance broken at step \d+") as info:
        _plate_run(1.01, dtype, 100_000)
    assert "unstable time step" in str(info.value)
    sol = _plate_run(1.01, dtype, 20_000, tolerance=0)
    e = sol.energies
    assert np.all(np.isfinite(e["residual"]))
    assert np.max(np.abs(e["residual"])) > 10 * (e["kinetic"][0] + e["elastic"][0])


@pytest.mark.slow  # verification tier (27 s of the default run)
def test_energy_drift_of_a_free_elastic_run_over_1e5_steps():
    drift = {}
    for dtype in (jnp.float32, jnp.float64):
        e = _plate_run(0.9, dtype, 100_000).energies
        rel = np.abs(e["residual"]) / (e["kinetic"][0] + e["elastic"][0])
        # Bounded: the second half of the run drifts no further than the first.
        half = len(rel) // 2
        assert rel[half:].max() < 1.5 * rel[: half + 1].max() + 1e-6
        drift[dtype.__name__] = rel.max()
    assert drift["float64"] < 0.05 and drift["float32"] < 0.05
    # float32 rounding adds little to Verlet's O(dt^2) error here.
    assert drift["float32"] == pytest.approx(drift["float64"], rel=0.05)


def _energy_bound(sim, times, K0E0D0):
    """The seed's bound (theorem Energy Bound, from dW/dt = int b . v <= |b| |v| and
    |v| = sqrt(2K/rho)): K + E + D <= (sqrt(K0 + E0 + D0) + int_0^t |b|_L2 / sqrt(2 rho))^2,
    for a load constant in time. (The seed's proof writes 2/rho sqrt(W) for
    sqrt(2/rho) sqrt(W); the bound with 1/sqrt(2 rho) is the tighter one.)"""
    B = sum(np.asarray(load.field, np.float64) for load in sim.loads)
    norm = np.sqrt(np.sum(B**2) * float(sim.lattice.node_volume()))
    rho = float(sim.model.density)
    return (np.sqrt(K0E0D0) + np.asarray(times) * norm / np.sqrt(2 * rho)) ** 2


def _loaded_plate(force, *, kind="strips", dtype=jnp.float64, steps=600):
    model = glass_model(dtype=dtype)
    lat = plate(40, 20, m=3, dtype=dtype)
    x, y = np.meshgrid(*lat.coordinates(), indexing="ij")
    H = 20 * float(lat.spacing)
    field = np.zeros((2,) + lat.shape)
    if kind == "uniform":
        field[1] = force
    elif kind == "random":  # every node pushed its own way: the body shatters
        field = force * np.random.default_rng(0).standard_normal(field.shape)
    else:  # the seed's eps-strips pulled apart
        field[1] = np.where(y > H - 3 * float(lat.spacing), force, 0.0)
        field[1] -= np.where(y < 3 * float(lat.spacing), force, 0.0)
    load = pf.BodyForce(jnp.asarray(field * np.asarray(lat.material), dtype))
    sim = simulation(lat, model, loads=(load,))
    setup = pf.Setup.from_simulation(
        sim, steps, saveat=pf.SaveAt(steps=tuple(range(0, steps + 1, 20)), fields=("damage",))
    )
    return sim, pf.solve(setup)


@pytest.mark.slow  # verification tier (17 s of the default run)
def test_fragmentation_stays_finite_and_under_the_energy_bound():
    # 5e9 N/m^3 in a random direction at every node (~17x the seed's load on its strips).
    sim, sol = _loaded_plate(5e9, kind="random")
    e = sol.energies
    total = e["kinetic"] + e["elastic"] + e["damage"]
    assert np.all(np.isfinite(total))
    bound = _energy_bound(sim, sol.times, total[0])
    assert np.all(total <= bound * (1 + 1e-9))
    broken = float(np.mean(sol.fields["damage"][-1] > 0.5))
    assert broken > 0.2  # fragments, not one crack
    _, sol32 = _loaded_plate(5e9, kind="random", dtype=jnp.float32)
    assert np.all(np.isfinite(sol32.energies["kinetic"]))


def test_the_energy_bound_is_tight_for_a_uniform_force():
    # A free body under a uniform force accelerates rigidly: K equals the bound.
    sim, sol = _loaded_plate(1e9, kind="uniform", steps=200)
    e = sol.energies
    total = e["kinetic"] + e["elastic"] + e["damage"]
    bound = _energy_bound(sim, sol.times, total[0])
    np.testing.assert_allclose(total[1:], bound[1:], rtol=1e-9)


@pytest.mark.parametrize("potential", ["convex_concave", "exponential"])
@pytest.mark.parametrize("speed", [1.0, 10.0])
def test_impact_of_two_halves_with_a_bounded_compressive_potential(potential, speed):
    d = load_scene("small").to_dict()
    d["load"] = []
    d["model"] = {**d.get("model", {}), "potential": potential}
    d["time"]["end"] = 100e-6
    d["output"] = {"every": 5e-6, "fields": ["damage"]}
    setup = pf.Scene.from_dict(d).build()
    sim = setup.simulation
    x = setup.points[..., 0]
    # Each half against the other at `speed` (m/s): impact strains ~ speed / c_p.
    v0 = np.stack([np.where(x < 0.1, speed, -speed), np.zeros_like(x)])
    state = pf.initial_state(sim, None, jnp.asarray(v0, sim.dt.dtype))
    setup = eqx.tree_at(lambda s: s.state, setup, state)
    sol = pf.solve(setup)  # the energy check (5%) runs throughout
    e = sol.energies
    K0 = e["kinetic"][0]
    assert np.all(np.isfinite(e["kinetic"])) and np.all(np.isfinite(e["elastic"]))
    # The velocity jump at t = 0 excites the shortest waves, whose Verlet energy error is
    # the largest: 1.5% of K0, constant afterwards.
    assert np.max(np.abs(e["residual"])) < 0.03 * K0
    if speed == 1.0:  # compressive strain ~2e-4: the halves stop and push back
        assert e["kinetic"].min() < 0.2 * K0 and e["elastic"].max() > 0.8 * K0
    else:  # ~2e-3: beyond where either potential's compressive force has decayed (the
        # lattice's r_c is a strain of 5e-4 at h = 2 mm), so the halves pass through each
        # other; measured: they still bounce at 3 m/s with convex_concave (C^- = 10 C^+),
        # not with exponential. The price of a bounded compressive potential.
        assert e["kinetic"].min() > 0.9 * K0


def test_float32_plate_travelling_one_metre_keeps_its_strains():
    d = load_scene("small").to_dict()
    d["load"] = []
    d["output"] = {"every": 10e-6, "fields": ["u", "W", "Z"]}
    d["initial"] = {"displacement_gradient": [[1e-4, 0.0], [0.0, 0.0]]}
    still = pf.Scene.from_dict(d).build()
    d["initial"]["velocity"] = [1e4, 0.0]  # 1 m in the 100 us of the run
    moving = pf.Scene.from_dict(d).build()
    a, b = pf.solve(still), pf.solve(moving)
    # The state moves with the frame: strains, W and Z are those of the plate at rest.
    assert np.array_equal(a.fields["W"], b.fields["W"])
    assert np.array_equal(a.fields["Z"], b.fields["Z"])
    travelled = b.fields["u"][-1][0] - a.fields["u"][-1][0]
    material = np.asarray(moving.simulation.lattice.material)
    np.testing.assert_allclose(travelled[material], 1.0, atol=1e-7)
    K = 0.5 * 2440.0 * 1e4**2 * 0.2 * 0.1
    assert b.energies["kinetic"][-1] == pytest.approx(K + a.energies["kinetic"][-1], rel=1e-6)
    # Without the frame, float32 u of ~1 m resolves 6e-8 m: the strains are lost.
    sim = eqx.tree_at(
        lambda s: s.frame_velocity, moving.simulation, None, is_leaf=lambda x: x is None
    )
    v0 = np.zeros((2,) + sim.lattice.shape, np.float32)
    v0[0] = 1e4
    st = pf.initial_state(sim, moving.state.u, jnp.asarray(v0))
    lab = pf.solve(pf.Setup.from_simulation(sim, moving.n_steps, saveat=moving.saveat, state=st))
    error = abs(lab.energies["elastic"][-1] / a.energies["elastic"][-1] - 1)
    assert error > 1.0  # measured 4.5 (E 11.9 against 2.17 J/m)


@pytest.mark.parametrize(
    "key, value",
    [
        ("material.fracture_energy", 0.135),  # 1e-3 x glass
        ("material.fracture_energy", 1.35e5),  # 1e3 x
        ("material.youngs_modulus", 72e6),  # 1e-3 x: soft
        ("material.youngs_modulus", 72e12),  # 1e3 x: stiff (dt 30x smaller)
        ("grid.horizon", 0.003),  # m = 1.5: 4 half offsets
        ("grid.horizon", 0.004),  # m = 2
        ("grid.horizon", 0.010),  # m = 5
        pytest.param("grid.horizon", 0.016, marks=pytest.mark.slow),  # m = 8: 96 half offsets
    ],
)
def test_materials_and_stencils_far_from_the_seeds(key, value):
    d = load_scene("small").to_dict()
    d["time"]["end"] = 40e-6
    d["output"] = {"every": 10e-6, "fields": ["damage"]}
    section, name = key.split(".")
    d[section] = {**d[section], name: value}
    scene = pf.Scene.from_dict(d)
    sol = pf.solve(scene.build())  # the energy check runs throughout
    e = sol.energies
    assert all(np.all(np.isfinite(v)) for v in e.values())
    scale = e["kinetic"][-1] + e["elastic"][-1] + e["damage"][-1] + abs(e["external_work"][-1])
    assert abs(e["residual"][-1]) < 0.02 * scale
    damaged = float(np.mean(sol.fields["damage"][-1] > 0))
    if value == 0.135:
        assert damaged > 0.02 and e["damage"][-1] > 0  # a brittle material: bonds break
    if value in (1.35e5, 72e12):
        assert e["damage"][-1] == 0.0  # tough or stiff: nothing breaks
