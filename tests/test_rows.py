"""Large stencils (from 25 half offsets on: 2D m >= 5, 3D m >= 3) run their bond passes as
a scan over rows of offsets (docs: Performance). Checked against the offset-by-offset
lists of `pdfrac_jax.physics` (`bond_r`, `force_density`, `Lattice.to_nodes`), which do
not take that path, and against the NumPy baseline stepper, in 2D and 3D."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import glass_model, random_field, simulation

import pdfrac_jax as pf
from pdfrac_jax.bench import NumpyStepper, paper_like_scene
from pdfrac_jax.physics import bond_gamma, bond_r, force_density


def _holed_plate(m):
    body = pf.ShapeDifference(pf.Rectangle((0, 0), (0.07, 0.044)), pf.Circle((0.035, 0.022), 0.007))
    crack = (pf.Segment((0.0, 0.023), (0.016, 0.023)),)
    return pf.build_lattice(body, 2e-3, m * 2e-3, crack, dtype=jnp.float64)


def _block(m):
    body = pf.ShapeDifference(
        pf.Rectangle((0, 0, 0), (0.024, 0.02, 0.016)),
        pf.Rectangle((0, 0, 0), (0.008, 0.006, 0.016)),
    )
    return pf.build_lattice(body, 2e-3, m * 2e-3, dtype=jnp.float64)


LATTICES = {
    "2D m = 5, holed": lambda: _holed_plate(5.0),
    "3D m = 3, notched": lambda: _block(3.0),
    "3D m = 4, notched": lambda: _block(4.0),  # thin (16 nodes with the halo): step on rows
    "3D m = 5, notched": lambda: _block(5.0),  # rows keyed by (a, b): 9 slots a row
}


def _degraded(model, lat, seed):
    """u, and a bond state with degraded (0 < gamma < 1), broken and intact bonds."""
    u = random_field(lat, 2e-5, seed=seed)
    history = jnp.stack(bond_r(lat, u)) * 1.5
    intact = lat.intact0 & (history < 3 * model.potential.critical_r)
    return u, intact, history


@pytest.mark.slow  # verification tier (68 s of the default run)
@pytest.mark.parametrize("name", LATTICES)
def test_rows_energy_fields_and_force_match_the_offset_lists(name):
    lat = LATTICES[name]()
    assert len(lat.offsets) >= 25  # the rows' path
    model = glass_model(degradation=pf.MaxStrainDegradation())
    u, intact, history = _degraded(model, lat, seed=3)
    r = bond_r(lat, u)
    gamma = bond_gamma(model, lat, intact, history)
    w = pf.physics.pair_energy_weight(model, lat)
    g = [model.potential.g(x) for x in r]
    gamma_lists = [np.asarray(x) for x in gamma]
    assert any(np.any((x > 0) & (x < 1)) for x in gamma_lists)  # degraded bonds exist
    E_lists = sum(float(w[k] * jnp.sum(gamma[k] * g[k])) for k in range(len(r)))
    E = pf.physics.elastic_energy(model, lat, u, intact, history)
    assert float(E) == pytest.approx(E_lists, rel=1e-12)

    f_lists = force_density(model, lat, r, gamma)
    grad = jax.grad(lambda uu: pf.physics.elastic_energy(model, lat, uu, intact, history))(u)
    scale = float(jnp.max(jnp.abs(f_lists)))
    np.testing.assert_allclose(
        -np.asarray(grad) / float(lat.node_volume()), f_lists, rtol=0, atol=1e-10 * scale
    )

    V = float(lat.node_volume())
    W = pf.physics.strain_energy_density(model, lat, u, intact, history)
    rho = pf.physics.kernel(model, lat) * V
    W_lists = lat.to_nodes([rho[k] * gamma[k] * g[k] for k in range(len(r))])
    np.testing.assert_allclose(W, jnp.where(lat.material, W_lists, 0.0), rtol=1e-11, atol=0)
    assert float(jnp.sum(W)) * V == pytest.approx(float(E), rel=1e-11)

    Z = pf.physics.strain_concentration(model, lat, u, intact)
    rc = model.potential.critical_r
    z = lat.to_nodes(
        [jnp.where(intact[k], r[k] / rc, -jnp.inf) for k in range(len(r))], reduce="max"
    )
    np.testing.assert_allclose(Z, jnp.where(jnp.isfinite(z) & lat.material, z, 0.0), rtol=1e-12)

    damage = pf.physics.node_damage(model, lat, intact, history)
    J = model.influence(lat.bond_lengths() / lat.horizon)
    body = [x.astype(jnp.float64) for x in lat.bonds_in_body()]
    total = lat.to_nodes([J[k] * body[k] for k in range(len(r))])
    lost = lat.to_nodes([J[k] * body[k] * (1.0 - gamma[k]) for k in range(len(r))])
    expected = np.where(total > 0, lost / np.where(total > 0, total, 1.0), 0.0)
    np.testing.assert_allclose(damage, expected, rtol=1e-12, atol=1e-15)
    assert 0.05 < float(jnp.max(damage)) <= 1.0

    failed, process = pf.physics.failure_and_process_zone(model, lat, intact, history)
    wc = w * model.potential.C_plus
    failed_lists = sum(
        float(wc[k]) * int(jnp.sum(lat.intact0[k] & ~intact[k])) for k in range(len(r))
    )
    process_lists = sum(
        float(wc[k] * jnp.sum(jnp.where(intact[k] & (gamma[k] < 1), 1 - gamma[k], 0.0)))
        for k in range(len(r))
    )
    assert float(failed) == pytest.approx(failed_lists, rel=1e-12) and failed_lists > 0
    assert float(process) == pytest.approx(process_lists, rel=1e-12) and process_lists > 0


@pytest.mark.slow  # verification tier (20 s of the default run)
@pytest.mark.parametrize("name", LATTICES)
def test_rows_step_force_with_contact_and_no_fail(name):
    _check_step_force(LATTICES[name]())


@pytest.mark.parametrize(
    "m, offsets, corner",
    [
        (3, 46, slice(-6, None)),
        (3, 46, slice(0, 6)),
        pytest.param(4, 125, slice(-6, None), marks=pytest.mark.slow),  # 22 s of the default run
    ],
    ids=["m = 3, high corner", "m = 3, low corner", "m = 4, high corner"],
)
def test_grouped_3d_step_force_with_contact_and_no_fail(m, offsets, corner):
    """3D m = 3 and 4 with a last axis of 16 nodes: the step's bond pass unrolled on
    stacks of offsets, not on rows (the thin blocks above take the rows); the 3D stacks
    hold their bonds on the grid, so the no-fail region's bond box (a halo beyond the
    region on each side) is cut at the grid's ends: a corner at either end."""
    body = pf.ShapeDifference(
        pf.Rectangle((0, 0, 0), (0.02, 0.016, 0.032)),
        pf.Rectangle((0, 0, 0), (0.008, 0.006, 0.032)),
    )
    lat = pf.build_lattice(body, 2e-3, m * 2e-3, dtype=jnp.float64)
    assert lat.shape[-1] == 16 and len(lat.offsets) == offsets
    _check_step_force(lat, corner=corner)


