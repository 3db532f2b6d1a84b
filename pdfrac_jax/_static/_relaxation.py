"""Adaptive dynamic relaxation: the fallback where Newton fails (softening bonds, a crack
that runs at fixed load).

The free dofs move by velocity Verlet on the scaled residual (unit mass and time step:
every eigenvalue of the scaled stiffness lies in (0, 1], so the step is stable) with
Underwood's adaptive damping c = 2 sqrt(u K u / u u), K the diagonal stiffness estimated
from the last change of force; the law updates the bonds at every iteration, so a
crack that cannot stop at this load runs until it arrests or the body parts. It stops
when the residual meets Newton's criterion, or after max_iterations.
"""

import equinox as eqx
import jax.numpy as jnp
from jax import lax

from .._conditions import hold_static
from .._loads import body_force
from .._stepper import bond_update
from ._newton import norm, stiffness_scale


def _released(per_node, dtype):
    return jnp.zeros((), dtype) if per_node is None else jnp.sum(per_node)


def relax(sim, state, t, rtol, max_iterations):
    """(state at rest, iterations, converged, bonds broken, the energy the degradation
    released (J/m in 2D)) from `state` at time t."""
    lattice = sim.lattice
    scale = stiffness_scale(sim)
    held, free = hold_static(sim.motions, lattice.material, state.u, t)

    def force(u, intact, history):
        intact, history, f, released = bond_update(sim, u, intact, history)
        f = f + body_force(sim.loads, t, u)
        return jnp.where(free, f / scale, 0.0), intact, history, _released(released, u.dtype)

    f0, intact0, history0, released0 = force(held, state.intact, state.history)
    target = rtol * jnp.maximum(norm(f0), norm(held))

    def cond(carry):
        _, _, f, _, _, _, k = carry
        return (norm(f) > target) & (k < max_iterations)

    def body(carry):
        u, v, f, intact, history, released, k = carry
        u_new = jnp.where(free, u + v, held)
        f_new, intact, history, more = force(u_new, intact, history)
        # Underwood: the local stiffness from the change of force over the move
        du = u_new - u
        stiff = jnp.where(jnp.abs(du) > 0, -(f_new - f) / jnp.where(du != 0, du, 1.0), 0.0)
        c = 2.0 * jnp.sqrt(
            jnp.clip(jnp.sum(u_new * stiff * u_new), 0.0)
            / jnp.maximum(jnp.sum(u_new * u_new), jnp.finfo(u.dtype).tiny)
        )
        c = jnp.minimum(c, 1.9)
        v = ((2.0 - c) * v + 2.0 * f_new) / (2.0 + c)
        return u_new, jnp.where(free, v, 0.0), f_new, intact, history, released + more, k + 1

    zero = jnp.zeros((), jnp.int32)
    start = (held, jnp.zeros_like(held), f0, intact0, history0, released0, zero)
    u, _, f, intact, history, released, k = lax.while_loop(cond, body, start)
    broken = jnp.sum(state.intact & ~intact)
    out = eqx.tree_at(
        lambda s: (s.u, s.intact, s.history),
        state,
        (u, intact, history),
        is_leaf=lambda x: x is None,
    )
    return out, k, norm(f) <= target, broken, released
