"""How far the states the reversible adjoint rebuilds are from the forward run's."""

import equinox as eqx
import jax.numpy as jnp
from jax import lax

from .._stepper import kick
from ._bonds import bond_parameters, reverse_bond_pass
from ._fixed import add, fixed_point_simulation, fixed_step_back
from ._forward import _forward
from ._reversible import check_reversible


class _Displacement(eqx.Module):
    def __call__(self, sim, state):
        return state.u


def reversal_error(setup, n_steps: int, every: int):
    """The difference between the states the reversible adjoint rebuilds and the
    forward run's, at every `every`-th step of an n_steps run.

    Runs the fixed-point forward run (keeping u at the observations, for the
    comparison only), then the backward pass's rebuilding with the same force pass.

    Returns:
        (steps [n_obs + 1], difference [n_obs + 1]): the largest |u_rebuilt - u_forward|
        over the largest |u_forward| of the run; 0 wherever the reversal is exact.
    """
    sim = check_reversible(setup.simulation, {})
    return _reversal_error(sim, setup.state, n_steps // every, every)


@eqx.filter_jit
def _reversal_error(sim, state0, n_obs, every):
    sim, grid = fixed_point_simulation(sim)
    probe = {"u": _Displacement()}
    out, (final, U, V, broke_at, _) = _forward(sim, grid, state0, probe, every, n_obs)
    U_start = grid.fixed(state0.u)
    params = bond_parameters(sim)
    zero = jnp.zeros_like(final.u)

    broke_ext = sim.lattice.pad(broke_at)

    def back(carry, n):
        U, W, intact_ext, history = carry
        cot_history = None if history is None else jnp.zeros_like(history)
        force, intact_ext, history, *_ = reverse_bond_pass(
            sim,
            params,
            grid.real(U),
            intact_ext,
            history,
            broke_ext == n.astype(broke_ext.dtype),
            zero,
            cot_history,
            zero[0],
        )
        a, _ = kick(
            sim,
            zero,
            zero,
            force,
            (n - 1).astype(sim.dt.dtype) * sim.dt,
            n.astype(sim.dt.dtype) * sim.dt,
        )
        U, W = fixed_step_back(sim, grid, n, U, W, a, U_start)
        return (U, W, intact_ext, history), None

    def interval(carry, j):
        carry, _ = lax.scan(back, carry, j * every - jnp.arange(every, dtype=j.dtype))
        return carry, grid.real(carry[0])

    W = add(V, grid.count(final.a * (sim.dt * sim.dt / (2.0 * grid.q))))
    start = (U, W, sim.lattice.pad(final.intact, fill=False), final.history)
    _, rebuilt = lax.scan(interval, start, jnp.arange(n_obs, 0, -1, dtype=jnp.int32))
    forward = out["u"][:-1][::-1]
    scale = jnp.max(jnp.abs(out["u"]))
    difference = jnp.max(jnp.abs(rebuilt - forward), axis=tuple(range(1, forward.ndim))) / scale
    steps = every * jnp.arange(n_obs + 1)
    return steps, jnp.concatenate([difference[::-1], jnp.zeros(1, difference.dtype)])
