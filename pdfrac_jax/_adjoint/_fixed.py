"""Velocity Verlet in fixed point: the reversible adjoint's forward run, undone bit for bit.

u = U q and v = V q / dt with 64-bit integers U and V (q = 2^-50 of the largest power of
two <= h, so U holds displacements up to 2^11 of them; float32 runs too, 64-bit JAX or
not: the integers are made and summed under `jax.enable_x64`). A step adds to each
integer a rounded function of the other variable only (Levesque & Verlet 1993):
  V_half = V + R(a dt^2 / 2q),  U' = U + V_half,  V' = V_half + R(a' dt^2 / 2q),
with a = (f(u) + b) / rho from the float force at u = U q; the backward pass subtracts the
same integers, so it meets every forward state exactly. The time-integrated law keeps
its history on a grid as well (`quantized`). Held dofs take their conditions' values
rounded to the grid. The forward values differ from a float run by the rounding of the
kicks to q (1.1e-19 m on the paper grid: below float32's and float64's rounding of u).
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp

from .._conditions._box import window
from .._conditions._motion import _hold_each
from .._state import State
from .._stepper import bond_update, finish_step, kick

# u's grid: q = 2^-50 of the largest power of two <= h; U holds 2^61 q (2^11 spacings).
_FRACTION_BITS = 50
_RANGE_BITS = 61
_HISTORY_BITS = {jnp.dtype(jnp.float32): 21, jnp.dtype(jnp.float64): 50}


def _wide():
    """The context in which the grid's int64 words are made and combined: without 64-bit
    JAX, int64 exists only inside it. (Pairs of int32 cost more: XLA recomputed each
    pair's carry chain in every consumer, and the fixed-point forward run of the small
    plate took 1.40-1.62x the float run's time against 1.18-1.27x with one word.)"""
    return jax.enable_x64(True)


class Grid(eqx.Module):
    """The fixed-point grid of a run, q (m): a fixed-point number is an int64 array X,
    value X q. Sums are exact."""

    q: jnp.ndarray

    def count(self, x):
        """x (in units of q already) rounded to a fixed-point number."""
        with _wide():
            return jnp.round(x).astype(jnp.int64)

    def fixed(self, x):
        return self.count(x / self.q)

    def real(self, X):
        with _wide():
            return X.astype(self.q.dtype) * self.q

    def out_of_range(self, extent):
        """Whether the largest |X| of a run (`largest`, per observation) reached 2^61,
        beyond which a step may overflow."""
        with _wide():
            return jnp.max(extent) >= 2**_RANGE_BITS


def add(X, Y):
    with _wide():
        return X + Y


def subtract(X, Y):
    with _wide():
        return X - Y


def select(mask, X, Y):
    with _wide():
        return jnp.where(mask, X, Y)


def largest(X):
    """max |X| of a fixed-point number, less one on the negative side (an int64 scalar):
    a count that saturated at -2^63 (-inf, or below the range) has an |X| that overflows,
    and reads as out of range this way."""
    with _wide():
        return jnp.maximum(jnp.max(X), -(jnp.min(X) + 1))


def _hold_fixed(motions, X, t, target):
    """`_hold_each` on a fixed-point field (target: a fixed-point number on the box)."""
    with _wide():
        return _hold_each(motions, X, t, target)


def _box(X, c, m):
    return X[c][window(m.box)]


def _power_of_two_below(x, bits):
    return 2.0 ** (jnp.floor(jnp.log2(x)) - bits)


def fixed_point_simulation(sim):
    """(the Simulation with its law's history on a grid and its force's magnitudes made
    once per bond, the displacement grid). Fused into the force's gathers (the float
    step's form up to 12 half offsets), each bond's magnitude is made at four reads; the
    backward pass makes the force too, so both passes make them once."""
    dtype = sim.lattice.spacing.dtype
    law = sim.model.degradation
    if getattr(law, "failure_integral", None) is not None:
        law = law.quantized(_power_of_two_below(law.failure_integral, _HISTORY_BITS[dtype]))
    sim = eqx.tree_at(lambda s: s.model.degradation, sim, law)
    sim = dataclasses.replace(sim, lattice=dataclasses.replace(sim.lattice, magnitudes_once=True))
    q = _power_of_two_below(sim.lattice.spacing, _FRACTION_BITS)
    return sim, Grid(q.astype(dtype))


def to_fixed(sim, grid: Grid, state: State):
    """(U, V) of a state: its u and v rounded to the grid."""
    return grid.fixed(state.u), grid.fixed(state.v * sim.dt)


def _kick_size(sim, grid):
    return sim.dt * sim.dt / (2.0 * grid.q)


def _not_finite(x):
    """0 where x is finite, NaN where not. A NaN kick counts as 0 (XLA's conversion
    saturates: NaN to 0, +-inf to the ends of int64): the float state carries it instead,
    as a float run's would (its u and v stay NaN, and the observables read them)."""
    return x - x


def fixed_step(sim, grid: Grid, state: State, U, V):
    """One velocity-Verlet step in fixed point: (state, U, V) after it (the state's u
    and v are U q and V q / dt; everything else as `step` computes it)."""
    dt, t = sim.dt, state.time
    half = _kick_size(sim, grid)
    V_half = add(V, grid.count(state.a * half))
    U_new = add(U, V_half)
    if sim.motions:

        def position(m, row, c):
            if m.kind == "velocity":
                return add(_box(U, c, m), grid.fixed(m.value(row, t + 0.5 * dt) * dt))
            return grid.fixed(m.value(row, t + dt))

        U_new = _hold_fixed(sim.motions, U_new, t, position)
    u = grid.real(U_new) + _not_finite(state.u) + _not_finite(state.v)
    du = u - state.u
    intact, history, force, released = bond_update(sim, u, state.intact, state.history)
    t_new = (state.step + 1).astype(dt.dtype) * dt
    a, _ = kick(sim, state.u, state.v, force, t, t_new)
    V_new = add(V_half, grid.count(a * half))
    if sim.motions:

        def velocity(m, row, c):
            if m.kind == "velocity":
                return grid.fixed(m.value(row, t + dt) * dt)
            return subtract(_box(U_new, c, m), _box(U, c, m))

        V_new = _hold_fixed(sim.motions, V_new, t, velocity)
    v = grid.real(V_new) / dt + _not_finite(a) + _not_finite(u)
    new = finish_step(sim, state, (u, v, a), du, (intact, history), released, t_new)
    return new, U_new, V_new


def fixed_step_back(sim, grid: Grid, n, U, W, a, U_start):
    """(U, W) before step n, exactly: W is the next step's V_half (V + R(a dt^2/2q) at
    step n) and a the acceleration at step n; U_start the first state's U."""
    dt = sim.dt
    t = (n - 1).astype(dt.dtype) * dt
    kick_count = grid.count(a * _kick_size(sim, grid))
    V_half = subtract(W, add(kick_count, kick_count))
    U_prev = subtract(U, V_half)
    if sim.motions:

        def position(m, row, c):
            if m.kind == "velocity":
                return subtract(_box(U, c, m), grid.fixed(m.value(row, t + 0.5 * dt) * dt))
            return select(n > 1, grid.fixed(m.value(row, t)), _box(U_start, c, m))

        U_prev = _hold_fixed(sim.motions, U_prev, t, position)
    return U_prev, V_half


def velocity_at(sim, grid: Grid, W, a):
    """v at a step from the next step's V_half W and its acceleration a (free dofs)."""
    return grid.real(subtract(W, grid.count(a * _kick_size(sim, grid)))) / sim.dt
