"""Discrete effective properties, lattice calibration, nondimensional form, measured waves."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import GC, MU, RHO, glass_model, plate

import pdfrac_jax as pf
from pdfrac_jax.calibrate import (
    CalibrationError,
    CalibrationTarget,
    calibrate_lattice,
    continuum_strength,
    effective_properties,
    elasticity_tensor,
    lattice_fracture_energy,
    patch_lattice,
    run_calibration,
    uniaxial_strength,
)
from pdfrac_jax.nondim import (
    Scales,
    state_to_dimensional,
    state_to_nondimensional,
    to_nondimensional,
)


def _fit_glass(**options):
    """The lattice calibration of the seed's glass at h = 2 mm, eps = 6 mm."""
    return calibrate_lattice(
        shear_modulus=MU, fracture_energy=GC, density=RHO, spacing=2e-3, horizon=6e-3, **options
    )


def test_patch_hessian_equals_the_lattice_sum():
    model = glass_model()
    lat = patch_lattice(2e-3, 6e-3)
    np.testing.assert_allclose(
        np.asarray(elasticity_tensor(model, lat)),
        np.asarray(pf.calibrate.lattice_elasticity_tensor(model, lat)),
        rtol=1e-9,
        atol=1e-3,
    )


def test_lattice_fracture_energy_equals_breaking_the_bonds_of_a_line():
    """The lattice sum against the same code path: cut every bond crossing y = 20 h."""
    nx, ny, h = 60, 40, 2e-3
    model = glass_model(degradation=pf.NoDegradation())
    whole = plate(nx, ny)
    cut = plate(nx, ny, precracks=(pf.Segment((-h, 20 * h), ((nx + 1) * h, 20 * h)),))
    # Bonds cut by the line are intact in `whole` and missing in `cut`: F of `whole` with
    # those bonds failed is C+ x their weights.
    failed, _ = pf.physics.failure_and_process_zone(model, whole, cut.intact0, None)
    per_length = lattice_fracture_energy(
        model, patch_lattice(h, 3 * h), break_energy=model.potential.C_plus
    )
    w = np.asarray(pf.physics.pair_energy_weight(model, whole)) * float(model.potential.C_plus)
    expected = sum(w[k] * abs(oy) * (nx - abs(ox)) for k, (ox, oy) in enumerate(whole.offsets))
    assert float(failed) == pytest.approx(expected, rel=1e-12)
    assert float(per_length) * nx * h == pytest.approx(
        sum(w[k] * abs(oy) * nx for k, (_, oy) in enumerate(whole.offsets)), rel=1e-12
    )


@pytest.mark.slow  # a convergence study over several horizons (~35 s)
def test_discrete_properties_converge_to_the_continuum():
    model = glass_model()
    rows = {m: effective_properties(model, 2e-3, m * 2e-3) for m in (2, 3, 4, 6)}
    mu_err = [abs(float(rows[m]["shear_modulus"]) / MU - 1) for m in rows]
    # Gc of the continuum with the energy a bond takes at 3 r_c: 0.989 Gc.
    g_break = GC * (1 - np.exp(-4.5))
    gc_err = [abs(float(rows[m]["fracture_energy"]) / g_break - 1) for m in rows]
    assert np.all(np.diff(mu_err) < 0) and np.all(np.diff(gc_err) < 0)
    assert mu_err[1] == pytest.approx(0.073, abs=0.005) and mu_err[-1] < 0.01
    assert gc_err[1] == pytest.approx(0.078, abs=0.01) and gc_err[-1] < 0.03
    # Strength ~ 1/sqrt(eps); lattice and continuum agree to a few per cent at m = 6.
    s6 = float(rows[6]["strength"])
    assert s6 == pytest.approx(float(continuum_strength(model, 12e-3)), rel=0.05)


@pytest.fixture(scope="module")
def glass_fit():
    return _fit_glass()


def test_lattice_calibration_hits_the_targets(glass_fit):
    r = glass_fit
    a = r.achieved
    assert a["shear_modulus"] == pytest.approx(MU, rel=1e-3)
    assert a["fracture_energy"] == pytest.approx(GC, rel=1e-3)  # issue: within 1%
    assert a["p_wave_speed"] == pytest.approx(np.sqrt(3 * MU / RHO), rel=2e-3)
    assert a["s_wave_speed"] == pytest.approx(np.sqrt(MU / RHO), rel=1e-3)
    assert r.loss_history[-1] < r.loss_history[0] or r.steps == 1


@pytest.mark.slow  # verification tier (29 s of the default run)
def test_calibration_with_strength_and_unreachable_targets():
    r = _fit_glass(strength=35e6, isotropic=False)
    assert r.achieved["strength"] == pytest.approx(35e6, rel=2e-3)
    with pytest.raises(CalibrationError, match="strength: target 1e"):
        _fit_glass(strength=1e10, isotropic=False, steps=200)
    with pytest.raises(pf.SceneError, match="nu = 0.3333"):
        _fit_glass(poisson_ratio=0.25)


def test_calibration_job_writes_a_usable_scene_fragment(tmp_path):
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[1]
    target = CalibrationTarget.from_toml(str(root / "calibration" / "glass.toml"))
    result, fragment, report = run_calibration(target)
    assert "fitted" in report and "source:" in report
    scene_dict = pf.load_scene("small").to_dict()
    import tomllib

    frag = tomllib.loads(fragment)
    scene_dict.update(frag)
    scene = pf.Scene.from_dict(scene_dict)
    sim = scene.build().simulation
    assert float(sim.model.potential.C_plus) == pytest.approx(result.C_plus, rel=1e-6)
    assert isinstance(sim.model.influence, pf.PowerInfluence)


