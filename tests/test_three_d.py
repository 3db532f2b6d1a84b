"""The physics in 3D, the 2D checks mirrored: rigid motions, momentum, force = -grad E,
the energy identities, the Verlet limit from the 3D symbol, long-wave speeds against
the lattice's moduli and the continuum's (nu = 1/4), the Griffith energy of a flat
crack, the energy bound and float32 drift."""

import pathlib
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import GC, RHO, glass_model, random_field, small_notched_block

import pdfrac_jax as pf
from pdfrac_jax.calibrate import (
    lattice_elasticity_tensor,
    lattice_fracture_energy,
    shear_from_youngs,
    wave_speeds,
)
from pdfrac_jax.physics import bond_gamma

ROOT = pathlib.Path(__file__).resolve().parents[1]
MU3 = shear_from_youngs(72e9, 3)  # 2E/5: a bond-based 3D solid has nu = 1/4


def glass_3d(dtype=jnp.float64, degradation=None, potential="exponential"):
    """Glass calibrated by the 3D closed forms (J = 1 - s)."""
    return glass_model(dtype, degradation, potential=potential, dim=3)


def _force(model, lat, u, intact=None):
    intact = lat.intact0 if intact is None else intact
    r = pf.physics.bond_r(lat, u)
    return pf.physics.force_density(model, lat, r, bond_gamma(model, lat, intact, None))


def _holed_block(dtype=jnp.float64):
    """A 3D block with a cylindrical hole and a penny crack: every kind of missing bond."""
    h = 2e-3
    body = pf.ShapeDifference(
        pf.Rectangle((0, 0, 0), (0.03, 0.024, 0.018)),
        pf.Cylinder((0.02, 0.012, 0.009), (0, 0, 1), 0.004, 0.04),
    )
    crack = (pf.DiscCrack((0.008, 0.012, 0.009), (0, 1, 0), 0.005),)
    return pf.build_lattice(body, h, 2.5 * h, crack, dtype=dtype)


def _points(lat):
    return np.stack(np.meshgrid(*lat.coordinates(), indexing="ij"))


def test_rigid_motions_give_no_force_in_3d():
    lat = _holed_block()
    model = glass_3d()
    assert lat.dim == 3 and not bool(np.all(lat.intact0 == lat.bonds_in_body()[0]))
    x = _points(lat)
    strain = _force(model, lat, jnp.asarray(np.stack([1e-4 * x[0], 0 * x[1], 0 * x[2]])))
    scale = float(jnp.max(jnp.abs(strain)))
    shift = jnp.broadcast_to(jnp.asarray([3e-4, -2e-4, 1e-4])[:, None, None, None], x.shape)
    assert float(jnp.max(jnp.abs(_force(model, lat, shift)))) < 1e-9 * scale
    # u = W x with W skew: the linearised strain of every bond vanishes exactly.
    w = np.array([1.0, -0.5, 0.7]) * 1e-4
    W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    rotation = jnp.asarray(np.einsum("ij,j...->i...", W, x))
    assert float(jnp.max(jnp.abs(_force(model, lat, rotation)))) < 1e-9 * scale


def test_3d_bond_terms_leave_out_the_zero_components_and_keep_the_values():
    """r and the force skip e_k's zero components in 3D (a quarter of m = 3's terms) and
    take every component in 2D; the values are the full sums' (0 * x adds nothing)."""
    lat = _holed_block()
    assert lat.stretch_components(lat.offsets.index((1, 0, 0))) == [0]
    assert lat.stretch_components(lat.offsets.index((1, 1, 1))) == [0, 1, 2]
    flat = pf.Lattice.create(np.ones((6, 5), bool), 1e-3, 3e-3)
    assert flat.stretch_components(flat.offsets.index((1, 0))) == [0, 1]
    u = np.asarray(random_field(lat, 2e-5, seed=3))
    p = 3  # beyond the stencil's reach: the reference reads u past the grid as 0
    padded = np.pad(u, [(0, 0)] + [(p, p)] * 3)
    e, L = lat.unit_vectors, np.asarray(lat.bond_lengths())
    r = pf.physics.bond_r(lat, jnp.asarray(u))
    n0, n1, n2 = lat.shape
    for k, (a, b, c) in enumerate(lat.offsets):
        far = padded[:, p + a : p + a + n0, p + b : p + b + n1, p + c : p + c + n2]
        full = np.einsum("c,c...->...", e[k], far - u) / np.sqrt(L[k])
        np.testing.assert_allclose(
            np.asarray(r[k]), full, rtol=1e-12, atol=1e-12 * np.abs(full).max()
        )


