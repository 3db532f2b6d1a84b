"""Loads and time functions, vmapped sweeps, and gradients through the scan."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import glass_model, plate, random_field, simulation

import pdfrac_jax as pf


@pytest.mark.parametrize(
    "tf, expected",
    [
        (pf.ConstantInTime(), [1.0, 1.0, 1.0, 1.0]),
        (pf.Ramp(2e-6), [0.0, 0.5, 1.0, 1.0]),
        (pf.Pulse(1e-6, 2.5e-6), [0.0, 1.0, 1.0, 0.0]),
        (pf.UserTimeFunction(lambda t: jnp.sin(1e6 * t)), np.sin([0.0, 1.0, 2.0, 3.0])),
    ],
)
def test_time_functions(tf, expected):
    ts = jnp.asarray([0.0, 1e-6, 2e-6, 3e-6])
    np.testing.assert_allclose(np.asarray(jax.vmap(tf)(ts)), expected, atol=1e-12)


def test_time_function_errors():
    with pytest.raises(pf.SceneError, match="duration"):
        pf.Ramp(0.0)
    with pytest.raises(pf.SceneError, match="stop"):
        pf.Pulse(2.0, 1.0)


def test_external_work_of_a_constant_load_is_b_dot_displacement():
    lat = plate(16, 10)
    field = np.zeros((2,) + lat.shape)
    field[1, :, -2:] = 1e8
    field[1, :, :2] = -1e8
    sim = simulation(lat, glass_model(), loads=(pf.BodyForce(jnp.asarray(field)),))
    st = pf.advance(sim, pf.initial_state(sim), 150)
    expected = float(lat.node_volume() * jnp.sum(jnp.asarray(field) * st.u))
    assert float(st.external_work) == pytest.approx(expected, rel=1e-10)


@pytest.mark.slow  # verification tier (17 s of the default run)
def test_advance_folds_the_per_node_energy_sums_that_step_leaves_pending():
    lat = plate(16, 10)
    field = np.zeros((2,) + lat.shape)
    field[1, :, -2:] = 3e10  # strong enough to break bonds near the loaded rows
    field[1, :, :2] = -3e10
    sim = simulation(lat, glass_model(), loads=(pf.BodyForce(jnp.asarray(field)),))
    st0 = pf.initial_state(sim)
    by_steps = st0
    for _ in range(60):
        by_steps = pf.step(sim, by_steps)
    folded = pf.advance(sim, st0, 60)
    assert float(by_steps.external_work) == 0.0 and float(by_steps.damage_energy) == 0.0
    assert float(jnp.abs(folded.pending_external_work).max()) == 0.0
    assert float(jnp.abs(folded.pending_damage_energy).max()) == 0.0
    assert float(folded.damage_energy) > 0.0  # bonds did break
    e_steps, e_folded = pf.energies(sim, by_steps), pf.energies(sim, folded)
    for key in ("external_work", "damage", "residual"):
        assert float(e_steps[key]) == pytest.approx(float(e_folded[key]), rel=1e-9, abs=1e-12)
    assert float(folded.external_work) == pytest.approx(
        float(jnp.sum(by_steps.pending_external_work)), rel=1e-12
    )


def test_vmap_over_material_parameters():
    lat = plate(16, 10)
    model = glass_model(degradation=pf.NoDegradation())
    sim = simulation(lat, model)
    u0 = random_field(lat, 1e-6, seed=3)
    betas = jnp.asarray([0.8, 1.0, 1.25]) * model.potential.beta

    def final_energy(beta):
        s = eqx.tree_at(lambda x: x.model.potential.beta, sim, beta)
        st = pf.advance(s, pf.initial_state(s, u0), 20)
        return pf.physics.kinetic_energy(s, st)

    batched = jax.vmap(final_energy)(betas)
    looped = jnp.stack([final_energy(b) for b in betas])
    np.testing.assert_allclose(np.asarray(batched), np.asarray(looped), rtol=1e-10)


def test_reverse_mode_gradient_through_the_scan_matches_finite_differences():
    lat = plate(12, 10)
    model = glass_model(degradation=pf.NoDegradation())
    sim = simulation(lat, model)
    # A smooth field: with white noise the result oscillates in beta on a scale of 1e-5
    # (phases of the highest modes), and finite differences need h < 1e-6 to resolve it.
    x, y = np.meshgrid(*lat.coordinates(), indexing="ij")
    u0 = jnp.asarray(1e-6 * np.stack([np.sin(150 * x + 40 * y), np.cos(90 * y)]))

    def objective(log_beta):
        s = eqx.tree_at(lambda x: x.model.potential.beta, sim, jnp.exp(log_beta))
        st = pf.advance(s, pf.initial_state(s, u0), 30)
        return pf.physics.kinetic_energy(s, st)

    x0 = jnp.log(model.potential.beta)
    g = float(jax.grad(objective)(x0))
    h = 1e-5
    fd = float((objective(x0 + h) - objective(x0 - h)) / (2 * h))
    assert g == pytest.approx(fd, rel=1e-5)
