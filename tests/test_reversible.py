"""The reversible adjoint: its backward pass meets the forward states exactly, its
gradients agree with the checkpointed autodiff path and with central differences, for
loads, potential parameters, grips and initial velocities, in memory that does not grow
with the number of steps."""

import os
import pathlib
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import small_notched_block

import pdfrac_jax as pf
from pdfrac_jax.analysis import reversal_error
from pdfrac_jax.calibrate import with_factors

HELD = pathlib.Path(__file__).with_name("held_plate.toml")
TIME_INTEGRATED = {"degradation": "time_integrated", "failure_integral": 2e-9}


def _setup(model=None, precision="float64", scene="small"):
    data = pf.load_scene(scene).to_dict()
    data["precision"] = precision
    if model is not None:
        data["model"] = model
    return pf.Scene.from_dict(data).build()


def _energies_and_damage(setup, n_steps, options, every=20):
    observables = {name: pf.Energy(name) for name in ("kinetic", "elastic", "external_work")}
    observables["damage_energy"] = pf.Energy("damage")
    observables["D"] = pf.DamageIntegral()
    observables["probe"] = pf.Probe.at(setup.simulation.lattice, [[0.1, 0.06]], "v")

    def loss(theta):
        run = with_factors(setup, {"load": theta[0], "bond_energy": theta[1], "beta": theta[2]})
        out = pf.observe(run, observables, every=every, n_steps=n_steps, **options)
        return (
            sum(jnp.sum(out[k]) for k in ("kinetic", "elastic", "external_work"))
            + 2.0 * jnp.sum(out["damage_energy"])
            + 1e3 * jnp.sum(out["D"])
            + jnp.sum(out["probe"] ** 2)
        )

    return loss


@pytest.mark.slow  # verification tier (62 s of the default run)
@pytest.mark.parametrize(
    "model",
    [None, TIME_INTEGRATED],
    ids=["instant", "time_integrated"],
)
def test_reversible_gradient_agrees_with_autodiff(model):
    setup = _setup(model)
    theta = jnp.ones(3, jnp.float64)
    grads = {}
    # the reference: plain autodiff through one scan (the quickest to compile)
    reference = dict(block=10**9, checkpoint_steps=False)
    reversible = dict(adjoint=pf.ReversibleAdjoint())
    for name, options in (("autodiff", reference), ("reversible", reversible)):
        loss = _energies_and_damage(setup, 200, options)
        value, grads[name] = jax.jit(jax.value_and_grad(loss))(theta)
        assert np.isfinite(float(value))
    # The reversible forward runs on a fixed-point grid (2^-52 of the spacing): the two
    # gradients differ by that rounding, not by a missing term.
    np.testing.assert_allclose(grads["reversible"], grads["autodiff"], rtol=1e-8)


@pytest.mark.slow
def test_reversible_gradient_matches_central_differences():
    setup = _setup(TIME_INTEGRATED)
    observables = {"D": pf.DamageIntegral()}
    adjoint = pf.ReversibleAdjoint()

    def damage(scale):
        run = with_factors(setup, {"load": scale})
        return pf.observe(run, observables, every=20, n_steps=200, adjoint=adjoint)["D"][-1]

    step = 1e-4
    central = (damage(1.0 + step) - damage(1.0 - step)) / (2 * step)
    slope = jax.grad(damage)(jnp.asarray(1.0, jnp.float64))
    assert float(central) > 0
    np.testing.assert_allclose(float(slope), float(central), rtol=1e-5)


@pytest.mark.parametrize(
    "model, n_steps", [(None, 1000), (TIME_INTEGRATED, 600)], ids=["instant", "time_integrated"]
)
def test_reversal_is_exact_through_fracture_in_float32(model, n_steps):
    # Rebuilt in floating point, these runs drift by 1.7e-2 of the largest |u| (instant
    # breaking, 1000 steps); the fixed-point forward run is undone bit for bit.
    setup = _setup(model, precision="float32")
    steps, difference = reversal_error(setup, n_steps, 100)
    assert steps.tolist() == list(range(0, n_steps + 1, 100))
    assert float(jnp.max(difference)) == 0.0
    assert int(jnp.sum(setup.state.intact)) > 0