@pytest.mark.slow  # 1500 Adam steps on the cubic lattice (~3 min)
def test_the_3d_calibration_job_reproduces_its_fragment():
    import pathlib
    import tomllib

    root = pathlib.Path(__file__).resolve().parents[1]
    target = CalibrationTarget.from_toml(str(root / "calibration" / "glass_3d.toml"))
    result, fragment, report = run_calibration(target)
    assert "lattice: 3D, h = 0.002 m" in report
    for name in ("shear_modulus", "fracture_energy", "isotropy"):
        assert result.achieved[name] == pytest.approx(result.targets[name], rel=2e-3)
    kept = tomllib.loads((root / "calibration" / "glass_3d_fit.toml").read_text())["model"]
    fitted = tomllib.loads(fragment)["model"]
    for key in ("bond_energy", "bond_stiffness"):
        assert fitted[key] == pytest.approx(kept[key], rel=1e-6)
    with pytest.raises(pf.SceneError, match="dimension = 4"):
        CalibrationTarget.from_dict({**target.to_dict(), "dimension": 4})


def test_nondimensional_run_maps_onto_the_si_run():
    scene = pf.load_scene("small")
    d = scene.to_dict()
    d["precision"] = "float64"
    d["time"]["end"] = 100e-6  # long enough for bonds to break
    scene = pf.Scene.from_dict(d)
    setup = scene.build()
    sim = setup.simulation
    scales = Scales(length=0.1, time=1e-5, energy=float(sim.model.potential.C_plus))
    nd = to_nondimensional(sim, scales)
    st = pf.initial_state(sim)
    st_nd = pf.initial_state(nd)
    n = setup.n_steps
    out = pf.advance(sim, st, n)
    out_nd = pf.advance(nd, st_nd, n)
    back = state_to_dimensional(out_nd, scales, sim)
    np.testing.assert_allclose(
        np.asarray(back.u),
        np.asarray(out.u),
        rtol=1e-9,
        atol=1e-12 * float(jnp.max(jnp.abs(out.u))),
    )
    assert float(back.external_work) == pytest.approx(float(out.external_work), rel=1e-9)
    assert bool(jnp.all(back.intact == out.intact))
    assert int(jnp.sum(~out.intact & sim.lattice.intact0)) > 0  # bonds did break
    again = state_to_nondimensional(back, scales, sim)
    np.testing.assert_allclose(np.asarray(again.v), np.asarray(out_nd.v), rtol=1e-12)
    L, T0, G = scales.length, scales.time, scales.energy
    assert float(nd.model.density) == pytest.approx(2440.0 * L**3 / (G * T0**2))
    assert float(nd.lattice.spacing) == pytest.approx(0.002 / L)


@pytest.mark.slow  # verification tier (26 s of the default run)
def test_measured_wave_speeds_after_calibration(glass_fit):
    from pdfrac_jax.calibrate import measured_wave_speed

    r = glass_fit
    for kind, target in (("P", np.sqrt(3 * MU / RHO)), ("S", np.sqrt(MU / RHO))):
        m = measured_wave_speed(r.model, 2e-3, 6e-3, kind)
        assert m["speed"] == pytest.approx(target, rel=0.01)
        # Arrival time at the far probe vs distance / target speed.
        assert m["arrival_times"][1] == pytest.approx(m["probe_distances"][1] / target, rel=0.01)


def test_strength_scales_as_inverse_sqrt_horizon():
    model = glass_model()
    s3 = float(uniaxial_strength(model, patch_lattice(1e-3, 3e-3)))
    s6 = float(uniaxial_strength(model, patch_lattice(2e-3, 6e-3)))
    assert s3 / s6 == pytest.approx(np.sqrt(2), rel=1e-6)


@pytest.mark.parametrize("dim", [2, 3])
def test_continuum_strength_scaling_and_horizon_for_strength(dim):
    from pdfrac_jax.calibrate import horizon_bound, horizon_for_strength

    J = pf.LinearInfluence()
    C = pf.calibrate.bond_energy_for(GC, J, dim)
    k = pf.calibrate.bond_stiffness_for(MU, J, dim)
    model = pf.Model(pf.ExponentialPotential.from_stiffness(C, k), jnp.asarray(RHO), J)
    s1 = float(continuum_strength(model, 4e-3, dim))
    s2 = float(continuum_strength(model, 16e-3, dim))
    assert s1 / s2 == pytest.approx(2.0, rel=1e-3)
    eps = horizon_for_strength(model, 40e6, dim)
    assert float(continuum_strength(model, eps, dim)) == pytest.approx(40e6, rel=2e-3)
    # The seed's bound with E of the bond-based material: same 1/sigma^2 law.
    E = 8 * MU / 3 if dim == 2 else 2.5 * MU
    assert horizon_bound(GC, E, 40e6) / horizon_bound(GC, E, 20e6) == pytest.approx(0.25)
    # sigma_F = K g'(r_c): K is independent of C at fixed beta and falls as 1/sqrt(eps).
    from pdfrac_jax.calibrate import strength_factor

    K = float(strength_factor(model, 4e-3, dim))
    assert K * float(model.potential.dg(model.potential.critical_r)) == pytest.approx(s1)
    pot2 = pf.ExponentialPotential(3.0 * model.potential.C, model.potential.beta)
    model2 = pf.Model(pot2, model.density, J)
    assert float(strength_factor(model2, 4e-3, dim)) == pytest.approx(K, rel=1e-9)
    assert float(strength_factor(model, 16e-3, dim)) == pytest.approx(K / 2, rel=1e-3)
    if dim == 2:  # the 2D lattice at m = 6 agrees with the continuum (see the table)
        lat = float(uniaxial_strength(model, patch_lattice(2e-3, 12e-3)))
        assert lat == pytest.approx(float(continuum_strength(model, 12e-3)), rel=0.01)
