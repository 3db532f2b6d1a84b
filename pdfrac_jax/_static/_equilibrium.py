"""Static equilibrium at a load time: Newton-Krylov on the energy.

At time t the displacement conditions hold their dofs at U(t) and the loads are b(t); the
free dofs solve f(u) + b(t) = 0 with the bond state (intact, history) frozen. That is
the stationarity of E - W, so Newton's matrix is the lattice's stiffness: its product
with a vector is one `jax.jvp` of the force (a stencil pass of the same shape, g'' in
place of g'), symmetric, and positive definite while the bonds stay on the convex part
of their potential, which conjugate gradients solve matrix-free. The unknowns are scaled
to metres (the force density over the lattice's largest stiffness rho omega_max^2, so
every eigenvalue lies in (0, 1]). Gradients by the implicit function theorem: one more
conjugate-gradient solve, however many Newton steps (`_newton`). lineax's CG was tried
and left: its tolerance is per entry (atol + rtol |b_i|), which a cotangent with zero
entries (any observable that reads part of the field) never meets.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from .._conditions import hold_static, static_reactions
from .._errors import SceneError
from .._loads import body_force
from .._model import internal_force
from .._state import State
from ._newton import KRYLOV_RTOL, conjugate_gradients, newton_krylov, stiffness_scale

_RTOL = {jnp.dtype(jnp.float32): 1e-5, jnp.dtype(jnp.float64): 1e-10}


class Equilibrium(eqx.Module):
    """An equilibrium and how it was reached.

    state: u at equilibrium (v = 0, a = the force density over rho: zero on the free
    dofs to the tolerance, the reactions' on the held ones), time t, the bond state as
    given; reactions: per displacement condition, the force it exerts on the body,
    [n_motions, d] (N/m in 2D); newton_steps; residual: the largest force density on a
    free dof over the largest on a held one (or over the loads' largest); converged.
    """

    state: State
    reactions: Float[Array, "motions dim"]
    newton_steps: Int[Array, ""]
    residual: Float[Array, ""]
    converged: Bool[Array, ""]


def check_static(sim) -> None:
    """The conditions an equilibrium can hold, or a SceneError saying why not."""
    for m in sim.motions:
        if m.kind != "displacement":
            raise SceneError(
                f"equilibrium: motion {m.name!r} prescribes a velocity; at equilibrium a "
                "grip is a displacement: give it kind = 'displacement'."
            )
    if sim.impactors or sim.model.contact is not None:
        raise SceneError("equilibrium: contact and impactors are not solved statically yet.")


def _total_force(sim, u, intact, history, t):
    """The internal and body force density at u with a given bond state, time t."""
    return internal_force(sim.model, sim.lattice, u, intact, history) + body_force(sim.loads, t, u)


def _residual(u, args):
    """The free dofs' force density over the stiffness scale (m), u - U on the others:
    the held entries of u do not reach the force, so the Jacobian stays symmetric."""
    sim, intact, history, t, held, free, scale = args
    f = _total_force(sim, jnp.where(free, u, held), intact, history, t)
    return jnp.where(free, -f / scale, u - held)


def _predictor(args, u_start, krylov_steps):
    """Newton's start: the linear response about u_start to the step in the held values
    and loads (the tangent at u_start, where the field is smooth). Started from the held
    values themselves, the whole step in U sat in the grip's first layer of bonds
    (strain U/h, past the peak of the potential) and Newton went astray."""
    sim, intact, history, t, held, free, scale = args

    def scaled_force(u):
        return jnp.where(free, -_total_force(sim, u, intact, history, t) / scale, 0.0)

    jump = jnp.where(free, 0.0, held - u_start)
    residual, tangent = jax.linearize(scaled_force, u_start)
    pushed = tangent(jump)

    def apply(v):
        return jnp.where(free, tangent(jnp.where(free, v, 0.0)), v)

    rtol = KRYLOV_RTOL[jnp.dtype(u_start.dtype)]
    step, _ = conjugate_gradients(apply, -(residual + pushed), rtol, krylov_steps)
    return u_start + jump + jnp.where(free, step, 0.0)


def equilibrium(
    sim,
    state: State,
    time,
    *,
    rtol: float | None = None,
    max_steps: int = 64,
    krylov_steps: int | None = None,
) -> Equilibrium:
    """The equilibrium at `time` (s) from `state`'s u, with its bond state frozen.

    Arguments:
        sim: the Simulation (displacement conditions only; `check_static`).
        state: where Newton starts (its u) and the bond state (intact, history).
        time: the load time: the conditions' U(t) and the loads' b(t).
        rtol: Newton stops once the scaled residual's norm (m) is rtol times the
            larger of its first value and the start's norm (default 1e-10 in float64,
            1e-5 in float32); the conjugate gradients solve each Newton step to 1e-3
            of its residual (1e-2 in float32).
        max_steps: Newton steps allowed; krylov_steps: conjugate-gradient iterations
            per step (default 20 x the largest grid side).

    Reverse-mode differentiable with respect to any array of the Simulation (C, beta,
    the conditions' values, the loads) by the implicit function theorem; the start
    state's u is only where Newton starts and gets no gradient.
    """
    check_static(sim)
    dtype = state.u.dtype
    t = jnp.asarray(time, dtype)
    rtol = _RTOL[jnp.dtype(dtype)] if rtol is None else rtol
    lattice = sim.lattice
    held, free = hold_static(sim.motions, lattice.material, state.u, t)
    scale = stiffness_scale(sim).astype(dtype)
    krylov_steps = 20 * max(lattice.shape) if krylov_steps is None else krylov_steps
    args = (sim, state.intact, state.history, t, held, free, scale)
    start = _predictor(args, jnp.where(lattice.material, state.u, 0.0), krylov_steps)
    value, steps, converged = newton_krylov(_residual, start, args, rtol, max_steps, krylov_steps)
    u = jnp.where(free, value, held)
    force = jnp.where(lattice.material, _total_force(sim, u, state.intact, state.history, t), 0.0)
    on_free = jnp.max(jnp.abs(jnp.where(free, force, 0.0)))
    on_held = jnp.max(jnp.abs(jnp.where(free, 0.0, force)))
    loads = jnp.max(jnp.abs(body_force(sim.loads, t, u)))
    reference = jnp.maximum(jnp.maximum(on_held, loads), jnp.finfo(dtype).tiny)
    zero = jnp.zeros_like(u)
    new = eqx.tree_at(
        lambda s: (s.u, s.v, s.a, s.time),
        state,
        (u, zero, force / sim.model.density, t),
    )
    volume = lattice.node_volume()
    reactions = (
        static_reactions(sim.motions, volume, force, t)
        if sim.motions
        else jnp.zeros((0, lattice.dim), dtype)
    )
    return Equilibrium(
        state=new,
        reactions=reactions,
        newton_steps=steps,
        residual=on_free / reference,
        converged=converged,
    )
