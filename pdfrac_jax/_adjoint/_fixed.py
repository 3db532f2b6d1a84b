"""Velocity Verlet in fixed point: the reversible adjoint's forward run, undone bit for bit.

u = U q and v = V q / dt with integer U and V (int32 in a float32 run, int64 in float64;
q a power of two, 2^-23 resp. 2^-52 of the largest power of two <= h, so U holds
displacements up to 2^8 resp. 2^11 of them). A step adds to each integer a rounded
function of the other variable only (Levesque & Verlet 1993):
  V_half = V + R(a dt^2 / 2q),  U' = U + V_half,  V' = V_half + R(a' dt^2 / 2q),
with a = (f(u) + b) / rho from the float force at u = U q; the backward pass subtracts the
same integers, so it meets every forward state exactly. The time-integrated law keeps
its history on a grid as well (`quantized`). Held dofs take their conditions' values
rounded to the grid. The forward values differ from a float run by the rounding to q
(1.5e-11 m on the paper grid in float32, against float32's 7e-12 m at u = 1e-4 m).
"""

import equinox as eqx
import jax.numpy as jnp

from .._conditions._box import window
from .._conditions._motion import _hold_each
from .._state import State
from .._stepper import bond_update, kick, step_work

_FRACTION_BITS = {jnp.dtype(jnp.float32): 23, jnp.dtype(jnp.float64): 52}
_HISTORY_BITS = {jnp.dtype(jnp.float32): 21, jnp.dtype(jnp.float64): 50}


class Grid(eqx.Module):
    """The fixed-point grid of a run: q (m) and the integer dtype of U and V."""

    q: jnp.ndarray
    dtype: object = eqx.field(static=True)

    def count(self, x):
        """x (in units of q already) rounded to an integer."""
        return jnp.round(x).astype(self.dtype)

    def fixed(self, x):
        return self.count(x / self.q)

    def real(self, X):
        return X.astype(self.q.dtype) * self.q

    def limit(self) -> int:
        """|U| beyond which a step may overflow (a quarter of the integer range)."""
        return 2 ** (jnp.iinfo(self.dtype).bits - 3)


def _power_of_two_below(x, bits):
    return 2.0 ** (jnp.floor(jnp.log2(x)) - bits)


def fixed_point_simulation(sim):
    """(the Simulation with its law's history on a grid, the displacement grid)."""
    dtype = sim.lattice.spacing.dtype
    law = sim.model.degradation
    if getattr(law, "failure_integral", None) is not None:
        law = law.quantized(_power_of_two_below(law.failure_integral, _HISTORY_BITS[dtype]))
    sim = eqx.tree_at(lambda s: s.model.degradation, sim, law)
    int_dtype = jnp.int32 if dtype == jnp.float32 else jnp.int64
    q = _power_of_two_below(sim.lattice.spacing, _FRACTION_BITS[dtype])
    return sim, Grid(q.astype(dtype), int_dtype)


def to_fixed(sim, grid: Grid, state: State):
    """(U, V) of a state: its u and v rounded to the grid."""
    return grid.fixed(state.u), grid.fixed(state.v * sim.dt)


def _kick_size(sim, grid):
    return sim.dt * sim.dt / (2.0 * grid.q)


def fixed_step(sim, grid: Grid, state: State, U, V):
    """One velocity-Verlet step in fixed point: (state, U, V) after it (the state's u
    and v are U q and V q / dt; everything else as `step` computes it)."""
    dt, t = sim.dt, state.time
    half = _kick_size(sim, grid)
    V_half = V + grid.count(state.a * half)
    U_new = U + V_half
    if sim.motions:

        def position(m, row, c):
            if m.kind == "velocity":
                return U[c][window(m.box)] + grid.fixed(m.value(row, t + 0.5 * dt) * dt)
            return grid.fixed(m.value(row, t + dt))

        U_new = _hold_each(sim.motions, U_new, t, position)
    u = grid.real(U_new)
    du = u - state.u
    intact, history, force, released = bond_update(sim, u, state.intact, state.history)
    t_new = (state.step + 1).astype(dt.dtype) * dt
    a, _ = kick(sim, state.u, state.v, force, t, t_new)
    V_new = V_half + grid.count(a * half)
    if sim.motions:

        def velocity(m, row, c):
            if m.kind == "velocity":
                return grid.fixed(m.value(row, t + dt) * dt)
            return U_new[c][window(m.box)] - U[c][window(m.box)]

        V_new = _hold_each(sim.motions, V_new, t, velocity)
    v = grid.real(V_new) / dt
    pending_work = state.pending_external_work
    pending_damage = state.pending_damage_energy
    if sim.track_energy:
        pending_work = step_work(sim, pending_work, (state.v, state.a), (v, a), du, t, t_new)
        pending_damage = pending_damage + released
    new = eqx.tree_at(
        lambda s: (
            s.u,
            s.v,
            s.a,
            s.intact,
            s.history,
            s.time,
            s.step,
            s.pending_external_work,
            s.pending_damage_energy,
        ),
        state,
        (u, v, a, intact, history, t_new, state.step + 1, pending_work, pending_damage),
        is_leaf=lambda x: x is None,
    )
    return new, U_new, V_new


def fixed_step_back(sim, grid: Grid, n, U, W, a, U_start):
    """(U, W) before step n, exactly: W is the next step's V_half (V + R(a dt^2/2q) at
    step n) and a the acceleration at step n; U_start the first state's U."""
    dt = sim.dt
    t = (n - 1).astype(dt.dtype) * dt
    V_half = W - 2 * grid.count(a * _kick_size(sim, grid))
    U_prev = U - V_half
    if sim.motions:

        def position(m, row, c):
            if m.kind == "velocity":
                return U[c][window(m.box)] - grid.fixed(m.value(row, t + 0.5 * dt) * dt)
            return jnp.where(n > 1, grid.fixed(m.value(row, t)), U_start[c][window(m.box)])

        U_prev = _hold_each(sim.motions, U_prev, t, position)
    return U_prev, V_half


def velocity_at(sim, grid: Grid, W, a):
    """v at a step from the next step's V_half W and its acceleration a (free dofs)."""
    return grid.real(W - grid.count(a * _kick_size(sim, grid))) / sim.dt
