"""Property-based tests (hypothesis) over random small runs: momentum conservation
without loads, zero force for rigid motions, irreversible damage, and the seed's energy
bound under random loads. A fixed set of examples (derandomized) keeps CI repeatable."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import forces, glass_model, plate, simulation

import pdfrac_jax as pf

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

SETTINGS = settings(max_examples=6, deadline=None, derandomize=True, database=None)
LAWS = {
    "instant": lambda: pf.InstantBreak(3.0),
    "max_strain": lambda: pf.MaxStrainDegradation(1.0, 3.0),
    "elastic": pf.NoDegradation,
}


@st.composite
def runs(draw):
    """A small plate (sizes from a few values, so compiled programs are reused), a
    stencil, a law, and random initial fields."""
    return dict(
        nx=draw(st.sampled_from([6, 10])),
        ny=draw(st.sampled_from([6, 8])),
        m=draw(st.sampled_from([1.5, 3.0])),
        law=draw(st.sampled_from(sorted(LAWS))),
        u_scale=draw(st.floats(1e-8, 3e-5)),
        v_scale=draw(st.floats(0.0, 30.0)),
        seed=draw(st.integers(0, 2**16)),
    )


def _sim(run, loads_scale=0.0):
    model = glass_model(degradation=LAWS[run["law"]]())
    lat = plate(run["nx"], run["ny"], m=run["m"])
    rng = np.random.default_rng(run["seed"])
    loads = ()
    if loads_scale:
        field = loads_scale * rng.standard_normal((2,) + lat.shape) * np.asarray(lat.material)
        loads = (pf.BodyForce(jnp.asarray(field)),)
    dt = 0.5 * float(pf.stable_time_step(model, lat))
    sim = simulation(lat, model, dt=dt, loads=loads)
    u0 = run["u_scale"] * rng.standard_normal((2,) + lat.shape)
    v0 = run["v_scale"] * rng.standard_normal((2,) + lat.shape)
    return sim, pf.initial_state(sim, jnp.asarray(u0), jnp.asarray(v0))


@pytest.mark.slow  # verification tier (21 s of the default run)
@SETTINGS
@given(runs())
def test_momentum_is_conserved_without_loads(run):
    sim, state = _sim(run)
    weight = float(sim.model.density * sim.lattice.node_volume())
    p0 = weight * np.asarray(state.v).sum(axis=(1, 2))
    later = pf.advance(sim, state, 40)
    p1 = weight * np.asarray(later.v).sum(axis=(1, 2))
    # Bond forces act in equal and opposite pairs, broken bonds or not: the total moves
    # by rounding only (relative to the momentum the nodes carry).
    scale = weight * (np.abs(np.asarray(state.v)).sum() + np.abs(np.asarray(later.v)).sum())
    assert np.all(np.abs(p1 - p0) <= 1e-12 * scale)


@pytest.mark.slow  # verification tier (19 s of the default run)
@SETTINGS
@given(runs(), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(1e-7, 1e-5))
def test_rigid_motions_give_no_force(run, cx, cy, theta):
    sim, _ = _sim(run)
    lat = sim.lattice
    x, y = np.meshgrid(*lat.coordinates(), indexing="ij")
    shift = np.stack([np.full_like(x, cx), np.full_like(y, cy)])
    f_shift, _ = forces(sim, jnp.asarray(shift))
    assert float(jnp.max(jnp.abs(f_shift))) == 0.0  # exactly: every difference is zero

    # The model's strain is linear in u, so an infinitesimal rotation u = theta x e_z
    # strains no bond either: its forces are rounding, against those of a stretch of
    # the same size (which pulls the plate's edges).
    rotation = jnp.asarray(np.stack([-theta * y, theta * x]))
    stretch = jnp.asarray(np.stack([theta * x, np.zeros_like(y)]))
    f_rot = float(jnp.max(jnp.abs(forces(sim, rotation)[0])))
    f_stretch = float(jnp.max(jnp.abs(forces(sim, stretch)[0])))
    assert f_rot <= 1e-9 * f_stretch


@pytest.mark.slow  # verification tier (36 s of the default run)
@SETTINGS
@given(runs())
def test_damage_is_irreversible(run):
    run = {**run, "v_scale": 30.0 + run["v_scale"]}  # fast enough to break bonds
    sim, state = _sim(run)
    previous = state
    for _ in range(4):
        state = pf.advance(sim, state, 10)
        intact_before, intact_now = np.asarray(previous.intact), np.asarray(state.intact)
        assert not np.any(intact_now & ~intact_before)  # no bond heals
        if state.history is not None and run["law"] == "max_strain":
            assert np.all(np.asarray(state.history) >= np.asarray(previous.history))
        previous = state


@pytest.mark.slow  # verification tier (35 s of the default run)
@SETTINGS
@given(runs(), st.floats(1e8, 3e10))
def test_the_energy_bound_holds_under_random_loads(run, load):
    run = {**run, "u_scale": 0.0, "v_scale": 0.0}
    sim, state = _sim(run, loads_scale=load)
    B = np.asarray(sim.loads[0].field)
    norm = np.sqrt(np.sum(B**2) * float(sim.lattice.node_volume()))
    rho = float(sim.model.density)
    for _ in range(5):
        state = pf.advance(sim, state, 20)
        e = pf.energies(sim, state)
        total = float(e["kinetic"] + e["elastic"] + e["damage"])
        t = float(state.time)
        # Seed, theorem Energy Bound (K0 = E0 = D0 = 0 here); see tests/test_extremes.py.
        assert np.isfinite(total)
        assert total <= (t * norm / np.sqrt(2 * rho)) ** 2 * (1 + 1e-9)