def _wide(precision, m=5):
    """The small plate at m = 5: 34 half offsets, the step unrolled on stacks of offsets
    (m = 6: 54, the step as the scan over rows)."""
    data = pf.load_scene("small").to_dict()
    data["precision"], data["grid"]["horizon"] = precision, m * data["grid"]["spacing"]
    return pf.Scene.from_dict(data).build()


@pytest.mark.parametrize("m, offsets", [(6, 54), (5, 34)], ids=["m = 6, rows", "m = 5, on stacks"])
def test_reversal_is_exact_with_a_wide_stencil(m, offsets):
    # The backward pass reads the force by the step's own expression (the rows' pass, or
    # the stacks' magnitudes as the step makes them): with another one it missed the
    # forward states by 3.6e-2 of the largest |u| over 400 steps (m = 5, on rows then).
    setup = _wide("float32", m)
    assert len(setup.simulation.lattice.offsets) == offsets
    steps, difference = reversal_error(setup, 400, 100)
    assert float(jnp.max(difference)) == 0.0


@pytest.mark.slow  # verification tier
@pytest.mark.parametrize(
    "m, thickness, offsets",
    [(3, 0.024, 46), (3, 0.026, 46), (4, 0.024, 125)],
    ids=["m = 3, rows", "m = 3, stacks", "m = 4, stacks"],
)
def test_reversal_is_exact_through_fracture_in_3d(m, thickness, offsets):
    # 24 x 20 x 12 nodes: the last axis with its halo is 16 at m = 3 (the step on rows)
    # and 18 at m = 4 (on stacks, which hold 3D bonds on the grid); 13 nodes: m = 3 on
    # stacks
    setup = pf.Scene.from_dict(small_notched_block(thickness, m)).build()
    assert len(setup.simulation.lattice.offsets) == offsets
    steps, difference = reversal_error(setup, 300, 100)
    assert float(jnp.max(difference)) == 0.0
    final = pf.advance(setup.simulation, setup.state, 300)
    assert int(jnp.sum(setup.simulation.lattice.intact0 & ~final.intact)) > 100  # it broke


@pytest.mark.slow
def test_reversible_gradient_with_a_wide_stencil_meets_autodiff():
    setup = _wide("float64")
    observables = {"K": pf.Energy("kinetic"), "D": pf.DamageIntegral()}

    def loss(theta, **options):
        run = with_factors(setup, {"load": theta[0], "beta": theta[1]})
        out = pf.observe(run, observables, every=20, n_steps=120, **options)
        return jnp.sum(out["K"]) + 1e3 * jnp.sum(out["D"])

    theta = jnp.asarray([1.0, 1.0])
    reversible = jax.grad(lambda t: loss(t, adjoint=pf.ReversibleAdjoint()))(theta)
    np.testing.assert_allclose(reversible, jax.grad(loss)(theta), rtol=5e-8)  # 2.0e-8


@pytest.mark.slow  # verification tier (39 s of the default run)
def test_a_compiled_float32_gradient_of_a_fitted_load_meets_the_forward_states():
    # Under jit (64-bit JAX on, as here) XLA fused the fitted field (field x factor) into
    # the forward and backward loops differently, and the rebuilt states missed the
    # forward ones once bonds broke; the passes now read the Simulation materialized.
    setup = _setup(precision="float32")
    observables = {"K": pf.Energy("kinetic"), "D": pf.DamageIntegral()}

    def loss(scale, **options):
        run = with_factors(setup, {"load": scale})
        out = pf.observe(run, observables, every=10, n_steps=600, **options)
        return jnp.sum(out["K"]) + jnp.sum(out["D"])

    one = jnp.asarray(1.0, jnp.float32)
    _, slope = jax.jit(jax.value_and_grad(lambda s: loss(s, adjoint=pf.ReversibleAdjoint())))(one)
    _, reference = jax.jit(jax.value_and_grad(loss))(one)
    assert float(reference) > 0
    # Measured: float64 141871.26 (both adjoints); float32 checkpointed 141859 (-0.008%),
    # reversible 140962 (-0.64%; -0.45% without 64-bit JAX); on an AMD EPYC host XLA
    # rounds float32 differently: checkpointed 141291 (-0.41%), reversible 144170
    # (+1.62%). Bonds that break a step apart put the gradient on a neighbouring smooth
    # piece; a missing term would be off by far more.
    np.testing.assert_allclose(float(slope), float(reference), rtol=3e-2)