def _check_step_force(lat, corner=slice(0, 6)):
    """The step's bond pass: its force (a' rho from a state at rest) against the lists'
    force with contact; bonds stretched past breaking survive on a no-fail region only
    (the nodes of `corner` along every axis)."""
    model = glass_model()
    model = pf.Model(
        model.potential,
        model.density,
        contact=pf.PenaltyContact(jnp.asarray(2e-3), jnp.asarray(1.0)),
    )
    sim = simulation(lat, model)
    region = np.zeros(lat.shape, bool)
    region[(corner,) * lat.dim] = True
    sim = pf.Simulation(
        model, lat, (), sim.dt, no_fail=pf.NoFailRegion(region & np.asarray(lat.material))
    )
    u = random_field(lat, 4e-4, seed=5)  # large enough to break bonds and touch pairs
    st = pf.initial_state(sim, u)
    zero = jnp.zeros_like(u)  # at rest, so that the step's u' is u
    start = eqx.tree_at(lambda s: (s.intact, s.v, s.a), st, (lat.intact0, zero, zero))
    new = pf.step(sim, start)
    protected = pf.physics.protected_bonds(lat, region & np.asarray(lat.material))
    r = bond_r(lat, u)
    rc = model.potential.critical_r
    expected = jnp.stack(
        [lat.intact0[k] & ((r[k] <= 3 * rc) | protected[k]) for k in range(len(r))]
    )
    assert bool(jnp.all(new.intact == expected))
    assert int(jnp.sum(lat.intact0 & ~expected)) > 0  # bonds broke
    assert int(jnp.sum(jnp.stack(protected) & lat.intact0 & (jnp.stack(r) > 3 * rc))) > 0
    f_lists = force_density(model, lat, r, bond_gamma(model, lat, new.intact, None))
    np.testing.assert_allclose(
        new.a * model.density,
        jnp.where(lat.material, f_lists, 0.0),
        rtol=0,
        atol=1e-10 * float(jnp.max(jnp.abs(f_lists))),
    )


