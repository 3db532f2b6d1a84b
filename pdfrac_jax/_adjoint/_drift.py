"""How far the states the reversible adjoint rebuilds drift from the forward run's."""

import equinox as eqx
import jax.numpy as jnp
from jax import lax

from .._model import bond_r
from .._stepper import kick
from ._rebuild import force_at, step_back
from ._reversible import ReversibleAdjoint, _anchor_fields, _forward, check_reversible


class _Displacement(eqx.Module):
    def __call__(self, sim, state):
        return state.u


def reversal_error(setup, n_steps: int, every: int, adjoint: ReversibleAdjoint | None = None):
    """The drift of the reversible adjoint's rebuilt states, step by step backwards.

    Runs n_steps forward (keeping u at every `every`-th step, for the comparison only)
    and then backwards as `ReversibleAdjoint` (default: no anchors) rebuilds the states.

    Returns:
        (steps [n_obs + 1], drift [n_obs + 1]): at each observation step, the largest
        |u_rebuilt - u_forward| over the largest |u_forward| of the run; 0 at the last
        step and at the anchors, growing towards step 0 in between.
    """
    adjoint = ReversibleAdjoint() if adjoint is None else adjoint
    return _reversal_error(setup.simulation, setup.state, n_steps // every, every, adjoint)


@eqx.filter_jit
def _reversal_error(sim, state0, n_obs, every, adjoint):
    sim = check_reversible(sim, {})
    out, (final, broke_at, _, kept) = _forward(
        adjoint, sim, state0, {"u": _Displacement()}, every, n_obs
    )
    slots = jnp.asarray(adjoint.slots(n_obs))
    lattice, law = sim.lattice, sim.model.degradation
    r_c = sim.model.potential.critical_r

    def back(carry, n):
        u, w, history = carry
        force = force_at(sim, u, final.intact | (broke_at > n), history)  # state n's bonds
        t_prev = (n - 1).astype(sim.dt.dtype) * sim.dt
        a, _ = kick(sim, u, w, force, t_prev, n.astype(sim.dt.dtype) * sim.dt)
        if history is not None:
            r = bond_r(lattice, u)
            history = jnp.stack(
                [law.previous_history(history[k], r[k], r_c, sim.dt) for k in range(len(r))]
            )
        u, w = step_back(sim, n, u, w, a, state0.u)
        return (u, w, history), None

    def interval(carry, j):
        if kept:  # restart from the anchor's state
            slot = slots[j]
            at = jnp.maximum(slot, 0)
            exact = [lax.dynamic_index_in_dim(b, at, 0, False) for b in kept]
            u, w, history = carry
            u, w = jnp.where(slot >= 0, exact[0], u), jnp.where(slot >= 0, exact[1], w)
            if history is not None:
                history = jnp.where(slot >= 0, exact[2], history)
            carry = (u, w, history)
        carry, _ = lax.scan(back, carry, j * every - jnp.arange(every, dtype=j.dtype))
        return carry, carry[0]

    start = _anchor_fields(sim, final)
    start = start if len(start) == 3 else start + (None,)
    _, rebuilt = lax.scan(interval, start, jnp.arange(n_obs, 0, -1, dtype=jnp.int32))
    forward = out["u"][:-1][::-1]
    scale = jnp.max(jnp.abs(out["u"]))
    drift = jnp.max(jnp.abs(rebuilt - forward), axis=tuple(range(1, forward.ndim))) / scale
    steps = every * jnp.arange(n_obs + 1)
    return steps, jnp.concatenate([drift[::-1], jnp.zeros(1, drift.dtype)])
