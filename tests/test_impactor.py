"""Rigid impactors: the contact force is -grad of its energy, a cylinder dropped on a
free plate rebounds, conserving momentum to rounding and energy to ~1e-3 of K0 (less as
dt falls), a driven disc's work is the body's energy, the reactions hold its force and
displacement, the nondimensional form maps onto SI, bad keys are refused in one line."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pdfrac_jax as pf

MASS = 2.45  # kg/m: a steel cylinder (7800 kg/m^3) of radius 10 mm, per unit thickness
DROP = "cylinder_drop"  # the built-in scene


def _drop(**changes):
    data = pf.load_scene(DROP).to_dict()
    data["precision"] = "float64"
    for section, values in changes.items():  # a table updates its section, a list replaces it
        if isinstance(values, dict):
            data[section].update(values)
        else:
            data[section] = values
    return pf.Scene.from_dict(data).build()


def _momentum(setup, state):
    sim = setup.simulation
    body = float(sim.model.density * sim.lattice.node_volume()) * np.sum(np.asarray(state.v[1]))
    discs = sum(
        float(d.mass) * float(state.impactor_velocity[i, 1])
        for i, d in enumerate(sim.impactors)
        if d.mass is not None
    )
    return body + discs


def test_the_contact_force_is_minus_the_gradient_of_its_energy():
    setup = _drop()
    sim = setup.simulation
    disc = sim.impactors[0]
    rng = np.random.default_rng(0)
    u = jnp.asarray(1e-4 * rng.standard_normal(setup.state.u.shape))
    moved = jnp.asarray([0.0, -0.0015])  # the disc 0.5 mm into the plate

    def energy(u):
        return disc.contact(sim.lattice, u, moved)[2]

    force, total, e = disc.contact(sim.lattice, u, moved)
    assert float(e) > 0 and float(total[1]) < 0  # it pushes the plate down
    volume = float(sim.lattice.node_volume())
    np.testing.assert_allclose(-jax.jit(jax.grad(energy))(u) / volume, force, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(total, volume * jnp.sum(force, axis=(1, 2)), rtol=1e-12)


def _dropped(safety):
    """(setup, solution, the largest |residual| over K0) of the drop at time.safety."""
    setup = _drop(time={"safety": safety})
    solution = pf.solve(setup)
    e = solution.energies
    return setup, solution, np.max(np.abs(e["residual"])) / e["kinetic"][0]


def test_a_dropped_cylinder_rebounds_conserving_momentum_and_energy():
    setup, solution, residual = _dropped(0.9)
    state = solution.state
    # equal and opposite forces: the momentum of plate and disc is kept to rounding
    assert _momentum(setup, state) == pytest.approx(-10.0 * MASS, rel=1e-12)
    assert float(state.impactor_velocity[0, 1]) > 1.0  # it bounced (1.24-1.25 m/s up)
    force = solution.reactions["cylinder"]["force"][:, 1]
    assert np.all(force[:11] == 0) and force.min() < -1e6  # no force before it touches
    shift = solution.reactions["cylinder"]["displacement"][:, 1]
    np.testing.assert_allclose(shift[:11], -10.0 * solution.times[:11], rtol=1e-9)
    assert residual < 1e-3  # measured 7.5e-4 of K0


@pytest.mark.slow  # two more runs
def test_the_drops_energy_residual_falls_with_the_time_step():
    residuals = [_dropped(safety)[2] for safety in (0.9, 0.45)]
    # Measured: 7.5e-4 and 3.3e-4 of K0 (1.1e-4 at dt / 4): the penalty's kink at first
    # touch keeps the order below Verlet's 2.
    assert residuals[1] < residuals[0] / 2


def test_a_driven_disc_does_the_work_the_body_takes():
    # no mass: the disc keeps 5 m/s down, touching the plate from 40 us on
    setup = _drop(impactor=[{"center": [0.05, 0.0597], "radius": 0.01, "velocity": [0, -5.0]}])
    solution = pf.solve(setup)
    e = solution.energies
    work = e["external_work"][-1]
    assert work > 0
    # Measured 1.4e-3 of the work done (its force x its velocity, trapezoid per step).
    assert np.max(np.abs(e["residual"])) < 3e-3 * work
    state = solution.state
    np.testing.assert_allclose(state.impactor_velocity[0], [0.0, -5.0])
    assert float(state.impactor_displacement[0, 1]) == pytest.approx(-5.0 * 150e-6, rel=1e-3)


@pytest.mark.parametrize(
    "impactor, message",
    [
        ({"center": [0.05, 0.055], "radius": 0.01, "velocity": [0, -1]}, r"covers \d+ node"),
        ({"center": [0.05, 0.07], "radius": 0.01, "velocity": [0, -1], "mass": -1}, "mass"),
        (
            {"center": [0.05, 0.07], "radius": 0.01, "velocity": [0, -1], "stiffness": 5},
            r"\(0, 4\]",
        ),
        ({"center": [0.05, 0.07, 0.0], "radius": 0.01, "velocity": [0, -1, 0]}, "2 components"),
    ],
)
def test_impactor_keys_are_refused_in_one_line(impactor, message):
    with pytest.raises(pf.SceneError, match=message):
        _drop(impactor=[impactor])


def test_what_does_not_take_impactors_yet_says_so():
    setup = _drop()
    with pytest.raises(pf.SceneError, match="rigid impactors"):
        pf.observe(setup, {"K": pf.Energy("kinetic")}, every=10, adjoint=pf.ReversibleAdjoint())


@pytest.mark.slow  # two runs compiled apart
def test_a_drop_maps_onto_its_nondimensional_form():
    from pdfrac_jax.nondim import Scales, state_to_dimensional, to_nondimensional

    setup = _drop()
    sim = setup.simulation
    scales = Scales(length=0.05, time=1e-5, energy=float(sim.model.potential.C_plus))
    nd = to_nondimensional(sim, scales)
    n = 600  # past the first touch (step ~470)
    out = pf.advance(sim, setup.state, n)
    back = state_to_dimensional(pf.advance(nd, pf.initial_state(nd), n), scales, sim)
    assert float(jnp.max(jnp.abs(out.impactor_force))) > 0
    for name in ("u", "impactor_displacement", "impactor_velocity", "impactor_force"):
        a, b = np.asarray(getattr(back, name)), np.asarray(getattr(out, name))
        np.testing.assert_allclose(a, b, atol=1e-9 * np.max(np.abs(b)), err_msg=name)