@pytest.mark.parametrize("m, offsets", [(5, 34), (6, 54)], ids=["m = 5, on stacks", "m = 6, rows"])
def test_large_stencil_step_matches_the_numpy_baseline_through_breaking(m, offsets):
    d = paper_like_scene(60, 30, "float64").to_dict()
    d["grid"]["horizon"] = m * 2e-3
    for load in d["load"]:  # three times the paper's load: bonds break from step ~40 on
        load["force"] = [3 * x for x in load["force"]]
    sim = pf.Scene.from_dict(d).build().simulation
    assert len(sim.lattice.offsets) == offsets
    st = pf.advance(sim, pf.initial_state(sim), 60)
    ref = NumpyStepper(sim)
    carry = [np.asarray(st.u), np.asarray(st.v), np.asarray(st.a), np.asarray(st.intact)]
    carry += [float(st.external_work), float(st.damage_energy)]
    for _ in range(10):
        carry = list(ref.step(*carry))
    out = pf.advance(sim, st, 10)
    assert int(np.sum(np.asarray(st.intact) != np.asarray(out.intact))) > 0  # bonds broke
    scale = np.abs(carry[0]).max()
    np.testing.assert_allclose(carry[0], np.asarray(out.u), rtol=0, atol=1e-11 * scale)
    assert np.array_equal(carry[3], np.asarray(out.intact))
    assert carry[5] == pytest.approx(float(out.damage_energy), rel=1e-9)


def _equations(jaxpr):  # all of them, those inside a scan's or a jit's body too
    count = 0
    for eqn in jaxpr.eqns:
        count += 1
        for param in eqn.params.values():
            inner = getattr(param, "jaxpr", param)
            if hasattr(inner, "eqns"):
                count += _equations(inner)
    return count


def _step_size(body, m):
    """(equations in the step's program, half offsets) of `body` at m = eps/h."""
    lat = pf.build_lattice(body, 2e-3, m * 2e-3, dtype=jnp.float64)
    sim = simulation(lat, glass_model(), dt=1e-8)
    st = pf.initial_state(sim)
    return _equations(jax.make_jaxpr(pf.step)(sim, st).jaxpr), len(lat.offsets)


def test_the_step_grows_with_the_stencils_reach_not_its_offsets():
    """What XLA compiles: the step's program at m = 10 (152 half offsets) against m = 6
    (54), both on rows: the rows unroll 19 slots against 11, the offsets would be 2.8x."""
    plate = pf.Rectangle((0, 0), (0.06, 0.04))
    (small, n_small), (large, n_large) = _step_size(plate, 6.0), _step_size(plate, 10.0)
    assert n_large / n_small > 2.8
    assert large / small < 1.8  # 1.59


def test_the_3d_step_at_m_5_unrolls_a_row_of_the_last_axis():
    """3D m = 5 (242 half offsets) keys its rows by (a, b): the step's program unrolls
    9 slots, against 11 for 2D m = 6 (54 half offsets). Keyed by a alone, it unrolled
    69, and its program was 6.3x the 2D one's."""
    block = pf.Rectangle((0, 0, 0), (0.024, 0.02, 0.036))  # not thin: the step on rows
    (plate, n_plate), (cube, n_cube) = (
        _step_size(pf.Rectangle((0, 0), (0.06, 0.04)), 6.0),
        _step_size(block, 5.0),
    )
    assert (n_plate, n_cube) == (54, 242)
    assert cube / plate < 1.5  # 1.06
