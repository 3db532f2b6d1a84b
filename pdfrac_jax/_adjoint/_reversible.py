"""Reverse mode by running the steps backwards: no stored states, one bond pass a step.

Velocity Verlet is time-reversible: from the state after step n, u_(n-1) = u_n - dt
v_half with v_half = w_n - dt a_n (w_n: the next step's v_half), and a_n = F(u_n)/rho.
Breaking is monotone, so the step at which each bond broke (recorded by the forward run,
a small integer per bond) restores the mask, and the time-integrated law's history is
its sum less the step's increment (`AbstractDegradation.previous_history`). The backward
pass rebuilds each state in turn and, at u_n, does in one hand-written pass the force
a_n needs and the transpose of the step's bond pass (`_bonds`); the node-level pieces of
the step (`drift`, `kick`, `step_work`) are differentiated by autodiff. Memory: the
first and last states, the break steps and the cotangents, whatever the number of steps.

The rebuilt states are exact in exact arithmetic; in floating point they differ from
the forward ones by rounding that the dynamics amplify (`reversal_error` measures it).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._errors import SceneError
from .._state import State
from .._stepper import Simulation, drift, fold, kick, step, step_work
from ._bonds import bond_parameters, reverse_bond_pass
from ._rebuild import previous_u, rebuilt_state, step_back


class ReversibleAdjoint(eqx.Module):
    """Reverse mode through `observe` by running the steps backwards (see the module).

    About three forward runs of time and a few states of memory whatever the number of
    steps, for the laws whose update can be undone (instant breaking, the time-integrated
    law, no degradation; not the max-strain law). Reverse mode only: `jax.jvp` and
    `jax.jacfwd` need the checkpointed adjoint (observe's default). The time step dt is
    not differentiated. With prescribed motion, the conditions' work is not tracked
    (Energy("external_work"), ("damage") and ("residual") are refused there).

    anchors: states the forward run keeps (at evenly spaced observations) for the
        backward pass to restart from: the rebuilt states' rounding drift, which a
        fracturing float32 run amplifies, then only grows between two anchors (memory:
        two node fields and the history per anchor).
    tolerance: the largest drift allowed, measured where the backward pass meets a
        state it knows (each anchor, and the start state): max |u_rebuilt - u| over the
        largest |u| of the run. Beyond it the gradient raises (it would be wrong): use
        float64, more anchors or the checkpointed adjoint. None: not checked.
    """

    anchors: int = eqx.field(static=True, default=0)
    tolerance: float | None = eqx.field(static=True, default=1e-4)

    def __check_init__(self):
        if isinstance(self.anchors, bool) or not isinstance(self.anchors, int) or self.anchors < 0:
            raise ValueError(f"ReversibleAdjoint(anchors={self.anchors!r}): give an integer >= 0.")
        if self.tolerance is not None and not self.tolerance > 0:
            raise ValueError(
                f"ReversibleAdjoint(tolerance={self.tolerance!r}): give a positive number or None."
            )

    def slots(self, n_obs: int) -> np.ndarray:
        """Per observation 0..n_obs, the anchor slot that keeps its state (-1: none)."""
        table = np.full(n_obs + 1, -1, np.int32)
        chosen = sorted({round(i * n_obs / (self.anchors + 1)) for i in range(1, self.anchors + 1)})
        chosen = [j for j in chosen if 0 < j < n_obs]
        table[chosen] = np.arange(len(chosen), dtype=np.int32)
        return table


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
        sim = eqx.tree_at(lambda s: s.track_energy, sim, False)
    return sim


def _measure(sim, observables, state):
    return {name: o(sim, state) for name, o in observables.items()}


def _scalars(state: State):
    return (state.time, state.step, state.external_work, state.damage_energy, state.nonfinite_step)


def _anchor_fields(sim, s: State):
    """What an anchor keeps of a state: u, the next step's v_half and the history."""
    return (s.u, s.v + 0.5 * sim.dt * s.a) + (() if s.history is None else (s.history,))


def _forward(adjoint, sim, state, observables, every, n_obs):
    """The run as the checkpointed adjoint's forward, with the step each bond broke at
    and the anchors' states."""
    dtype = jnp.int16 if every * n_obs < 2**15 else jnp.int32
    slots = adjoint.slots(n_obs)
    n_anchors = int(slots.max()) + 1

    def one(carry, _):
        s, broke_at = carry
        new = step(sim, s)
        broke_at = jnp.where(s.intact & ~new.intact, new.step.astype(dtype), broke_at)
        return (new, broke_at), None

    def interval(carry, j):
        s, broke_at, kept = carry
        (s, broke_at), _ = lax.scan(one, (s, broke_at), None, length=every)
        s = fold(s)
        slot = jnp.asarray(slots)[j]
        at = jnp.maximum(slot, 0)
        kept = kept and tuple(
            lax.dynamic_update_index_in_dim(
                buffer,
                jnp.where(slot >= 0, field, lax.dynamic_index_in_dim(buffer, at, 0, False)),
                at,
                0,
            )
            for buffer, field in zip(kept, _anchor_fields(sim, s), strict=True)
        )
        return (s, broke_at, kept), (_measure(sim, observables, s), _scalars(s))

    kept = tuple(jnp.zeros((n_anchors,) + f.shape, f.dtype) for f in _anchor_fields(sim, state))
    start = (state, jnp.zeros(state.intact.shape, dtype), kept if n_anchors else ())
    js = jnp.arange(1, n_obs + 1, dtype=jnp.int32)
    (final, broke_at, kept), (ys, scalars) = lax.scan(interval, start, js)
    first = jax.tree.map(lambda x: x[None], _measure(sim, observables, state))
    out = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), first, ys)
    return out, (final, broke_at, scalars, kept)


