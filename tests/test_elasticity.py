"""Small-strain energy density (seed section 6), moduli convention, wave speeds, dispersion."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import MU, RHO, glass_model, plate

import pdfrac_jax as pf
from pdfrac_jax.calibrate import bond_stiffness_for


def _centre_density(lat, model, F):
    x, y = np.meshgrid(*lat.coordinates(), indexing="ij")
    pts = np.stack([x, y])
    u = jnp.asarray(np.einsum("ij,jab->iab", F, pts))
    W = pf.physics.strain_energy_density(model, lat, u, lat.intact0, None)
    i, j = (n // 2 for n in lat.shape)
    return float(W[i, j])


def _continuum_density(F, mu, lam):
    eps = 0.5 * (F + F.T)
    return mu * np.sum(eps * eps) + 0.5 * lam * np.trace(eps) ** 2


@pytest.mark.parametrize(
    "influence",
    [
        # verification tier (20 s of the default run): the other two influences stay
        pytest.param(pf.LinearInfluence(), marks=pytest.mark.slow),
        pf.ConstantInfluence(),
        pf.PolynomialInfluence(2.0),
    ],
)
def test_small_strain_density_converges_to_standard_lame_form(influence):
    """W -> mu |F|^2 + lambda/2 (tr F)^2 with mu = lambda (standard convention), O(h/eps)."""
    model = glass_model(influence=influence)
    F = np.array([[2.0e-6, 0.7e-6], [0.7e-6, -1.1e-6]])
    target = _continuum_density(F, MU, MU)
    ms = np.array([4, 8, 16])
    errors = []
    for m in ms:
        lat = plate(2 * m + 3, 2 * m + 3, m=m)
        errors.append(abs(_centre_density(lat, model, F) / target - 1.0))
    errors = np.asarray(errors)
    # The constant J jumps at s = 1 and converges slowest (3% at m = 16).
    assert np.all(np.diff(errors) < 0) and errors[-1] < 0.04, errors
    # Lattice sums converge at least at first order in h/eps (faster for some F).
    order = -np.polyfit(np.log(ms), np.log(errors), 1)[0]
    assert order > 0.9, (errors, order)


def test_seed_convention_is_twice_as_stiff():
    inf = pf.LinearInfluence()
    k_std = float(bond_stiffness_for(MU, inf, 2, "standard"))
    k_seed = float(bond_stiffness_for(MU, inf, 2, "seed"))
    assert k_seed == pytest.approx(2 * k_std)
    # Literal seed formula: mu = g''(0) M_2 / 8, and W = 2 mu |F|^2 + lambda tr^2.
    assert k_seed * inf.moment(2) / 8 == pytest.approx(MU)
    # Closed forms for g = C (1 - exp(-beta r^2)), J = 1 - r (seed section 9, standard form).
    C = 3 * np.pi * 135.0
    assert k_std / (2 * C) == pytest.approx(8 * MU / (np.pi * 135.0))


def test_lattice_tensor_is_the_hessian_of_the_energy_density():
    lat = plate(11, 11, m=3)
    model = glass_model()
    i, j = (n // 2 for n in lat.shape)
    x, y = np.meshgrid(*lat.coordinates(), indexing="ij")
    pts = jnp.asarray(np.stack([x, y]))

    def W(Fflat):
        u = jnp.einsum("ij,jab->iab", Fflat.reshape(2, 2), pts)
        return pf.physics.strain_energy_density(model, lat, u, lat.intact0, None)[i, j]

    H = jax.hessian(W)(jnp.zeros(4)).reshape(2, 2, 2, 2)
    C = pf.calibrate.lattice_elasticity_tensor(model, lat)
    np.testing.assert_allclose(np.asarray(H), np.asarray(C), rtol=1e-8, atol=1e-6 * float(C.max()))


def test_long_wave_speeds_from_dispersion_match_lattice_moduli_and_converge():
    model = glass_model()
    cP_target = np.sqrt(3 * MU / RHO)  # lambda + 2 mu = 3 mu
    cS_target = np.sqrt(MU / RHO)
    errors = []
    for m in (3, 6, 12):
        lat = plate(8, 8, m=m)
        cP, cS = (float(c) for c in pf.calibrate.long_wave_speeds(model, lat))
        # Dispersion relation at a long wavelength (100 h) along x.
        k = 2 * np.pi / (200 * float(lat.horizon))  # long wave: k eps = 0.03
        omega2 = np.linalg.eigvalsh(
            np.asarray(pf.physics.dispersion_matrix(model, lat, jnp.asarray([k, 0.0])))
        )
        np.testing.assert_allclose(np.sqrt(omega2) / k, [cS, cP], rtol=2e-3)
        errors.append((cP / cP_target - 1, cS / cS_target - 1))
    errors = np.abs(np.asarray(errors))
    assert np.all(np.diff(errors, axis=0) < 0)  # monotone convergence
    assert errors[-1].max() < 0.02
    # At the paper's m = 3 the lattice is softer than the continuum by a few per cent.
    assert 0.005 < errors[0, 0] < 0.05 and 0.02 < errors[0, 1] < 0.06


def test_dispersion_symbol_is_the_force_operator_on_a_plane_wave():
    lat = plate(40, 40, m=3)
    model = glass_model(degradation=pf.NoDegradation())
    h = float(lat.spacing)
    kvec = np.array([2 * np.pi / (13 * h), 2 * np.pi / (29 * h)])
    amp = np.array([0.6, -0.8]) * 1e-9  # small: linear regime
    x, y = np.meshgrid(*lat.coordinates(), indexing="ij")
    phase = kvec[0] * x + kvec[1] * y
    u = jnp.asarray(amp[:, None, None] * np.cos(phase))
    r = pf.physics.bond_r(lat, u)
    gamma = [jnp.ones(lat.shape)] * len(r)
    f = np.asarray(pf.physics.force_density(model, lat, r, gamma))
    D = np.asarray(pf.physics.dispersion_matrix(model, lat, jnp.asarray(kvec))) * RHO
    expected = -(D @ amp)[:, None, None] * np.cos(phase)
    inner = (slice(None), slice(4, -4), slice(4, -4))  # away from the free edges
    np.testing.assert_allclose(
        f[inner], expected[inner], rtol=1e-5, atol=1e-6 * np.abs(expected).max()
    )
