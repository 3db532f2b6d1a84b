"""Reverse mode by running the steps backwards: no stored states, one bond pass a step.

The forward run is velocity Verlet in fixed point (`_fixed`), which the backward pass
undoes bit for bit: from the state after step n, U_(n-1) = U_n - V_half with V_half =
W_n - 2 R(a_n dt^2 / 2q) (W_n: the next step's V_half) and a_n = F(u_n)/rho. Breaking is
monotone, so the step at which each bond broke (recorded by the forward run, a small
integer per bond) restores the mask, and the time-integrated law's history, kept on a
grid, is its sum less the step's increment (`AbstractDegradation.previous_history`).
The backward pass rebuilds each state in turn and, at u_n, does in one hand-written pass
the force a_n needs and the transpose of the step's bond pass (`_bonds`); the node-level
pieces of the step (`drift`, `kick`, `step_work`) are differentiated by autodiff, the
rounding to the grid taken as the identity. Memory: the first and last states, the break
steps and the cotangents, whatever the number of steps.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from .._errors import SceneError
from .._stepper import Simulation, drift, kick, step_work
from ._bonds import bond_parameters, reverse_bond_pass
from ._fixed import add, fixed_point_simulation, fixed_step_back, subtract, to_fixed
from ._forward import _forward, _largest, _measure, materialized
from ._rebuild import rebuilt_state


class ReversibleAdjoint(eqx.Module):
    """Reverse mode through `observe` by running the steps backwards (see the module).

    About two forward runs of time (1.6-2.5x on the table of docs/differentiating.md) and
    a few states of memory whatever the number of steps, for the laws whose update can be
    undone (instant breaking, the time-integrated law, no degradation; not the max-strain
    law, `irreversible` says why). The forward run is computed in fixed point
    (`pdfrac_jax._adjoint._fixed`): its values differ from the default adjoint's float
    run by the rounding to the grid, and the backward pass meets every forward state
    exactly. Reverse mode only: `jax.jvp` and `jax.jacfwd` need the default
    (checkpointed) adjoint. The time step dt is not differentiated. With prescribed
    motion, the conditions' work is not tracked (Energy("external_work"), ("damage") and
    ("residual") are refused there).

    tolerance: the largest difference allowed between the start state and the one the
        backward pass rebuilds (max |u_rebuilt - u| over the largest |u| of the run): 0
        unless the forward run was not reproduced (a displacement past the fixed-point
        range, 2^11 grid spacings, already raises); beyond it the gradient raises. None:
        not checked.
    """

    tolerance: float | None = eqx.field(static=True, default=1e-6)

    def __check_init__(self):
        if self.tolerance is not None and not self.tolerance > 0:
            raise ValueError(
                f"ReversibleAdjoint(tolerance={self.tolerance!r}): give a positive number or None."
            )


def check_reversible(sim: Simulation, observables) -> Simulation:
    """The Simulation the reversible adjoint runs, or a SceneError saying why it cannot."""
    law = sim.model.degradation
    if law.irreversible is not None:
        raise SceneError(
            f"ReversibleAdjoint: the {type(law).__name__} law cannot be run backwards: "
            f"{law.irreversible}; use observe's default (checkpointed) adjoint."
        )
    if sim.lattice.shard_axis is not None:
        raise SceneError("ReversibleAdjoint: a grid split over devices is not supported.")
    if sim.impactors:
        raise SceneError(
            "ReversibleAdjoint: rigid impactors are not run backwards yet; observe a scene "
            "with [[impactor]] with the default (checkpointed) adjoint."
        )
    if sim.model.contact is not None:
        raise SceneError(
            "ReversibleAdjoint: its hand-written bond pass has no contact term yet; observe "
            "a scene with [contact] with the default (checkpointed) adjoint."
        )
    if sim.motions and sim.track_energy:
        from .._observe import Energy

        tracked = ("damage", "external_work", "residual")
        energy = [k for k, o in observables.items() if isinstance(o, Energy) and o.name in tracked]
        if energy:
            raise SceneError(
                f"ReversibleAdjoint: observables {energy} read the tracked energies, which a "
                "scene with prescribed motion does not track under this adjoint; observe "
                "them with the default (checkpointed) adjoint."
            )
        sim = dataclasses.replace(sim, track_energy=False)
    return sim


def _inexact(tree):
    return eqx.filter(tree, eqx.is_inexact_array)


def _zeros(tree):
    return jax.tree.map(jnp.zeros_like, _inexact(tree))


def _accumulate(total, part):
    """total + part over total's arrays (part's None leaves count as zeros)."""
    part = _inexact(part)
    return jax.tree.map(
        lambda t, p: t if t is None or p is None else t + p,
        total,
        part,
        is_leaf=lambda x: x is None,
    )


def _or_zeros(x, like):
    return jnp.zeros_like(like) if x is None else x


def _differentiated(perturbed_sim) -> tuple[bool, ...]:
    """Per entry of `bond_parameters`, whether any Simulation array it comes from is
    differentiated (equinox's perturbed flags)."""

    def any_of(*trees):
        return any(bool(x) for tree in trees for x in jax.tree.leaves(tree))

    model, lattice = perturbed_sim.model, perturbed_sim.lattice
    geometry = any_of(model.influence, lattice.spacing, lattice.horizon)
    return (
        any_of(model.potential),
        any_of(model.degradation),
        geometry,
        geometry,
        any_of(perturbed_sim.dt),
    )


def _backward(
    adjoint, sim, grid, state0, observables, every, n_obs, residuals, cot_out, differentiate
):
    final, U_final, V_final, broke_at, scalars = residuals
    sim = materialized(sim)
    dt, shape = sim.dt, sim.lattice.shape
    U_start, V_start = to_fixed(sim, grid, state0)
    state0 = eqx.tree_at(
        lambda s: (s.u, s.v), state0, (grid.real(U_start), grid.real(V_start) / dt)
    )
    scale = jnp.maximum(_largest(final.u), _largest(state0.u))
    scale = jnp.maximum(scale, jnp.finfo(dt.dtype).tiny)
    params, params_vjp = eqx.filter_vjp(bond_parameters, sim)
    broke_ext = sim.lattice.pad(broke_at)  # 0 (never broke) in the halo
    has_history = final.history is not None

    def observe_at(carry, state, cot_y):
        _, vjp = eqx.filter_vjp(_measure, sim, observables, state)
        c_sim, c_obs, c_state = vjp(cot_y)
        c = dict(carry)
        c["sim"] = _accumulate(c["sim"], c_sim)
        c["obs"] = _accumulate(c["obs"], c_obs)
        for field in ("u", "v", "a"):
            c[field] = c[field] + _or_zeros(getattr(c_state, field), state.u)
        if has_history:
            c["history"] = c["history"] + _or_zeros(c_state.history, state.history)
        for name, field in (
            ("work", "external_work"),
            ("damage", "damage_energy"),
            ("reference", "reference_energy"),
        ):
            c[name] = c[name] + _or_zeros(getattr(c_state, field), state.time)
        return c

    def reverse_step(carry, n):
        (U, W, intact_ext, history), c = carry
        u = grid.real(U)
        t_prev, t_n = (n - 1).astype(dt.dtype) * dt, n.astype(dt.dtype) * dt
        zero = jnp.zeros_like(u)
        # the second half kick's transpose (affine in v_half and the force: any primal)
        _, kick_vjp = jax.vjp(lambda vh, f: kick(sim, u, vh, f, t_prev, t_n), zero, zero)
        c_half, c_force = kick_vjp((c["a"], c["v"]))
        c_released = jnp.broadcast_to(c["damage"], shape) if sim.track_energy else zero[0]
        force, intact_prev_ext, history_prev, c_u, c_history, c_params = reverse_bond_pass(
            sim,
            params,
            u,
            intact_ext,
            history,
            broke_ext == n.astype(broke_ext.dtype),
            c_force,
            c["history"] if has_history else None,
            c_released,
            differentiate,
        )
        a, _ = kick(sim, u, zero, force, t_prev, t_n)
        U_prev, W_prev = fixed_step_back(sim, grid, n, U, W, a, U_start)
        u_prev, w_prev = grid.real(U_prev), grid.real(W_prev) / dt
        _, kick_vjp = eqx.filter_vjp(
            lambda s, uo: kick(s, uo, w_prev, force, t_prev, t_n), sim, u_prev
        )
        c_sim_kick, c_u_old = kick_vjp((c["a"], c["v"]))
        c_du = zero
        c_sim_work = None
        if sim.track_energy:
            pending = zero[0]
            _, work_vjp = eqx.filter_vjp(
                lambda s, du: step_work(s, pending, (zero, zero), (zero, zero), du, t_prev, t_n),
                sim,
                u - u_prev,
            )
            c_sim_work, c_du = work_vjp(jnp.broadcast_to(c["work"], shape))
        _, drift_vjp = eqx.filter_vjp(
            lambda s, u0, v0, a0: drift(s, u0, v0, a0, t_prev), sim, u_prev, zero, zero
        )
        c_sim_drift, c_u_prev, c_v_prev, c_a_prev = drift_vjp((c["u"] + c_u, c_du, c_half))
        c = dict(c)
        c["u"], c["v"], c["a"] = c_u_prev + _or_zeros(c_u_old, u), c_v_prev, c_a_prev
        if has_history:
            c["history"] = c_history
        c["params"] = jax.tree.map(jnp.add, c["params"], c_params)
        for part in (c_sim_kick, c_sim_work, c_sim_drift):
            if part is not None:
                c["sim"] = _accumulate(c["sim"], part)
        return ((U_prev, W_prev, intact_prev_ext, history_prev), c), None

    def observed(U, W, history, n):
        """The cotangents that the observation at step n (a multiple of every) adds."""
        j = n // every
        intact = final.intact | (broke_at > n.astype(broke_at.dtype))  # exact: monotone
        scal = jax.tree.map(lambda x: x[j - 1], scalars)
        state = rebuilt_state(sim, grid, final, n, U, W, intact, history, scal, U_start)
        return observe_at(c0, state, jax.tree.map(lambda x: x[j], cot_out))

    def observe_and_step(carry, n):
        # One loop over the steps, the observations' cotangents from a cond whose operands
        # are small (nested scans, or a cond over the whole carry, copied the carry each
        # step: 3-5 ms a step on the paper grid).
        (U, W, _, history), c = carry
        added = lax.cond(n % every == 0, observed, lambda *_: c0, U, W, history, n)
        c = dict(c)
        for name, value in added.items():
            if name == "params":
                continue
            c[name] = jax.tree.map(jnp.add, c[name], value)
        return reverse_step((carry[0], c), n)

    scalar = jnp.zeros((), dt.dtype)
    c0 = dict(
        u=jnp.zeros_like(final.u),
        v=jnp.zeros_like(final.u),
        a=jnp.zeros_like(final.u),
        history=jnp.zeros_like(final.history) if has_history else None,
        work=scalar,
        damage=scalar,
        reference=scalar,
        params=_zeros(params),
        sim=_zeros(sim),
        obs=_zeros(observables),
    )
    cot_out = jax.tree.map(
        lambda g, y: jnp.zeros_like(y) if g is None else g,
        cot_out,
        _forward_shapes(cot_out, final, sim, observables, n_obs),
        is_leaf=lambda x: x is None,
    )
    W_final = add(V_final, grid.count(final.a * (dt * dt / (2.0 * grid.q))))
    carry = ((U_final, W_final, sim.lattice.pad(final.intact, fill=False), final.history), c0)
    steps = jnp.arange(n_obs * every, 0, -1, dtype=jnp.int32)
    ((U_first, _, _, _), c), _ = lax.scan(observe_and_step, carry, steps)
    drift_seen = _largest(grid.real(subtract(U_first, U_start))) / scale
    c = observe_at(c, state0, jax.tree.map(lambda x: x[0], cot_out))
    c_sim = _accumulate(c["sim"], params_vjp(c["params"])[0])
    c_sim = eqx.tree_at(lambda s: s.dt, c_sim, jnp.zeros_like(dt))  # dt: not differentiated
    c_state = _zeros(state0)
    c_state = eqx.tree_at(
        lambda s: (
            s.u,
            s.v,
            s.a,
            s.external_work,
            s.damage_energy,
            s.reference_energy,
            s.pending_external_work,
            s.pending_damage_energy,
        ),
        c_state,
        (
            c["u"],
            c["v"],
            c["a"],
            c["work"],
            c["damage"],
            c["reference"],
            jnp.broadcast_to(c["work"], shape),
            jnp.broadcast_to(c["damage"], shape),
        ),
    )
    if has_history:
        c_state = eqx.tree_at(lambda s: s.history, c_state, c["history"])
    out = (c_sim, c_state, c["obs"])
    if adjoint.tolerance is not None:
        message = _DRIFT_MESSAGE.format(adjoint.tolerance)
        out = eqx.error_if(out, drift_seen > adjoint.tolerance, message)
    return out


_DRIFT_MESSAGE = (
    "pdfrac_jax: the start state that the reversible adjoint rebuilt backwards differs from "
    "the forward run's by more than tolerance = {:g} (of the largest |u|), and the gradient "
    "would be wrong; use observe's default adjoint (pdfrac_jax.analysis.reversal_error "
    "measures the difference)."
)


def _forward_shapes(cot_out, final, sim, observables, n_obs):
    """Zeros shaped like observe's output (for the outputs nobody differentiated)."""
    one = jax.eval_shape(lambda: _measure(sim, observables, final))
    return jax.tree.map(lambda s: jnp.zeros((n_obs + 1,) + s.shape, s.dtype), one)


def reversible_observe(vjp_arg, adjoint, every, n_obs):
    """observe's run (sim, state, observables) -> {name: [n_obs + 1, ...]} in fixed
    point, whose reverse mode runs the steps backwards."""
    sim, state, observables = vjp_arg
    sim, grid = fixed_point_simulation(sim)
    return _reversible((sim, state, observables), grid, adjoint, every, n_obs)


@eqx.filter_custom_vjp
def _reversible(vjp_arg, grid, adjoint, every, n_obs):
    return _forward(vjp_arg[0], grid, *vjp_arg[1:], every, n_obs)[0]


@_reversible.def_fwd
def _reversible_fwd(perturbed, vjp_arg, grid, adjoint, every, n_obs):
    return _forward(vjp_arg[0], grid, *vjp_arg[1:], every, n_obs)


@_reversible.def_bwd
def _reversible_bwd(residuals, cot_out, perturbed, vjp_arg, grid, adjoint, every, n_obs):
    sim, state, observables = vjp_arg
    differentiate = _differentiated(perturbed[0])
    return _backward(
        adjoint, sim, grid, state, observables, every, n_obs, residuals, cot_out, differentiate
    )
