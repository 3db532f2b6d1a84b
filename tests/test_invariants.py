"""Rigid motions, momentum, symmetry, and force = -grad E (seed section 4)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import glass_model, plate, random_field, simulation

import pdfrac_jax as pf
from pdfrac_jax.physics import bond_gamma


def _force(model, lat, u, intact=None):
    intact = lat.intact0 if intact is None else intact
    r = pf.physics.bond_r(lat, u)
    return pf.physics.force_density(model, lat, r, bond_gamma(model, lat, intact, None))


def _holed_plate():
    body = pf.ShapeDifference(pf.Rectangle((0, 0), (0.06, 0.04)), pf.Circle((0.03, 0.02), 0.006))
    crack = (pf.Segment((0.0, 0.021), (0.015, 0.021)),)
    return pf.build_lattice(body, 2e-3, 6e-3, crack, dtype=jnp.float64)


def test_rigid_translation_gives_zero_force():
    lat = _holed_plate()
    model = glass_model()
    u = jnp.broadcast_to(jnp.asarray([3e-4, -2e-4])[:, None, None], (2,) + lat.shape)
    x, _ = np.meshgrid(*lat.coordinates(), indexing="ij")
    f_strain = _force(model, lat, jnp.asarray(np.stack([1e-4 * x, 0 * x])))
    assert float(jnp.max(jnp.abs(_force(model, lat, u)))) < 1e-9 * float(jnp.max(jnp.abs(f_strain)))


def test_infinitesimal_rotation_gives_zero_force():
    # The two-point strain is the linearised one: S vanishes exactly for u = W x, W skew.
    lat = _holed_plate()
    model = glass_model()
    x, y = np.meshgrid(*lat.coordinates(), indexing="ij")
    theta = 1e-4
    u = jnp.asarray(np.stack([-theta * y, theta * x]))
    f = _force(model, lat, u)
    # Scale: the force of a uniform strain of the same size at the boundary.
    f_strain = _force(model, lat, jnp.asarray(np.stack([theta * x, 0 * y])))
    assert float(jnp.max(jnp.abs(f))) < 1e-9 * float(jnp.max(jnp.abs(f_strain)))


def test_internal_forces_sum_to_zero():
    lat = _holed_plate()
    model = glass_model()
    u = random_field(lat, 1e-5)
    f = _force(model, lat, u)
    total = jnp.sum(f, axis=(1, 2))
    scale = jnp.sum(jnp.abs(f), axis=(1, 2))
    assert np.all(np.abs(np.asarray(total)) < 1e-12 * np.asarray(scale))


def test_force_is_minus_gradient_of_elastic_energy():
    lat = _holed_plate()
    for model in (glass_model(), glass_model(potential="convex_concave")):
        u = random_field(lat, 2e-5, seed=1)
        # Break a random tenth of the bonds, so gamma matters too.
        rng = np.random.default_rng(2)
        intact = lat.intact0 & jnp.asarray(rng.random(lat.intact0.shape) > 0.1)
        grad = jax.grad(pf.physics.elastic_energy, argnums=2)(model, lat, u, intact, None)
        f = _force(model, lat, u, intact)
        V = float(lat.node_volume())
        np.testing.assert_allclose(
            np.asarray(f), -np.asarray(grad) / V, rtol=1e-9, atol=1e-9 * float(jnp.max(jnp.abs(f)))
        )


def test_rate_form_of_energy_balance_by_autodiff():
    # dK/dt + dE/dt = int b . v for an elastic step: dE/dt = grad E . v = -V sum f . v.
    lat = plate(20, 14)
    model = glass_model(degradation=pf.NoDegradation())
    u = random_field(lat, 1e-5, seed=3)
    v = random_field(lat, 1e-1, seed=4)
    _, dE = jax.jvp(
        lambda uu: pf.physics.elastic_energy(model, lat, uu, lat.intact0, None), (u,), (v,)
    )
    f = _force(model, lat, u)
    V = lat.node_volume()
    np.testing.assert_allclose(float(dE), float(-V * jnp.sum(f * v)), rtol=1e-10)


def test_force_symmetry_under_reflection():
    # Mirror the plate and the displacement about x = L/2: the force mirrors too.
    lat = plate(24, 12)
    model = glass_model()
    u = random_field(lat, 1e-5, seed=5)
    u_mirror = jnp.stack([-u[0, ::-1, :], u[1, ::-1, :]])
    f = _force(model, lat, u)
    f_mirror = _force(model, lat, u_mirror)
    np.testing.assert_allclose(
        np.asarray(f_mirror),
        np.asarray(jnp.stack([-f[0, ::-1], f[1, ::-1]])),
        rtol=1e-9,
        atol=1e-9 * float(jnp.max(jnp.abs(f))),
    )


@pytest.mark.slow  # verification tier (24 s of the default run)
def test_three_dimensional_lattice_invariants():
    body = pf.Rectangle((0, 0, 0), (0.02, 0.016, 0.012))
    lat = pf.build_lattice(body, 2e-3, 5e-3, dtype=jnp.float64)
    assert lat.dim == 3 and len(lat.offsets) == 40  # |o| < 2.5: 80 neighbours, half stored
    model = glass_model()
    u = random_field(lat, 1e-5, seed=6)
    f = _force(model, lat, u)
    assert np.all(
        np.abs(np.asarray(jnp.sum(f, axis=(1, 2, 3))))
        < 1e-12 * np.asarray(jnp.sum(jnp.abs(f), axis=(1, 2, 3)))
    )
    grad = jax.grad(lambda uu: pf.physics.elastic_energy(model, lat, uu, lat.intact0, None))(u)
    np.testing.assert_allclose(
        np.asarray(f),
        -np.asarray(grad) / float(lat.node_volume()),
        rtol=1e-9,
        atol=1e-9 * float(jnp.max(jnp.abs(f))),
    )


def test_momentum_is_conserved_by_the_stepper():
    lat = plate(20, 14, precracks=(pf.Segment((0.0, 0.014), (0.02, 0.014)),))
    model = glass_model()
    sim = simulation(lat, model)
    st = pf.initial_state(sim, random_field(lat, 1e-5, 7), random_field(lat, 0.5, 8))
    p0 = np.asarray(jnp.sum(st.v, axis=(1, 2)))
    st = pf.advance(sim, st, 200)
    p1 = np.asarray(jnp.sum(st.v, axis=(1, 2)))
    np.testing.assert_allclose(p1, p0, atol=1e-9 * np.abs(np.asarray(st.v)).sum())


def test_extended_domain_force_equals_the_grid_force():
    """The stepper's layout (bonds on grid + halo) gives the grid layout's force to
    rounding, on a holed, pre-cracked plate with degraded and broken bonds."""
    lat = _holed_plate()
    model = glass_model(degradation=pf.MaxStrainDegradation())
    u = random_field(lat, 2e-5, seed=7)
    r = pf.physics.bond_r(lat, u)
    history = jnp.stack(r) * 1.5  # some bonds degraded, some broken
    intact = lat.intact0 & (history < 3 * model.potential.critical_r)
    grid = pf.physics.force_density(model, lat, r, bond_gamma(model, lat, intact, history))
    r_ext = pf.physics.bond_r(lat, u, extended=True)
    assert r_ext[0].shape == tuple(n + 2 * lat.halo for n in lat.shape)
    np.testing.assert_allclose(np.asarray(lat.interior(jnp.stack(r_ext))), np.stack(r), rtol=1e-13)
    gamma_ext = bond_gamma(model, lat, lat.pad(intact, fill=False), lat.pad(history))
    ext = pf.physics.force_density(model, lat, r_ext, gamma_ext)
    scale = float(jnp.max(jnp.abs(grid)))
    assert scale > 0
    np.testing.assert_allclose(np.asarray(ext), np.asarray(grid), rtol=0, atol=1e-12 * scale)