def test_reversible_forward_is_the_run_to_rounding():
    setup = _setup(precision="float32")
    observables = {"K": pf.Energy("kinetic"), "D": pf.DamageIntegral()}
    plain = pf.observe(setup, observables, every=50, n_steps=1000)
    fixed = pf.observe(setup, observables, every=50, n_steps=1000, adjoint=pf.ReversibleAdjoint())
    assert float(plain["D"][-1]) > 0  # bonds have broken
    # as close as the float32 run is to the float64 one (1.1e-6 and 1.9e-7 here)
    np.testing.assert_allclose(fixed["K"], plain["K"], rtol=1e-5)
    np.testing.assert_allclose(fixed["D"], plain["D"], rtol=1e-5)


@pytest.mark.slow
def test_gradient_with_respect_to_grip_velocity_and_initial_velocity():
    data = pf.load_scene(str(HELD)).to_dict()
    data["precision"] = "float64"
    setup = pf.Scene.from_dict(data).build()
    top = [m.name for m in setup.simulation.motions].index("top")
    observables = {
        "R": pf.Reaction("top"),
        "K": pf.Energy("kinetic"),
        "u": pf.Probe.at(setup.simulation.lattice, [[0.1, 0.07], [0.04, 0.052]], "u"),
    }

    def observed(theta, options):
        sim = eqx.tree_at(
            lambda s: s.motions[top].values,
            setup.simulation,
            setup.simulation.motions[top].values * theta[0],
        )
        state = eqx.tree_at(lambda s: s.v, setup.state, setup.state.v + theta[1])
        run = eqx.tree_at(lambda s: (s.simulation, s.state), setup, (sim, state))
        out = pf.observe(run, observables, every=25, n_steps=100, **options)
        return jnp.sum(out["R"] ** 2) * 1e-12 + jnp.sum(out["K"]) + 1e6 * jnp.sum(out["u"])

    theta = jnp.asarray([1.0, 0.0], jnp.float64)
    reference = jax.grad(lambda t: observed(t, dict(block=10**9, checkpoint_steps=False)))(theta)
    reversible = jax.grad(lambda t: observed(t, dict(adjoint=pf.ReversibleAdjoint())))(theta)
    assert np.all(np.abs(np.asarray(reference)) > 0)
    np.testing.assert_allclose(reversible, reference, rtol=1e-7)


@pytest.mark.slow
def test_reversible_memory_does_not_grow_with_the_steps():
    setup = _setup(precision="float32")
    observables = {"K": pf.Energy("kinetic")}

    def temp_bytes(n_steps):
        def loss(scale):
            run = with_factors(setup, {"load": scale})
            out = pf.observe(
                run, observables, every=10, n_steps=n_steps, adjoint=pf.ReversibleAdjoint()
            )
            return jnp.sum(out["K"])

        compiled = jax.jit(jax.grad(loss)).lower(jnp.asarray(1.0)).compile()
        return compiled.memory_analysis().temp_size_in_bytes

    short, long = temp_bytes(1000), temp_bytes(10000)
    state_bytes = sum(x.nbytes for x in jax.tree_util.tree_leaves(setup.state))
    # The observations themselves grow (n_obs floats); everything else is fixed.
    assert long - short < 0.05 * short + 8 * 1000
    assert short < 20 * state_bytes


@pytest.mark.slow
def test_vmap_of_the_reversible_gradient():
    setup = _setup(precision="float64")
    observables = {"K": pf.Energy("kinetic")}

    def loss(scale):
        run = with_factors(setup, {"load": scale})
        out = pf.observe(run, observables, every=10, n_steps=30, adjoint=pf.ReversibleAdjoint())
        return jnp.sum(out["K"])

    scales = jnp.asarray([0.9, 1.1], jnp.float64)
    batched = jax.vmap(jax.grad(loss))(scales)
    one_by_one = [jax.grad(loss)(s) for s in scales]
    np.testing.assert_allclose(batched, one_by_one, rtol=1e-10)


