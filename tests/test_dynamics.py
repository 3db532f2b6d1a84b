"""Pre-cracks, degradation laws, damage, energy balance and run-time errors."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import glass_model, plate, random_field, simulation

import pdfrac_jax as pf


def test_precrack_removes_exactly_the_crossing_bonds():
    nx, ny, h = 30, 20, 2e-3
    y_crack = 10 * h  # between node rows 9 and 10
    crack = pf.Segment((0.0, y_crack), (nx * h, y_crack))
    lat = plate(nx, ny, precracks=(crack,))
    intact = plate(nx, ny)
    removed = int(np.sum(np.asarray(intact.intact0)) - np.sum(np.asarray(lat.intact0)))
    # A bond with offset (ox, oy) crosses a full-width line in |oy| rows, nx - |ox| columns.
    expected = sum(abs(oy) * (nx - abs(ox)) for ox, oy in lat.offsets)
    assert removed == expected


def test_partial_precrack_and_damage_definition():
    nx, ny, h = 30, 20, 2e-3
    crack = pf.Segment((0.0, 10 * h), (10 * h, 10 * h))
    lat = plate(nx, ny, precracks=(crack,))
    model = glass_model()
    st_intact = lat.intact0
    d = np.asarray(pf.physics.node_damage(model, lat, st_intact, None))
    # Far from the crack: no damage. Next to it: the J-weighted fraction of crossing bonds.
    assert d[20, 2] == 0.0 and d[25, 10] == 0.0
    J = np.asarray(model.influence(lat.bond_lengths() / lat.horizon))
    # Node (4, 10) sits just above the crack: of each offset pair +-o with oy != 0, exactly
    # one end lies below the crack line, so that bond is cut.
    total = 2 * J.sum()
    cut = sum(J[k] for k, (ox, oy) in enumerate(lat.offsets) if oy != 0)
    assert d[4, 10] == pytest.approx(cut / total, rel=1e-12)
    # All bonds broken -> damage 1 on every material node.
    d_all = np.asarray(pf.physics.node_damage(model, lat, jnp.zeros_like(lat.intact0), None))
    assert np.allclose(d_all, 1.0)


@pytest.mark.parametrize(
    "law",
    [
        pf.InstantBreak(3.0),
        pf.MaxStrainDegradation(1.0, 3.0),
        pf.TimeIntegratedDegradation(2e-10, 1.0),
    ],
)
def test_degradation_is_irreversible(law):
    r_c = jnp.asarray(1e-4)
    path = jnp.concatenate([jnp.linspace(0, 4, 40), jnp.linspace(4, 0, 40)]) * r_c
    intact = jnp.ones(5, bool)
    history = law.init_history(jnp.zeros(5))
    gammas = []
    for r in path:
        intact, history = law.update(intact, history, jnp.full(5, r), r_c, 1e-7)
        gammas.append(float(jnp.asarray(law.gamma(intact, history, r_c), jnp.float64)[0]))
    gammas = np.asarray(gammas)
    assert np.all(np.diff(gammas) <= 0)
    assert gammas[0] == 1.0 and gammas[-1] == 0.0
    assert not bool(intact[0])


def test_max_strain_law_profile():
    law = pf.MaxStrainDegradation(1.0, 3.0)
    r_c = jnp.asarray(2.0)
    hist = jnp.asarray([0.5, 2.0, 4.0, 6.0, 7.0])
    g = np.asarray(law.gamma(jnp.ones(5, bool), hist, r_c))
    np.testing.assert_allclose(g, [1.0, 1.0, 0.5, 0.0, 0.0], atol=1e-12)


def _elastic_residual(dt_fraction, steps_time=4e-5):
    lat = plate(24, 16)
    model = glass_model(degradation=pf.NoDegradation())
    dt = dt_fraction * float(pf.stable_time_step(model, lat))
    sim = simulation(lat, model, dt=dt)
    x, y = np.meshgrid(*lat.coordinates(), indexing="ij")
    u0 = 2e-6 * np.stack([np.sin(40 * x), np.cos(50 * y) * np.sin(30 * x)])
    st = pf.initial_state(sim, jnp.asarray(u0))
    n = int(round(steps_time / dt))
    saveat = pf.SaveAt(steps=tuple(range(0, n + 1, max(1, n // 40))), fields=())
    sol = pf.solve(pf.Setup.from_simulation(sim, n, saveat=saveat, state=st))
    e = sol.energies
    return np.max(np.abs(e["residual"])) / (e["kinetic"][0] + e["elastic"][0])


def test_energy_balance_elastic_is_second_order_in_dt():
    r1 = _elastic_residual(0.4)
    r2 = _elastic_residual(0.2)
    assert r1 < 1e-2 and r2 < 2e-3
    order = np.log2(r1 / r2)
    assert 1.7 < order < 2.3, (r1, r2, order)


def test_energy_balance_with_body_force_and_bond_breaking():
    from pdfrac_jax import load_scene, run_scene

    scene = load_scene("small")
    scene = scene.from_dict({**scene.to_dict(), "precision": "float64"})
    sol = run_scene(scene)
    e = sol.energies
    assert e["damage"][-1] > 0.05 * e["external_work"][-1]  # cracks really grew
    assert np.max(np.abs(e["residual"])) < 1e-3 * e["external_work"][-1]
    # Instantly broken bonds take rho g(r_break) ~ 0.989 C with them, not C (MODEL-NOTES).
    ratio = e["damage"][-1] / e["failure"][-1]
    assert 0.98 < ratio < 1.0


def test_nonfinite_start_state_is_blamed_on_the_input_not_the_time_step():
    lat = plate(12, 12)
    model = glass_model(degradation=pf.NoDegradation())
    sim = simulation(lat, model)
    v = np.zeros((2,) + lat.shape)
    v[0, 5, 5] = np.nan
    st = eqx.tree_at(lambda s: s.v, pf.initial_state(sim), jnp.asarray(v))
    setup = pf.Setup.from_simulation(sim, 50, saveat=pf.SaveAt(steps=(0,), fields=()))
    with pytest.raises(pf.SimulationError, match=r"start state is not finite \(v hold"):
        pf.solve(setup, state=st, energy_tolerance=0.0)


def test_nonfinite_state_is_reported_with_its_first_step_and_time():
    lat = plate(12, 12)
    model = glass_model(degradation=pf.NoDegradation())
    dt = 0.9 * float(pf.stable_time_step(model, lat))
    # A load that turns NaN after 37.5 steps: the state is first non-finite at step 38.
    factor = pf.UserTimeFunction(lambda t: jnp.where(t > 37.5 * dt, jnp.nan, 1.0))
    force = jnp.zeros((2,) + lat.shape).at[1, 5, 5].set(1e6)
    sim = simulation(lat, model, dt=dt, loads=(pf.BodyForce(force, factor),))
    setup = pf.Setup.from_simulation(sim, 400, saveat=pf.SaveAt(steps=(0,), fields=()))
    expected = rf"non-finite state at step 38 \(t = {38 * dt:.6g} s"
    with pytest.raises(pf.SimulationError, match=expected):
        pf.solve(setup, energy_tolerance=0.0, check_every=100)


def test_error_if_inside_jit():
    import equinox as eqx

    lat = plate(12, 12)
    sim = simulation(lat, glass_model())
    st = pf.initial_state(sim, random_field(lat, 1e-7))
    bad = st.__class__(
        **{
            **{f: getattr(st, f) for f in st.__dataclass_fields__},
            "v": st.v.at[0, 3, 3].set(jnp.inf),
        }
    )
    out = pf.physics.check_finite(pf.advance(sim, st, 3))
    assert int(out.nonfinite_step) == -1
    with pytest.raises(Exception, match="non-finite"):
        eqx.filter_jit(lambda s: pf.physics.check_finite(pf.advance(sim, s, 3)))(
            bad
        ).u.block_until_ready()
