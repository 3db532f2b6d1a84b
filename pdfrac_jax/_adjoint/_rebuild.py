"""Rebuilding states backwards: the kinematics of a step undone, and how far the rebuilt
states drift from the forward run's (`reversal_error`)."""

import equinox as eqx
import jax.numpy as jnp

from .._conditions import hold_velocities
from .._conditions._box import window
from .._conditions._motion import _hold_each
from .._model import bond_gamma, bond_r, force_density
from .._stepper import kick


def force_at(sim, u, intact, history):
    """The internal force density at u with a given bond state (a plain forward pass)."""
    gamma = bond_gamma(sim.model, sim.lattice, intact, history)
    return force_density(sim.model, sim.lattice, bond_r(sim.lattice, u), gamma)


def previous_u(sim, n, u, u_free, u_start):
    """u before step n: u_free on free dofs; on the dofs a condition held in the step,
    u - dt V(t + dt/2) (velocity) or U(t) (displacement; the start state's at t = 0)."""
    dt = sim.dt
    t = (n - 1).astype(dt.dtype) * dt

    def target(m, row, c):
        if m.kind == "velocity":
            return u[c][window(m.box)] - dt * m.value(row, t + 0.5 * dt)
        return jnp.where(n > 1, m.value(row, t), u_start[c][window(m.box)])

    return _hold_each(sim.motions, u_free, t, target)


def rebuilt_state(sim, template, n, u, w, intact, history, scalars, u_prev):
    """The state at step n from u, the next step's v_half w and the bond state (one
    force pass for a and v); held dofs' v as their conditions set it."""
    t_prev = (n - 1).astype(sim.dt.dtype) * sim.dt
    force = force_at(sim, u, intact, history)
    a, _ = kick(sim, u, w, force, t_prev, scalars[0])
    v = w - 0.5 * sim.dt * a
    if sim.motions:
        v = hold_velocities(sim.motions, u_prev, v, t_prev, sim.dt)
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


def step_back(sim, n, u, w, a, u_start):
    """u and v_half before step n from u_n, the next step's v_half w and a_n."""
    w_prev = w - sim.dt * a
    u_prev = u - sim.dt * w_prev
    if sim.motions:
        u_prev = previous_u(sim, n, u, u_prev, u_start)
    return u_prev, w_prev