def test_force_is_minus_gradient_and_sums_to_zero_in_3d():
    lat = _holed_block()
    rng = np.random.default_rng(2)
    intact = lat.intact0 & jnp.asarray(rng.random(lat.intact0.shape) > 0.1)
    # One potential: the potentials' code does not depend on the dimension (2D checks both).
    for model in (glass_3d(),):
        u = random_field(lat, 2e-5, seed=1)
        grad = jax.jit(jax.grad(pf.physics.elastic_energy, argnums=2))(model, lat, u, intact, None)
        f = jax.jit(_force)(model, lat, u, intact)
        np.testing.assert_allclose(
            np.asarray(f),
            -np.asarray(grad) / float(lat.node_volume()),
            rtol=1e-9,
            atol=1e-9 * float(jnp.max(jnp.abs(f))),
        )
        total = np.abs(np.asarray(jnp.sum(f, axis=(1, 2, 3))))
        assert np.all(total < 1e-12 * np.asarray(jnp.sum(jnp.abs(f), axis=(1, 2, 3))))
        # The energy density sums to the energy (W = sum over a node's bonds, halved).
        W = pf.physics.strain_energy_density(model, lat, u, intact, None)
        E = pf.physics.elastic_energy(model, lat, u, intact, None)
        assert float(jnp.sum(W) * lat.node_volume()) == pytest.approx(float(E), rel=1e-12)


def _elastic_case(case: str) -> dict:
    """Scenes (float64) whose energies run past 25 half offsets: a 3D block on stacks
    (13 nodes thick), with contact or the time-integrated law, a 3D block on rows (12
    nodes thick: 16 with the halo) and the 2D small plate at m = 5."""
    if case == "2D m = 5, rows":
        d = pf.load_scene("small").to_dict()
        d["grid"]["horizon"] = 5 * d["grid"]["spacing"]
    else:
        d = small_notched_block(0.024 if "rows" in case else 0.026)
    d["precision"] = "float64"
    if "contact" in case:
        d["contact"] = {}
    if "time_integrated" in case:
        d["model"] = {"degradation": "time_integrated", "failure_integral": 1e-9}
    return d


@pytest.mark.parametrize(
    "case",
    [
        "3D stacks",
        "2D m = 5, rows",
        # verification tier (10-15 s each in the default run: rows' reverse mode compiling)
        pytest.param("3D stacks, contact", marks=pytest.mark.slow),
        pytest.param("3D stacks, time_integrated", marks=pytest.mark.slow),
        pytest.param("3D rows", marks=pytest.mark.slow),
    ],
)
def test_the_energies_elastic_energy_is_the_physics_one_with_the_force_as_its_gradient(case):
    """From 25 half offsets on, `energies` takes the elastic energy's gradient in u from
    the force pass (a custom JVP), and where the 3D step runs on stacks of offsets it
    computes the energy there (no scan over rows). The value, the gradients in u, in the
    model's parameters and in the bond history, and a tangent agree with
    `physics.elastic_energy` (autodiff throughout) to rounding."""
    import equinox as eqx

    setup = pf.Scene.from_dict(_elastic_case(case)).build()
    sim, state, rng = setup.simulation, setup.state, np.random.default_rng(1)
    lat = sim.lattice
    intact = state.intact & jnp.asarray(rng.random(state.intact.shape) > 0.1)
    history = None if state.history is None else jnp.asarray(1e-9 * rng.random(state.history.shape))
    args = (random_field(lat, 3e-6, seed=1), sim.model, history)

    def physics(u, model, history):
        return pf.physics.elastic_energy(model, lat, u, intact, history)

    def elastic(u, model, history):
        s = eqx.tree_at(
            lambda s: (s.u, s.intact, s.history),
            state,
            (u, intact, history),
            is_leaf=lambda x: x is None,
        )
        sim_m = eqx.tree_at(lambda s: s.model, sim, model)
        return pf.energies(sim_m, s, names="elastic")["elastic"]

    def gradients(f):
        grads = eqx.filter_jit(jax.grad(f, argnums=(0, 1, 2)))(*args)
        return jax.tree.leaves(eqx.filter(grads, eqx.is_inexact_array))

    def slope(f, tangent):
        return jax.jit(lambda u, t: jax.jvp(lambda x: f(x, *args[1:]), (u,), (t,))[1])(
            args[0], tangent
        )

    programs = [str(jax.make_jaxpr(f)(*args)) for f in (physics, elastic)]
    assert "custom_jvp" in programs[1] and "custom_jvp" not in programs[0]
    assert "scan" in programs[0] and ("scan" in programs[1]) == ("stacks" not in case)
    np.testing.assert_allclose(jax.jit(elastic)(*args), jax.jit(physics)(*args), rtol=1e-13)
    expected, got = gradients(physics), gradients(elastic)
    assert len(expected) == len(got) >= 3 + (history is not None)
    for a, b in zip(expected, got, strict=True):
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12 * float(jnp.max(jnp.abs(a))))
    tangent = random_field(lat, 1.0, seed=2)
    np.testing.assert_allclose(slope(elastic, tangent), slope(physics, tangent), rtol=1e-12)


