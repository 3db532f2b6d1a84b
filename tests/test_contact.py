"""Penalty contact between unbonded nodes: force = -grad of its energy, a closed crack
carries compression, thrown halves rebound, bad keys are refused in one line."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pdfrac_jax as pf
from pdfrac_jax.physics import bond_gamma, bond_r, elastic_energy, force_density

H = 0.002  # the small scene's spacing (m)


def _scene(data, contact):
    if contact:
        data["contact"] = {}
    return pf.Scene.from_dict(data)


def _compressed(contact, crack=True):
    """A 60 x 60 mm glass square cut through at y = 30 mm, held at the bottom and pushed
    down at the top at 0.06 m/s (ramped over 50 us) for 200 us: about 18 wave transits."""
    d = pf.load_scene("small").to_dict()
    d["load"] = []
    d["body"] = {"shape": "rectangle", "lower": [0.0, 0.0], "upper": [0.06, 0.06]}
    d["precrack"] = [{"start": [0.0, 0.03], "end": [0.06, 0.03]}] if crack else []
    d["time"]["end"] = 200e-6
    d["output"] = {"every": 10e-6, "fields": ["u"]}
    band = {"shape": "rectangle", "lower": [0.0, 0.0], "upper": [0.06, 0.004]}
    top = {"shape": "rectangle", "lower": [0.0, 0.056], "upper": [0.06, 0.06]}
    d["motion"] = [
        {"name": "held", "region": band, "kind": "velocity", "components": ["y"], "value": [0.0]},
        {
            "name": "pushed",
            "region": top,
            "kind": "velocity",
            "components": ["y"],
            "value": [-0.06],
            "time_function": "ramp",
            "duration": 50e-6,
        },
    ]
    return _scene(d, contact)


def _thrown(contact, speed=10.0):
    """The small plate cut in two at x = 0.1 m, the halves thrown together at `speed`
    each (no breaking; a tough glass, Gc 4 kJ/m^2, whose bonds hold the impact's
    strains ~ speed / c)."""
    d = pf.load_scene("small").to_dict()
    d["load"] = []
    d["precrack"] = [{"start": [0.1, 0.0], "end": [0.1, 0.1]}]
    d["material"]["fracture_energy"] = 4000.0
    d["model"] = {**d["model"], "potential": "convex_concave", "degradation": "elastic"}
    d["time"]["end"] = 100e-6
    d["output"] = {"every": 5e-6, "fields": ["u", "v"]}
    left = {"shape": "rectangle", "lower": [0.0, 0.0], "upper": [0.1, 0.1]}
    right = {"shape": "rectangle", "lower": [0.1, 0.0], "upper": [0.2, 0.1]}
    d["initial"] = {
        "parts": [
            {"region": left, "velocity": [speed, 0.0]},
            {"region": right, "velocity": [-speed, 0.0]},
        ]
    }
    return _scene(d, contact)


def test_contact_force_is_minus_the_gradient_of_its_energy():
    d = _thrown(True).to_dict()
    d["precision"] = "float64"
    setup = pf.Scene.from_dict(d).build()
    lattice, model = setup.simulation.lattice, setup.simulation.model
    intact = setup.state.intact
    rng = np.random.default_rng(0)
    u = jnp.where(lattice.material, jnp.asarray(rng.normal(size=(2,) + lattice.shape) * 1e-5), 0.0)
    energy = jax.grad(lambda u: elastic_energy(model, lattice, u, intact, None))(u)
    force = force_density(
        model, lattice, bond_r(lattice, u), bond_gamma(model, lattice, intact, None)
    )
    scale = float(jnp.max(jnp.abs(force)))
    np.testing.assert_allclose(force, -energy / lattice.node_volume(), atol=1e-9 * scale)
    bare = eqx.tree_at(lambda m: m.contact, model, None)
    with_contact = elastic_energy(model, lattice, u, intact, None)
    assert with_contact > elastic_energy(bare, lattice, u, intact, None)  # faces pressed
    apart = u.at[0].add(jnp.where(setup.points[..., 0] > 0.1, 1e-4, 0.0))  # a gap opened
    assert float(elastic_energy(model, lattice, apart, intact, None)) == pytest.approx(
        float(elastic_energy(bare, lattice, apart, intact, None)), rel=1e-12
    )
    assert float(elastic_energy(model, lattice, jnp.zeros_like(u), intact, None)) == 0.0


@pytest.mark.slow  # verification tier (18 s of the default run)
def test_a_closed_crack_carries_compression_without_interpenetration():
    runs = {}
    for label, contact, crack in (
        ("contact", True, True),
        ("free", False, True),
        ("whole", False, False),
    ):
        setup = _compressed(contact, crack).build()
        sol = pf.solve(setup)
        row = int(np.argmax(setup.points[0, :, 1] > 0.03)) - 1  # the last row below the cut
        u_y = sol.fields["u"][-1, 1]
        closure = float(np.max(u_y[:, row] - u_y[:, row + 1]))  # > 0: the faces approach
        runs[label] = (
            sol.reactions["held"]["force"][-1, 1],
            sol.reactions["pushed"]["force"][-1, 1],
            closure,
        )
    held, pushed, closure = runs["contact"]
    assert held == pytest.approx(-pushed, rel=0.02)  # the push reaches the held grip
    assert 0.85 < held / runs["whole"][0] < 1.0  # the cut adds a little compliance
    assert closure < 5 * runs["whole"][2]  # the faces close like a few rows of the bulk
    free_held, _, free_closure = runs["free"]
    assert free_held == 0.0 and free_closure > 8 * closure  # without contact: nothing held


@pytest.mark.slow  # verification tier (16 s of the default run)
def test_halves_thrown_together_at_ten_metres_a_second_rebound():
    for contact in (False, True):
        setup = _thrown(contact).build()
        sol = pf.solve(setup)
        e = sol.energies
        K0 = e["kinetic"][0]
        left = setup.points[..., 0] < 0.1
        v_left = float(np.mean(sol.fields["v"][-1, 0][left]))
        column = int(np.sum(setup.points[:, 0, 0] < 0.1)) - 1
        u_x = sol.fields["u"][:, 0]
        overlap = float(np.max(u_x[:, column] - u_x[:, column + 1]))
        if contact:
            assert v_left < -8.0  # back out at 89% of the speed (measured -8.89 m/s)
            assert e["kinetic"].min() < 0.15 * K0  # they stop, pressed together
            assert overlap < 0.05 * H  # the faces never pass each other
            assert np.max(np.abs(e["residual"])) < 0.01 * K0  # contact energy in E
        else:
            assert v_left == pytest.approx(10.0, rel=1e-6)  # straight through each other
            assert overlap > 0.95 * H


def test_contact_keys_are_checked_in_one_line():
    d = pf.load_scene("small").to_dict()
    with pytest.raises(pf.SceneError, match=r"contact.stiffness = 1.5 must lie in \(0, 1\]"):
        pf.Scene.from_dict(d | {"contact": {"stiffness": 1.5}})
    with pytest.raises(pf.SceneError, match=r"contact.radius = -0.001 must be positive"):
        pf.Scene.from_dict(d | {"contact": {"radius": -0.001}})
    with pytest.raises(pf.SceneError, match=r"unknown key contact.'raduis'. Did you mean 'radius'"):
        pf.Scene.from_dict(d | {"contact": {"raduis": 0.001}})
    setup = pf.Scene.from_dict(d | {"contact": {}}).build()
    assert float(setup.simulation.model.contact.radius) == pytest.approx(H)
    observed = {"K": pf.Energy("kinetic")}
    with pytest.raises(pf.SceneError, match=r"ReversibleAdjoint: its hand-written bond pass"):
        pf.observe(setup, observed, every=1, n_steps=1, adjoint=pf.ReversibleAdjoint())


def test_a_contact_run_maps_onto_its_nondimensional_form():
    from pdfrac_jax.nondim import Scales, state_to_dimensional, to_nondimensional

    d = _thrown(True).to_dict()
    d["precision"] = "float64"
    setup = pf.Scene.from_dict(d).build()
    sim = setup.simulation
    scales = Scales(length=0.1, time=1e-5, energy=float(sim.model.potential.C_plus))
    nd = to_nondimensional(sim, scales)
    assert float(nd.model.contact.radius) == pytest.approx(H / 0.1)
    out = pf.advance(sim, setup.state, 60)  # the faces pressed together
    back = state_to_dimensional(
        pf.advance(nd, pf.initial_state(nd, None, setup.state.v * 1e-5 / 0.1), 60), scales, sim
    )
    scale = float(jnp.max(jnp.abs(out.u)))
    np.testing.assert_allclose(np.asarray(back.u), np.asarray(out.u), atol=1e-9 * scale)
