"""Exact velocity-Verlet stability limit: symbol vs eigenvalues, and runs either side of it."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import glass_model, plate, simulation

import pdfrac_jax as pf
from pdfrac_jax.physics import bond_gamma


def _max_eigenvalue_of_force_operator(lat, model):
    """omega_max^2 of the finite free-boundary lattice, from the Jacobian of the force code."""
    n = 2 * lat.n_nodes
    gamma = bond_gamma(model, lat, lat.intact0, None)

    def minus_accel(flat):
        u = flat.reshape((2,) + lat.shape)
        return (
            -pf.physics.force_density(model, lat, pf.physics.bond_r(lat, u), gamma).reshape(-1)
            / model.density
        )

    K = jax.jacfwd(minus_accel)(jnp.zeros(n))
    return float(np.linalg.eigvalsh(np.asarray(0.5 * (K + K.T)))[-1])


def test_symbol_bounds_and_matches_the_finite_lattice_eigenvalues():
    model = glass_model()
    lat = plate(26, 26, m=3)
    w_symbol = float(pf.physics.max_frequency(model, lat))
    w_finite = np.sqrt(_max_eigenvalue_of_force_operator(lat, model))
    assert w_finite <= w_symbol * (1 + 1e-9)
    assert w_finite > 0.98 * w_symbol
    # The paper's grid numbers of MODEL-NOTES: 5.36e-7 s with standard moduli.
    assert float(pf.stable_time_step(model, lat)) == pytest.approx(5.36e-7, rel=2e-3)
    # The Silling-Askari bound is conservative by about 1.6 here.
    ratio = float(pf.stable_time_step(model, lat) / pf.physics.silling_askari_time_step(model, lat))
    assert 1.5 < ratio < 1.75


def test_symbol_sampling_is_converged():
    model = glass_model()
    lat = plate(8, 8, m=4)
    coarse = float(pf.physics.max_frequency(model, lat, samples=33))
    fine = float(pf.physics.max_frequency(model, lat, samples=257))
    assert coarse == pytest.approx(fine, rel=1e-6)


def _run(fraction, steps=3000):
    model = glass_model(degradation=pf.NoDegradation())
    lat = plate(24, 24, m=3)
    dt = fraction * float(pf.stable_time_step(model, lat))
    sim = simulation(lat, model, dt=dt)
    # A smooth initial field: near the limit Verlet's energy error is O(1) for modes close
    # to omega_max (its conserved quantity is a modified energy), so white noise would
    # trip the energy check even at 0.98; round-off is enough to seed the instability.
    x, y = np.meshgrid(*lat.coordinates(), indexing="ij")
    L = 24 * float(lat.spacing)
    u0 = 1e-6 * np.stack([np.sin(np.pi * x / L) * np.cos(np.pi * y / L), np.sin(np.pi * y / L)])
    st = pf.initial_state(sim, jnp.asarray(u0))
    setup = pf.Setup.from_simulation(
        sim, steps, saveat=pf.SaveAt(steps=(0, steps), fields=("u",)), state=st
    )
    return pf.solve(setup, energy_tolerance=0.05, check_every=100)


def test_run_at_098_of_the_limit_stays_bounded():
    sol = _run(0.98)
    u0, u1 = np.abs(sol.fields["u"][0]).max(), np.abs(sol.fields["u"][-1]).max()
    assert u1 < 10 * u0
    e = sol.energies
    total = e["kinetic"][-1] + e["elastic"][-1]
    assert abs(e["residual"][-1]) < 0.05 * total


def test_run_at_105_of_the_limit_is_caught():
    with pytest.raises(pf.SimulationError, match="unstable|non-finite"):
        _run(1.05)


def test_dt_above_the_limit_is_refused_with_the_limit_in_the_message():
    from pdfrac_jax import load_scene

    scene = load_scene("small")
    scene = scene.from_dict({**scene.to_dict(), "time": {"end": 1e-5, "dt": 6e-7}})
    with pytest.raises(pf.SceneError, match=r"exceeds the stability limit 5\.3[56]e-07"):
        scene.build()
    ok = scene.from_dict(
        {**scene.to_dict(), "time": {"end": 1e-5, "dt": 6e-7, "allow_unstable_dt": True}}
    )
    setup = ok.build()
    assert setup.dt == 6e-7 and setup.dt_limit < 6e-7