@pytest.mark.slow  # verification tier (22 s of the default run)
def test_energy_rate_and_momentum_of_the_3d_stepper():
    lat = _holed_block()
    model = glass_3d()
    u = random_field(lat, 1e-5, seed=3)
    v = random_field(lat, 0.5, seed=4)
    _, dE = jax.jvp(
        lambda uu: pf.physics.elastic_energy(model, lat, uu, lat.intact0, None), (u,), (v,)
    )
    f = _force(model, lat, u)
    np.testing.assert_allclose(float(dE), float(-lat.node_volume() * jnp.sum(f * v)), rtol=1e-10)
    dt = 0.9 * float(pf.stable_time_step(model, lat))
    sim = pf.Simulation(model, lat, (), jnp.asarray(dt))
    st = pf.initial_state(sim, u, v)
    p0 = np.asarray(jnp.sum(st.v, axis=(1, 2, 3)))
    st = pf.advance(sim, st, 150)
    p1 = np.asarray(jnp.sum(st.v, axis=(1, 2, 3)))
    np.testing.assert_allclose(p1, p0, atol=1e-9 * np.abs(np.asarray(st.v)).sum())
    assert int(jnp.sum(~st.intact & lat.intact0)) > 0  # the noise broke bonds meanwhile


@pytest.mark.slow  # verification tier (25 s of the default run)
def test_verlet_limit_from_the_3d_symbol_bounds_the_jacobian_eigenvalues():
    model = glass_3d(degradation=pf.NoDegradation())
    lat = pf.build_lattice(
        pf.Rectangle((0, 0, 0), (0.016, 0.016, 0.016)), 2e-3, 5e-3, dtype=jnp.float64
    )
    gamma = bond_gamma(model, lat, lat.intact0, None)
    n = 3 * lat.n_nodes

    def minus_accel(flat):
        u = flat.reshape((3,) + lat.shape)
        f = pf.physics.force_density(model, lat, pf.physics.bond_r(lat, u), gamma)
        return -f.reshape(-1) / model.density

    K = np.asarray(jax.jacfwd(minus_accel)(jnp.zeros(n)))
    w_finite = np.sqrt(np.linalg.eigvalsh(0.5 * (K + K.T))[-1])
    w_symbol = float(pf.physics.max_frequency(model, lat))
    assert w_finite <= w_symbol * (1 + 1e-9)
    assert w_finite > 0.95 * w_symbol  # an 8^3 block with free faces
    assert float(pf.stable_time_step(model, lat)) == pytest.approx(2 / w_symbol, rel=1e-12)
    fine = float(pf.physics.max_frequency(model, lat, samples=49))
    assert w_symbol == pytest.approx(fine, rel=1e-6)  # the default sampling is converged


