"""Potentials, influence functions and closed-form calibration (seed sections 5, 6, 9)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pdfrac_jax as pf


@pytest.mark.parametrize(
    "pot",
    [
        pf.ExponentialPotential(jnp.asarray(3 * np.pi * 135.0), jnp.asarray(5e8)),
        pf.ConvexConcavePotential(jnp.asarray(2e12), jnp.asarray(1.3e3), jnp.asarray(4e3)),
    ],
)
def test_potential_shape(pot):
    d2 = jax.vmap(jax.grad(jax.grad(lambda r: pot.g(r))))
    rc = float(pot.critical_r)
    # Inflection at r_c, convex before it, concave after it.
    assert float(d2(jnp.asarray([rc]))[0]) == pytest.approx(
        0.0, abs=1e-9 * float(d2(jnp.zeros(1))[0])
    )
    assert float(d2(jnp.asarray([0.5 * rc]))[0]) > 0 > float(d2(jnp.asarray([1.5 * rc]))[0])
    # dg is the derivative of g; g''(0) as advertised; g(0) = 0; asymptote C^+.
    r = jnp.linspace(-4 * rc, 6 * rc, 101)
    np.testing.assert_allclose(
        np.asarray(pot.dg(r)), np.asarray(jax.vmap(jax.grad(pot.g))(r)), rtol=1e-9, atol=1e-9
    )
    assert float(pot.curvature_at_zero()) == pytest.approx(float(d2(jnp.zeros(1))[0]), rel=1e-9)
    assert float(pot.g(0.0)) == 0.0
    assert float(pot.g(1e3 * rc)) == pytest.approx(float(pot.C_plus), rel=1e-9)
    # Bounded derivatives (seed eq. (prime)).
    assert np.all(np.isfinite(np.asarray(pot.dg(jnp.asarray([-1e6, 1e6])))))


def test_convex_concave_has_compact_support_of_force():
    pot = pf.ConvexConcavePotential(jnp.asarray(2e12), jnp.asarray(1.3e3), jnp.asarray(4e3))
    r_plus = np.sqrt(6 * 1.3e3 / 2e12)
    r_minus = -np.sqrt(6 * 4e3 / 2e12)
    assert float(pot.dg(1.0001 * r_plus)) == 0.0 and float(pot.dg(1.0001 * r_minus)) == 0.0
    assert float(pot.g(r_minus * 2)) == pytest.approx(4e3)
    assert float(pot.critical_r) == pytest.approx(r_plus / np.sqrt(5))


@pytest.mark.parametrize("k", [0, 1, 2, 3, 5])
def test_influence_moments(k):
    # int_0^1 s^k (1 - s) ds = 1 / ((k + 1)(k + 2)); (1 - s^2)^2 by expansion.
    assert float(pf.LinearInfluence().moment(k)) == pytest.approx(
        1 / ((k + 1) * (k + 2)), rel=1e-12
    )
    assert float(pf.ConstantInfluence().moment(k)) == pytest.approx(1 / (k + 1), rel=1e-12)
    expected = 1 / (k + 1) - 2 / (k + 3) + 1 / (k + 5)
    assert float(pf.PolynomialInfluence(2.0).moment(k)) == pytest.approx(expected, rel=1e-12)


def test_influence_is_zero_outside_the_ball():
    s = jnp.asarray([0.0, 0.5, 0.999, 1.0, 1.5])
    np.testing.assert_allclose(np.asarray(pf.ConstantInfluence()(s)), [1, 1, 1, 0, 0])
    np.testing.assert_allclose(
        np.asarray(pf.LinearInfluence()(s)), [1, 0.5, 0.001, 0, 0], atol=1e-12
    )


def test_closed_form_calibration_matches_the_seed_and_inverts():
    J = pf.LinearInfluence()
    assert float(pf.calibrate.bond_energy_for(135.0, J, 2)) == pytest.approx(3 * np.pi * 135.0)
    for dim, inf in [(2, J), (3, J), (2, pf.PolynomialInfluence(3.0)), (3, pf.ConstantInfluence())]:
        C = pf.calibrate.bond_energy_for(135.0, inf, dim)
        k = pf.calibrate.bond_stiffness_for(27e9, inf, dim)
        assert float(pf.calibrate.continuum_fracture_energy(C, inf, dim)) == pytest.approx(135.0)
        assert float(pf.calibrate.continuum_shear_modulus(k, inf, dim)) == pytest.approx(27e9)
    # 3D, J = 1 - r: Gc = C (2 pi / (4 pi / 3)) / 20 = 3 C / 40 ; mu = g''(0) / (5 * 20).
    assert float(pf.calibrate.bond_energy_for(135.0, J, 3)) == pytest.approx(135.0 * 40 / 3)
    assert float(pf.calibrate.bond_stiffness_for(27e9, J, 3)) == pytest.approx(27e9 * 100)
    assert pf.calibrate.shear_from_youngs(72e9, 2) == pytest.approx(27e9)
    assert pf.calibrate.shear_from_youngs(72e9, 3) == pytest.approx(28.8e9)


def test_parameter_errors_name_the_field():
    with pytest.raises(pf.SceneError, match="potential.beta"):
        pf.ExponentialPotential(1.0, -2.0)
    with pytest.raises(pf.SceneError, match="influence.exponent"):
        pf.PolynomialInfluence(0.0)
    with pytest.raises(pf.SceneError, match="broken_ratio"):
        pf.MaxStrainDegradation(2.0, 1.5)
    with pytest.raises(pf.SceneError, match="density"):
        pf.Model(pf.ExponentialPotential(1.0, 1.0), jnp.asarray(-1.0))