def test_reversible_refusals():
    setup = _setup({"degradation": "max_strain", "onset_ratio": 1.0, "break_ratio": 3.0})
    with pytest.raises(pf.SceneError, match="MaxStrainDegradation law cannot be run backwards"):
        pf.observe(
            setup, {"K": pf.Energy("kinetic")}, every=10, n_steps=20, adjoint=pf.ReversibleAdjoint()
        )
    held = pf.load_scene(str(HELD)).build()
    with pytest.raises(pf.SceneError, match="read the tracked energies"):
        pf.observe(
            held,
            {"W": pf.Energy("external_work")},
            every=10,
            n_steps=20,
            adjoint=pf.ReversibleAdjoint(),
        )
    with pytest.raises(TypeError, match="ReversibleAdjoint"):
        pf.observe(held, {"K": pf.Energy("kinetic")}, every=10, n_steps=20, adjoint="reversible")


_WITHOUT_X64 = """
import jax, jax.numpy as jnp
import pdfrac_jax as pf
from pdfrac_jax.calibrate import with_factors

assert not jax.config.jax_enable_x64
data = pf.load_scene("small").to_dict()
data["precision"] = "float32"
setup = pf.Scene.from_dict(data).build()
observables = {"K": pf.Energy("kinetic"), "D": pf.DamageIntegral()}
# a tolerance below any rounding: the gradient raises unless the start state is met exactly
exact = pf.ReversibleAdjoint(tolerance=1e-30)

def loss(scale):
    run = with_factors(setup, {"load": scale})
    out = pf.observe(run, observables, every=10, n_steps=1000, adjoint=exact)
    return jnp.sum(out["K"]) + jnp.sum(out["D"]), out["D"]

(value, damage), slope = jax.value_and_grad(loss, has_aux=True)(jnp.float32(1.0))
print(float(damage[0]), float(damage[-1]), float(slope))
"""


def test_reversal_is_exact_without_64_bit_jax():
    # The fixed-point words are int64 even where JAX runs without 64-bit types (made and
    # summed under jax.enable_x64); the suite runs with them, so a child runs without.
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    done = subprocess.run(
        [sys.executable, "-c", _WITHOUT_X64], env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    damage_start, damage_end, slope = map(float, done.stdout.split())
    assert damage_end > damage_start  # bonds broke on the way
    assert slope > 0


def test_a_displacement_past_the_fixed_point_range_raises():
    # 2^12 grid spacings of rigid translation (no force): the range is 2^11.
    setup = _setup()
    h = setup.simulation.lattice.spacing
    far = eqx.tree_at(lambda s: s.state.u, setup, jnp.full_like(setup.state.u, 4096 * h))
    observables = {"K": pf.Energy("kinetic")}
    near = eqx.tree_at(lambda s: s.state.u, setup, jnp.full_like(setup.state.u, 1024 * h))
    out = pf.observe(near, observables, every=5, n_steps=10, adjoint=pf.ReversibleAdjoint())
    assert np.all(np.isfinite(out["K"]))
    with pytest.raises(Exception, match="fixed-point range"):
        pf.observe(far, observables, every=5, n_steps=10, adjoint=pf.ReversibleAdjoint())


def test_a_non_finite_force_reaches_the_observables_as_in_a_float_run():
    # The kick of a NaN force rounds to 0 in fixed point; the state carries the NaN on.
    setup = _setup()
    observables = {"K": pf.Energy("kinetic")}
    broken = with_factors(setup, {"load": jnp.asarray(jnp.nan)})
    plain = pf.observe(broken, observables, every=5, n_steps=10)
    fixed = pf.observe(broken, observables, every=5, n_steps=10, adjoint=pf.ReversibleAdjoint())
    assert np.all(np.isnan(plain["K"][1:])) and np.all(np.isnan(fixed["K"][1:]))