def test_long_wave_speeds_in_3d_match_the_lattice_and_approach_the_continuum():
    """The dispersion relation at a long wavelength gives the lattice tensor's speeds
    along an axis and along the cube's diagonal; the cubic lattice is anisotropic by a
    few per cent at m = 2..3 and converges to the isotropic continuum (nu = 1/4)."""
    model = glass_3d()
    target = np.array([np.sqrt(3 * MU3 / RHO), np.sqrt(MU3 / RHO)])  # lambda = mu
    axis, diagonal = np.array([1.0, 0, 0]), np.array([1.0, 1.0, 1.0]) / np.sqrt(3)
    errors, anisotropy = {}, {}
    for m in (2, 3, 5):
        lat = pf.build_lattice(
            pf.Rectangle((0, 0, 0), (0.016,) * 3), 2e-3, m * 2e-3, dtype=jnp.float64
        )
        k = 2 * np.pi / (200 * float(lat.horizon))
        speeds = []
        tensor = lattice_elasticity_tensor(model, lat)
        for direction in (axis, diagonal):
            cP, cS = (float(c) for c in wave_speeds(tensor, model.density, jnp.asarray(direction)))
            omega2 = np.linalg.eigvalsh(
                np.asarray(pf.physics.dispersion_matrix(model, lat, jnp.asarray(k * direction)))
            )
            # Two shear waves and one pressure wave.
            np.testing.assert_allclose(np.sqrt(omega2) / k, [cS, cS, cP], rtol=1e-4)
            speeds.append([cP, cS])
        # Bond-based: the Cauchy relation lambda = mu (Poisson's ratio 1/4) at every m.
        C = np.asarray(tensor)
        assert C[0, 0, 1, 1] == pytest.approx(C[0, 1, 0, 1], rel=1e-9)
        speeds = np.asarray(speeds)
        errors[m] = np.abs(speeds / target - 1).max()
        anisotropy[m] = np.abs(speeds[0] / speeds[1] - 1).max()
    assert errors[2] < 0.05 and errors[3] < 0.04 and errors[5] < 0.004
    assert anisotropy[3] > 0.01 and anisotropy[5] < 0.003


@pytest.mark.slow  # verification tier (16 s of the default run)
def test_griffith_energy_of_a_flat_crack_in_3d():
    """Separating a block along a plane costs the lattice's Gc per unit area: the energy
    of a jump much larger than the critical opening, on blocks of two widths (their free
    faces cancel in the difference), against the offset count of `lattice_fracture_energy`;
    that in turn is within a few per cent of the continuum Gc the model was calibrated to
    (the 3D lattice's own calibration is `pdfrac calibrate`'s job)."""
    model = glass_3d()
    h, m = 2e-3, 3
    energies = {}
    for nx in (10, 16):
        for nz in (10, 14):
            lat = pf.build_lattice(
                pf.Rectangle((0, 0, 0), (nx * h, 12 * h, nz * h)), h, m * h, dtype=jnp.float64
            )
            y = _points(lat)[1]
            jump = 50 * float(model.potential.critical_r) * np.sqrt(m * h)  # past r_c
            u = np.zeros((3,) + lat.shape)
            u[1] = np.where(y > 6 * h, jump, 0.0)
            energies[nx, nz] = float(
                pf.physics.elastic_energy(model, lat, jnp.asarray(u), lat.intact0, None)
            )
    # Every bond saturates at C^+ (the instant-break law's own break energy is g(3 r_c)).
    lattice_gc = float(lattice_fracture_energy(model, lat, break_energy=model.potential.C_plus))
    # The free faces' missing bonds cancel in the double difference.
    corner = energies[16, 14] - energies[10, 14] - energies[16, 10] + energies[10, 10]
    per_area = corner / (6 * h * 4 * h)
    assert per_area == pytest.approx(lattice_gc, rel=1e-6)
    assert 0.85 * GC < lattice_gc < 1.05 * GC


