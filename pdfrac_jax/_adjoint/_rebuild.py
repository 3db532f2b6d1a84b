"""The state at an observation step, rebuilt from the fixed-point U and V_half."""

import equinox as eqx
import jax.numpy as jnp

from .._conditions import hold_velocities
from .._model import internal_force
from .._stepper import kick
from ._fixed import fixed_step_back, velocity_at


def rebuilt_state(sim, grid, template, n, U, W, intact, history, scalars, U_start):
    """The state at step n from its U, the next step's V_half W and the bond state (one
    force pass for a and v); held dofs' v as their conditions set it."""
    t_prev = (n - 1).astype(sim.dt.dtype) * sim.dt
    u = grid.real(U)
    force = internal_force(sim.model, sim.lattice, u, intact, history)
    a, _ = kick(sim, u, u, force, t_prev, scalars[0])
    v = velocity_at(sim, grid, W, a)
    if sim.motions:  # on held dofs, v needs only U before the step (any a will do)
        U_prev, _ = fixed_step_back(sim, grid, n, U, W, a, U_start)
        v = hold_velocities(sim.motions, grid.real(U_prev), v, t_prev, sim.dt)
    time, step_n, work, damage, nonfinite = scalars
    zeros = jnp.zeros(sim.lattice.shape, u.dtype)
    return eqx.tree_at(
        lambda s: (
            s.u,
            s.v,
            s.a,
            s.intact,
            s.history,
            s.time,
            s.step,
            s.external_work,
            s.damage_energy,
            s.pending_external_work,
            s.pending_damage_energy,
            s.nonfinite_step,
        ),
        template,
        (u, v, a, intact, history, time, step_n, work, damage, zeros, zeros, nonfinite),
        is_leaf=lambda x: x is None,
    )
