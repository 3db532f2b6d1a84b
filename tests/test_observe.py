"""Differentiable runs: observe agrees with solve, its gradients with central differences
through the seed's smooth degradation laws, and its reverse mode is checkpointed."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pdfrac_jax as pf
from pdfrac_jax.calibrate import with_factors


def _setup(degradation: dict, precision="float64"):
    data = pf.load_scene("small").to_dict()
    data["precision"] = precision
    data["model"] = degradation
    return pf.Scene.from_dict(data).build()


def _with_load_scale(setup, scale):
    return with_factors(setup, {"load": scale})


def _central(f, x, rel=1e-4):
    h = rel * x
    return (f(x + h) - f(x - h)) / (2 * h)


def test_energies_by_name_are_the_full_set_and_trace_only_what_they_need():
    """An energy asked for alone is the full set's, bit for bit; the kinetic energy alone
    traces no bond pass (an observable of it, through observe's passes and their VJPs)."""
    setup = _setup({"degradation": "instant_break"})
    sim = setup.simulation
    state = pf.advance(sim, setup.state, 30)
    full = pf.energies(sim, state)
    assert tuple(full) == ("kinetic", "elastic", "damage", "external_work", "residual")
    for name in full:
        alone = pf.energies(sim, state, names=(name,))
        assert tuple(alone) == (name,) and np.array_equal(alone[name], full[name])
        assert np.array_equal(pf.Energy(name)(sim, state), full[name])

    def equations(name):
        jaxpr = jax.make_jaxpr(lambda s: pf.Energy(name)(sim, s))(state)
        return len(jaxpr.jaxpr.eqns)

    assert equations("kinetic") * 5 < equations("elastic")
    with pytest.raises(ValueError, match=r"'kinetc'; choose from \('kinetic'"):
        pf.energies(sim, state, names=("kinetc",))


def test_observe_agrees_with_solve():
    setup = _setup({"degradation": "instant_break"})
    every = 21
    observables = {name: pf.Energy(name) for name in ("kinetic", "elastic", "external_work")}
    observables["D"] = pf.DamageIntegral()
    out = pf.observe(setup, observables, every=every)
    sol = pf.solve(setup)  # frames every 21 steps (10 us)
    for name in ("kinetic", "elastic", "external_work"):
        np.testing.assert_allclose(out[name], sol.energies[name], rtol=1e-9, atol=1e-12)
    h2 = float(setup.simulation.lattice.spacing) ** 2
    np.testing.assert_allclose(out["D"], sol.fields["damage"].sum(axis=(1, 2)) * h2, rtol=1e-12)


@pytest.mark.slow  # verification tier (41 s of the default run)
@pytest.mark.parametrize(
    "model, rel_step, tolerance",
    [
        ({"degradation": "time_integrated", "failure_integral": 2e-9}, 1e-4, 1e-5),
        # The largest r over the steps switches steps as the load changes: D(scale) has
        # kinks, and central differences cross them (3.5% off at a step of 1e-3, 0.3% at
        # 1e-4, 3.4e-6 at 1e-5, 3.4e-8 at 1e-6): the autodiff slope is the exact one.
        ({"degradation": "max_strain", "onset_ratio": 1.0, "break_ratio": 3.0}, 1e-6, 1e-6),
    ],
    ids=["time_integrated", "max_strain_ramp"],
)
def test_gradient_through_smooth_degradation_matches_central_differences(
    model, rel_step, tolerance
):
    setup = _setup(model)
    n = 200  # 95 us: the pre-crack tip degrades

    def damage(scale):
        out = pf.observe(
            _with_load_scale(setup, scale), {"D": pf.DamageIntegral()}, every=20, n_steps=n
        )
        return out["D"][-1]

    grown = damage(1.0) - pf.observe(setup, {"D": pf.DamageIntegral()}, every=1, n_steps=1)["D"][0]
    assert grown > 0  # bonds really degrade in this run
    grad = jax.grad(damage)(jnp.asarray(1.0))
    fd = _central(damage, 1.0, rel=rel_step)
    assert abs(float(grad) / float(fd) - 1) < tolerance, (float(grad), float(fd))


@pytest.mark.slow  # verification tier (31 s of the default run)
def test_instant_breaking_gradient_sees_no_breaking_event():
    """The documented limit: autodiff through instant breaking differs from central
    differences once bonds break in the run, and agrees while none does."""
    setup = _setup({"degradation": "instant_break"})

    def kinetic(scale, n):
        out = pf.observe(
            _with_load_scale(setup, scale), {"K": pf.Energy("kinetic")}, every=n, n_steps=n
        )
        return out["K"][-1]

    early = 20  # no bond breaks yet
    g = jax.grad(lambda s: kinetic(s, early))(jnp.asarray(1.0))
    assert abs(float(g) / float(_central(lambda s: kinetic(s, early), 1.0)) - 1) < 1e-5
    late = 210
    g = jax.grad(lambda s: kinetic(s, late))(jnp.asarray(1.0))
    fd = _central(lambda s: kinetic(s, late), 1.0, rel=1e-3)
    assert abs(float(g) / float(fd) - 1) > 0.02


@pytest.mark.slow  # forward mode and a vmapped gradient compiled (~34 s)
def test_jacfwd_and_vmap_through_observe():
    setup = _setup({"degradation": "time_integrated", "failure_integral": 2e-9})
    probe = pf.Probe.at(setup.simulation.lattice, [[0.1, 0.09], [0.15, 0.02]])

    def probes(params):
        scale, density = params
        s = _with_load_scale(setup, scale)
        s = eqx.tree_at(lambda x: x.simulation.model.density, s, density)
        return pf.observe(s, {"u": probe}, every=30, n_steps=60)["u"][-1].ravel()

    rho = setup.simulation.model.density
    params = jnp.asarray([1.0, float(rho)])
    jac = jax.jacfwd(probes)(params)
    rev = jax.jacrev(probes)(params)
    np.testing.assert_allclose(jac, rev, rtol=1e-8, atol=1e-20)
    for i in range(2):  # each column against central differences
        h = 1e-5 * params[i]
        e = jnp.zeros(2).at[i].set(h)
        fd = (probes(params + e) - probes(params - e)) / (2 * h)
        np.testing.assert_allclose(jac[:, i], fd, rtol=1e-5, atol=1e-9 * float(jnp.abs(fd).max()))
    scales = jnp.asarray([0.5, 1.0, 1.5])
    batched = jax.vmap(lambda s: probes(jnp.stack([s, rho])))(scales)
    for i, s in enumerate(scales):
        np.testing.assert_allclose(batched[i], probes(jnp.stack([s, rho])), rtol=1e-12)


@pytest.mark.slow  # three compiles of reverse mode (~45 s); the flat memory of the
# reversible adjoint is its counterpart in tests/test_reversible.py
def test_reverse_mode_memory_grows_like_the_square_root_of_the_steps():
    setup = _setup({"degradation": "time_integrated", "failure_integral": 2e-9}, "float32")

    def working_memory(n_steps, **options):
        def loss(scale):
            out = pf.observe(
                _with_load_scale(setup, scale),
                {"K": pf.Energy("kinetic")},
                every=10,
                n_steps=n_steps,
                **options,
            )
            return out["K"].sum()

        compiled = jax.jit(jax.grad(loss)).lower(jnp.asarray(1.0, jnp.float32)).compile()
        return compiled.memory_analysis().temp_size_in_bytes

    short, long = working_memory(400), working_memory(6400)
    # 16x the steps: about 4x the stored states (the square root), not 16x.
    assert long < 6 * short, (short, long)
    one_level = working_memory(6400, block=10**9)
    assert long < 0.5 * one_level, (long, one_level)