def _largest(x):
    return jnp.max(jnp.abs(x))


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


def _backward(adjoint, sim, state0, observables, every, n_obs, residuals, cot_out):
    final, broke_at, scalars, kept = residuals
    dt, shape = sim.dt, sim.lattice.shape
    u_start = state0.u
    slots = jnp.asarray(adjoint.slots(n_obs))
    scale = jnp.maximum(_largest(final.u), _largest(state0.u))
    scale = jnp.maximum(scale, jnp.finfo(dt.dtype).tiny)
    if kept:
        scale = jnp.maximum(scale, _largest(kept[0]))
    params, params_vjp = eqx.filter_vjp(bond_parameters, sim)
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
        (u, w, intact, history), c = carry
        t_prev, t_n = (n - 1).astype(dt.dtype) * dt, n.astype(dt.dtype) * dt
        zero = jnp.zeros_like(u)
        # the second half kick's transpose (affine in v_half and the force: any primal)
        _, kick_vjp = jax.vjp(lambda vh, f: kick(sim, u, vh, f, t_prev, t_n), zero, zero)
        c_half, c_force = kick_vjp((c["a"], c["v"]))
        c_released = jnp.broadcast_to(c["damage"], shape) if sim.track_energy else zero[0]
        force, intact_prev, history_prev, c_u, c_history, c_params = reverse_bond_pass(
            sim,
            params,
            u,
            intact,
            history,
            broke_at == n,
            c_force,
            c["history"] if has_history else None,
            c_released,
        )
        a, _ = kick(sim, u, w, force, t_prev, t_n)
        u_prev, w_prev = step_back(sim, n, u, w, a, u_start)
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
        return ((u_prev, w_prev, intact_prev, history_prev), c), None

    def reverse_interval(carry, xs):
        j, cot_y, scal = xs
        (u, w, _, history), c = carry
        n = j * every
        intact = final.intact | (broke_at > n)  # exact: breaking is monotone
        if kept:  # restart from the anchor's state, and measure the drift up to it
            slot = slots[j]
            at = jnp.maximum(slot, 0)
            exact = [lax.dynamic_index_in_dim(b, at, 0, False) for b in kept]
            seen = jnp.where(slot >= 0, _largest(u - exact[0]) / scale, 0.0)
            c = dict(c, drift=jnp.maximum(c["drift"], seen))
            u, w = (jnp.where(slot >= 0, e, x) for e, x in zip(exact[:2], (u, w), strict=True))
            if history is not None:
                history = jnp.where(slot >= 0, exact[2], history)
        u_prev = previous_u(sim, n, u, u, u_start) if sim.motions else u
        state = rebuilt_state(sim, final, n, u, w, intact, history, scal, u_prev)
        c = observe_at(c, state, cot_y)
        steps = n - jnp.arange(every, dtype=n.dtype)
        return lax.scan(reverse_step, ((u, w, intact, history), c), steps)[0], None

    scalar = jnp.zeros((), dt.dtype)
    c0 = dict(
        u=jnp.zeros_like(final.u),
        v=jnp.zeros_like(final.u),
        a=jnp.zeros_like(final.u),
        history=jnp.zeros_like(final.history) if has_history else None,
        work=scalar,
        damage=scalar,
        reference=scalar,
        drift=scalar,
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
    later = jax.tree.map(lambda x: x[1:][::-1], cot_out)
    scal = jax.tree.map(lambda x: x[::-1], scalars)
    js = jnp.arange(n_obs, 0, -1, dtype=jnp.int32)
    w_final = final.v + 0.5 * dt * final.a
    carry = ((final.u, w_final, final.intact, final.history), c0)
    ((u_first, _, _, _), c), _ = lax.scan(reverse_interval, carry, (js, later, scal))
    drift_seen = jnp.maximum(c["drift"], _largest(u_first - state0.u) / scale)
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
    "pdfrac_jax: the states that the reversible adjoint rebuilt backwards drifted from the "
    "forward run's by more than tolerance = {:g} (of the largest |u|): the dynamics amplify "
    "rounding too much for this precision, and the gradient would be wrong. Run in float64, "
    "give ReversibleAdjoint(anchors=...) more anchors, or use observe's default adjoint; "
    "pdfrac_jax.analysis.reversal_error measures the drift."
)


def _forward_shapes(cot_out, final, sim, observables, n_obs):
    """Zeros shaped like observe's output (for the outputs nobody differentiated)."""
    one = jax.eval_shape(lambda: _measure(sim, observables, final))
    return jax.tree.map(lambda s: jnp.zeros((n_obs + 1,) + s.shape, s.dtype), one)


@eqx.filter_custom_vjp
def reversible_observe(vjp_arg, adjoint, every, n_obs):
    """observe's run (sim, state, observables) -> {name: [n_obs + 1, ...]} whose reverse
    mode runs the steps backwards."""
    return _forward(adjoint, *vjp_arg, every, n_obs)[0]


@reversible_observe.def_fwd
def _reversible_fwd(perturbed, vjp_arg, adjoint, every, n_obs):
    return _forward(adjoint, *vjp_arg, every, n_obs)


@reversible_observe.def_bwd
def _reversible_bwd(residuals, cot_out, perturbed, vjp_arg, adjoint, every, n_obs):
    return _backward(adjoint, *vjp_arg, every, n_obs, residuals, cot_out)