@pytest.mark.slow  # verification tier (25 s of the default run)
@pytest.mark.parametrize("m", [2.0, 3.0], ids=["m = 2", "m = 3, rows"])
def test_energy_balance_and_float32_drift_of_a_3d_run(m):
    """A notched block pulled apart by ramped body forces: the run's energy residual
    stays small in float64 and float32 while the crack grows, and K + E + D never exceeds
    the external work (the energy bound). m = 3 (the rows' scan, two compiles of ~15 s)
    is slow."""
    scene = pf.load_scene("notched_block").to_dict()
    scene["grid"]["horizon"] = m * scene["grid"]["spacing"]
    scene["body"]["upper"] = [0.06, 0.04, 0.008]
    scene["precrack"][0].update(lower=[0.0, 0.02, 0.0], upper=[0.02, 0.02, 0.008])
    scene["load"][0]["region"].update(lower=[0.0, 0.034, 0.0], upper=[0.06, 0.04, 0.008])
    scene["load"][1]["region"].update(upper=[0.06, 0.006, 0.008])
    for load in scene["load"]:
        load["force"] = [0.0, 1.4 * load["force"][1], 0.0]
    scene["time"]["end"] = 40e-6
    scene["output"] = {"every": 4e-6, "fields": ["damage"]}
    results = {}
    for precision in ("float64", "float32"):
        scene["precision"] = precision
        setup = pf.Scene.from_dict(scene).build()
        sol = pf.solve(setup)
        e = {k: np.asarray(v, np.float64) for k, v in sol.energies.items()}
        results[precision] = e
        # Seed, theorem Energy Bound: K + E + D <= (int_0^t |b| ds)^2 / (2 rho), zero
        # initial data; |b| is the L2 norm of the ramped load (m^3 V per node).
        norm = np.sqrt(
            sum(np.sum(np.asarray(b.field, np.float64) ** 2) for b in setup.simulation.loads)
            * float(setup.simulation.lattice.node_volume())
        )
        t, ramp = np.asarray(sol.times, np.float64), 20e-6
        impulse = norm * np.where(t < ramp, t**2 / (2 * ramp), t - ramp / 2)
        total = e["kinetic"] + e["elastic"] + e["damage"]
        assert np.all(total <= impulse**2 / (2 * RHO) * (1 + 1e-6))
        results[precision]["drift"] = np.abs(e["residual"]) / e["external_work"][-1]
    assert results["float64"]["damage"][-1] > 0.1 * results["float64"]["elastic"][-1]
    assert results["float64"]["drift"].max() < 1e-3
    assert results["float32"]["drift"].max() < 1e-3
    np.testing.assert_allclose(
        results["float32"]["external_work"], results["float64"]["external_work"], rtol=2e-2
    )


@pytest.mark.slow  # verification tier (16 s of the default run)
def test_the_3d_calibration_hits_its_targets_on_the_cubic_lattice():
    """calibration/glass_3d_fit.toml (`pdfrac calibrate calibration/glass_3d.toml`): on
    the 3D lattice, the S and P waves along x (from the dispersion relation, not the
    Hessian the fit used) and the energy of a separated plane (from the force code's
    energy) hit the material's mu = 2E/5, lambda + 2 mu = 3 mu and Gc = 135 J/m^2."""
    fragment = tomllib.loads((ROOT / "calibration" / "glass_3d_fit.toml").read_text())
    scene = pf.load_scene("notched_block").to_dict()
    scene.update(fragment, precision="float64")
    scene["body"]["upper"] = [0.02, 0.024, 0.02]
    scene["precrack"] = []
    scene["load"][0]["region"]["upper"] = [0.02, 0.024, 0.02]
    scene["load"][0]["region"]["lower"] = [0.0, 0.02, 0.0]
    del scene["load"][1]
    model = pf.Scene.from_dict(scene).build().simulation.model
    h, eps = fragment["grid"]["spacing"], fragment["grid"]["horizon"]
    lat = pf.build_lattice(pf.Rectangle((0, 0, 0), (0.016,) * 3), h, eps, dtype=jnp.float64)
    k = 2 * np.pi / (200 * eps)
    omega2 = np.linalg.eigvalsh(
        np.asarray(pf.physics.dispersion_matrix(model, lat, jnp.asarray([k, 0.0, 0.0])))
    )
    c_s, c_p = np.sqrt(MU3 / RHO), np.sqrt(3 * MU3 / RHO)
    np.testing.assert_allclose(np.sqrt(omega2) / k, [c_s, c_s, c_p], rtol=1e-3)
    energies = {}
    for nx in (10, 14):
        for nz in (10, 14):
            block = pf.build_lattice(
                pf.Rectangle((0, 0, 0), (nx * h, 12 * h, nz * h)), h, eps, dtype=jnp.float64
            )
            y = _points(block)[1]
            u = np.zeros((3,) + block.shape)
            u[1] = np.where(y > 6 * h, 1.0, 0.0)  # 1 m: every crossing bond at C^+
            energies[nx, nz] = float(
                pf.physics.elastic_energy(model, block, jnp.asarray(u), block.intact0, None)
            )
    corner = energies[14, 14] - energies[10, 14] - energies[14, 10] + energies[10, 10]
    per_area = corner / (4 * h * 4 * h)
    # The instant-break law takes g(3 r_c) of C^+ with each bond: Gc counts that.
    taken = float(model.degradation.break_energy(model.potential) / model.potential.C_plus)
    assert per_area * taken == pytest.approx(GC, rel=2e-3)
