"""The reversible adjoint's forward run: the steps in fixed point, the step each bond
broke at, and the observations."""

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from .._state import State
from .._stepper import fold
from ._fixed import fixed_step, largest, to_fixed


def _measure(sim, observables, state):
    return {name: o(sim, state) for name, o in observables.items()}


def _scalars(state: State):
    return (state.time, state.step, state.external_work, state.damage_energy, state.nonfinite_step)


def materialized(sim):
    """The Simulation's arrays behind an optimization barrier: the forward and backward
    passes must compute each force bit for bit alike, and XLA fused a field computed
    outside them (a fitted load: field x factor) into each pass's loop differently (with
    64-bit JAX on, a float32 run's rebuilt states missed the forward ones)."""
    arrays, rest = eqx.partition(sim, eqx.is_inexact_array)
    return eqx.combine(lax.optimization_barrier(arrays), rest)


def _forward(sim, grid, state, observables, every, n_obs):
    """The run in fixed point, with the step each bond broke at."""
    sim = materialized(sim)
    dtype = jnp.int16 if every * n_obs < 2**15 else jnp.int32

    def one(carry, _):
        s, U, V, broke_at = carry
        new, U, V = fixed_step(sim, grid, s, U, V)
        broke_at = jnp.where(s.intact & ~new.intact, new.step.astype(dtype), broke_at)
        return (new, U, V, broke_at), None

    def interval(carry, _):
        carry, _ = lax.scan(one, carry, None, length=every)
        s, U, V, broke_at = carry
        s = fold(s)
        return (s, U, V, broke_at), (_measure(sim, observables, s), _scalars(s), largest(U))

    U, V = to_fixed(sim, grid, state)
    # The start state on the grid (what the run starts from, and the backward pass ends at).
    state = eqx.tree_at(lambda s: (s.u, s.v), state, (grid.real(U), grid.real(V) / sim.dt))
    start = (state, U, V, jnp.zeros(state.intact.shape, dtype))
    (final, U, V, broke_at), (ys, scalars, extent) = lax.scan(interval, start, None, length=n_obs)
    first = jax.tree.map(lambda x: x[None], _measure(sim, observables, state))
    out = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), first, ys)
    out = eqx.error_if(out, grid.out_of_range(extent), _RANGE_MESSAGE)
    return out, (final, U, V, broke_at, scalars)


_RANGE_MESSAGE = (
    "pdfrac_jax: a displacement left the reversible adjoint's fixed-point range (2^11 grid "
    "spacings); use observe's default adjoint."
)


def _largest(x):
    return jnp.max(jnp.abs(x))
