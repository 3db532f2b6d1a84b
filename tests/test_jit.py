"""The solver's jit wrapper: light compile options change nothing but compile time."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import glass_model, plate, simulation

import pdfrac_jax as pf

FIELDS = ("u", "v", "damage", "W", "Z")


def _broken_state(dtype):
    lat = plate(40, 24, precracks=(pf.Segment((0.0, 0.024), (0.03, 0.024)),), dtype=dtype)
    sim = simulation(lat, glass_model(dtype=dtype))
    x, y = np.meshgrid(*lat.coordinates(), indexing="ij")
    u0 = 4e-4 * np.stack([np.sin(70 * x + 20 * y), np.cos(55 * y) * x / x.max()])
    state = pf.advance(sim, pf.initial_state(sim, u0), 20)
    assert 0 < int(np.sum(~np.asarray(state.intact) & np.asarray(lat.intact0)))  # bonds broke
    return sim, state


@pytest.mark.parametrize(
    # float32: verification tier (18 s of the default run)
    "dtype",
    [pytest.param(jnp.float32, marks=pytest.mark.slow), jnp.float64],
)
def test_light_frame_program_equals_the_default_one(dtype):
    if jax.default_backend() != "cpu":
        pytest.skip("light compile options are set for the CPU only")
    sim, state = _broken_state(dtype)
    # Called at the top level, compute_frame compiles with the light options; inside a
    # jit it is inlined into that program, compiled with XLA's defaults.
    light = jax.device_get(pf.compute_frame(sim, state, FIELDS))
    plain = jax.device_get(jax.jit(lambda s, st: pf.compute_frame(s, st, FIELDS))(sim, state))
    # Bit-identical on the development machine; the tolerance allows another summation
    # order on another CPU (sums over ~1e3 nodes and 1e4 bonds), nothing more.
    rtol = 1e-4 if dtype == jnp.float32 else 1e-12
    leaves = jax.tree_util.tree_leaves
    for a, b in zip(leaves(light), leaves(plain), strict=True):
        np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * float(np.max(np.abs(b))))


def test_light_programs_inline_under_transformations():
    # Compiler options are refused on a nested jit; the wrapper must fall back to the
    # plain variant under jit, grad and vmap, even when no argument is traced.
    lat = plate(10, 8)
    model = glass_model()
    top = float(pf.stable_time_step(model, lat))
    assert float(jax.jit(lambda: pf.stable_time_step(model, lat))()) == pytest.approx(top)

    def limit(scale):
        m = pf.Model(
            potential=model.potential, density=model.density * scale, influence=model.influence
        )
        return pf.stable_time_step(m, lat)

    # dt ~ sqrt(density): d log dt / d log scale = 1/2.
    assert float(jax.grad(limit)(1.0)) == pytest.approx(0.5 * top, rel=1e-6)
    assert np.allclose(jax.vmap(limit)(jnp.ones(3)), top)
