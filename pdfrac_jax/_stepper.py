"""Velocity-Verlet time stepping of the bond-pair state, advanced by `lax.scan` under `jit`."""

import equinox as eqx
import jax.numpy as jnp
from jax import lax
from jaxtyping import Array, Float, Int

from ._bond_groups import grouped_bond_update, uses_groups
from ._bond_rows import step_bond_pass
from ._conditions import (
    NoFailRegion,
    PrescribedMotion,
    add_reaction_work,
    hold_bonds_on_box,
    hold_positions,
    hold_velocities,
)
from ._contact import RigidDisc, finish_strike, strike
from ._errors import SceneError
from ._jit import dispatch_jit
from ._lattice import Lattice
from ._loads import BodyForce, body_force
from ._model import Model, bond_r, force_density, pair_energy_weight
from ._rows import step_on_rows
from ._state import State


class Simulation(eqx.Module):
    """A model on a lattice with loads and a time step dt (s): everything `step` needs.

    Parameters are arrays inside the pytree, so a Simulation can be vmapped over
    (say) C, beta, density or load amplitudes. `track_energy` (static) adds the
    damage-energy and external-work sums to each step; without them the energy
    residual is meaningless and `solve` skips its energy check.

    frame_velocity (m/s, [d], or None): the State's u and v are then relative to a frame
    translating at this uniform velocity (u = u_state + V t, v = v_state + V). Forces
    depend on differences of u only, so the relative state evolves exactly as the
    absolute one, but keeps the digits of the strains when the body travels far (a
    float32 u of 1 m resolves 6e-8 m). Energies, external work and the saved u and v
    are the absolute ones.

    motions: prescribed displacements and velocities of regions (`PrescribedMotion`;
    where they enter the step: `pdfrac_jax._conditions._motion`), their work part of
    the external work; no_fail: the nodes whose bonds never degrade (`NoFailRegion`), or
    None; impactors: rigid discs in contact with the body (`RigidDisc`, their state in
    the State's impactor fields). A scene without them compiles the step it always had.
    """

    model: Model
    lattice: Lattice
    loads: tuple[BodyForce, ...]
    dt: Float[Array, ""]
    track_energy: bool = eqx.field(static=True, default=True, kw_only=True)
    frame_velocity: Float[Array, " dim"] | None = eqx.field(default=None, kw_only=True)
    motions: tuple[PrescribedMotion, ...] = eqx.field(default=(), kw_only=True)
    no_fail: NoFailRegion | None = eqx.field(default=None, kw_only=True)
    impactors: tuple[RigidDisc, ...] = eqx.field(default=(), kw_only=True)

    def __check_init__(self):
        if (self.motions or self.impactors) and self.frame_velocity is not None:
            what = "prescribed motion" if self.motions else "an impactor"
            raise SceneError(
                "initial.velocity (a uniform velocity: the frame the state moves in) cannot "
                f"be combined with {what}; give the moving part its velocity with "
                "[[initial.parts]] or a velocity condition instead."
            )

    def absolute(self, field: Float[Array, "dim *grid"], time, *, velocity: bool = False):
        """u (or v, velocity=True) in the lab frame from the State's relative field: the
        frame's shift added on the material (zero elsewhere, as in the State)."""
        V = self.frame_velocity
        if V is None:
            return field
        shift = V if velocity else V * time
        lab = field + shift.reshape((-1,) + (1,) * (field.ndim - 1)).astype(field.dtype)
        return jnp.where(self.lattice.material, lab, 0.0)


def step(sim: Simulation, state: State) -> State:
    """One velocity-Verlet step with irreversible bond degradation.

    v_half = v + dt/2 a;  u' = u + dt v_half;  history and gamma from r(u');
    a' = (f(u', gamma') + b(t + dt)) / rho;  v' = v_half + dt/2 a'.
    Energy removed by degradation in the step: sum 2 rho_eps V^2 (gamma - gamma') g(r(u')).
    External work: V sum (b(t) + b(t + dt))/2 . (u' - u), exact for piecewise-constant b.
    Both are added per node into the state's pending arrays (`advance` folds them into the
    totals); the step itself reduces nothing and does not check finiteness (`fold` does).
    Prescribed motion sets u' and v' on its dofs as its held v_half and v' give them,
    and adds its work to the external work (the order and the work:
    `_conditions._motion`); bonds of a no-fail region keep their state through the
    law's update.
    """
    dt = sim.dt
    u, du, v_half = drift(sim, state.u, state.v, state.a, state.time)
    intact, history, force, released = bond_update(sim, u, state.intact, state.history)
    # time = step x dt, not a running sum: float32 sums drift (99.99984 us after 210 steps
    # of a 100 us run), a product is off by one rounding.
    t_new = (state.step + 1).astype(dt.dtype) * dt
    if sim.impactors:  # the discs drift with the body, their contact joins the force
        moved, half, density, forces = strike(sim, state, u)
        force = force + density
    a, v = kick(sim, state.u, v_half, force, state.time, t_new)
    new = finish_step(sim, state, (u, v, a), du, (intact, history), released, t_new)
    return finish_strike(sim, state, new, moved, half, forces) if sim.impactors else new


def finish_step(sim: Simulation, state: State, fields, du, bonds, released, t_new) -> State:
    """The state after a step from its new (u, v, a) and (intact, history): the step's
    external work and released energy added to the pending arrays, time and step on."""
    u, v, a = fields
    intact, history = bonds
    pending_work = state.pending_external_work
    pending_damage = state.pending_damage_energy
    if sim.track_energy:
        pending_work = step_work(
            sim, pending_work, (state.v, state.a), (v, a), du, state.time, t_new
        )
        pending_damage = pending_damage + released
    return eqx.tree_at(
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


# The step's pieces, each also differentiated by the reversible adjoint
# (`pdfrac_jax._adjoint`): the node-level ones by autodiff, the bond pass by hand.
def drift(sim: Simulation, u, v, a, time):
    """The first half kick and the drift: (u', du = u' - u, the free v_half); held dofs
    move as their conditions say."""
    dt = sim.dt
    v_half = v + 0.5 * dt * a
    du = dt * v_half
    u_new = u + du
    if sim.motions:  # the held dofs' u', and their displacement in the step
        u_new = hold_positions(sim.motions, u, u_new, time, dt)
        du = u_new - u
    return u_new, du, v_half


def bond_update(sim: Simulation, u, intact, history):
    """The bond pass at u': the law's update of (intact, history) from r(u'), the internal
    force density at u' with the new gamma, and the energy the degradation released per
    node (None without energy tracking)."""
    model, lattice, dt = sim.model, sim.lattice, sim.dt
    law = model.degradation
    if step_on_rows(lattice):  # a large stencil: the scan over rows (`_rows`)
        return step_bond_pass(sim, u, intact, history)
    if uses_groups(lattice):  # above the seed's stencils: on stacks of offsets
        return grouped_bond_update(sim, u, intact, history)
    r_c = model.potential.critical_r
    # Bonds on the extended domain (grid + halo, no bonds in the halo): the force then
    # reads reverse bonds by slicing instead of padding each bond array (-23% per step).
    r = bond_r(lattice, u, extended=True)
    intact_ext = lattice.pad(intact, fill=False)
    history_ext = None if history is None else lattice.pad(history)
    protected = None if sim.no_fail is None else sim.no_fail.protected_on_box(lattice)
    intact_k, history_k, gamma_new, slopes = [], [], [], []
    # Energy released by degradation, per node (each half bond at its first node): the
    # step reduces nothing; `advance` sums the pending arrays once per call (a reduction
    # per step cost ~1.5 ms of a 4.3 ms float32 step on the paper grid).
    released = jnp.zeros(lattice.shape, u.dtype) if sim.track_energy else None
    w = pair_energy_weight(model, lattice)
    for k in range(len(lattice.offsets)):
        hist_old = None if history_ext is None else history_ext[k]
        ok, hist = law.update(intact_ext[k], hist_old, r[k], r_c, dt)
        if protected is not None:
            ok, hist = hold_bonds_on_box(
                sim.no_fail, lattice, protected[k], intact_ext[k], hist_old, ok, hist
            )
        gam = law.gamma(ok, hist, r_c).astype(u.dtype)
        if sim.track_energy:
            energy, slope = model.potential.g_and_dg(r[k])
            gam_old = law.gamma(intact_ext[k], hist_old, r_c).astype(u.dtype)
            released = released + lattice.interior(w[k] * (gam_old - gam) * energy)
        else:
            slope = model.potential.dg(r[k])
        slopes.append(slope)
        intact_k.append(lattice.interior(ok))
        history_k.append(None if hist is None else lattice.interior(hist))
        gamma_new.append(gam)
    force = force_density(model, lattice, r, gamma_new, slopes)
    new_history = None if history is None else jnp.stack(history_k)
    return jnp.stack(intact_k), new_history, force, released


def kick(sim: Simulation, u_old, v_half, force, time, t_new):
    """The second half kick: (a', v') from the force density at u' and b(t + dt); held
    dofs get their conditions' velocities (u_old: the step's start, which a
    displacement condition's v_half needs)."""
    b_new = body_force(sim.loads, t_new, u_old)
    a = (force + b_new) * (1.0 / sim.model.density)
    a = jnp.where(sim.lattice.material, a, 0.0)
    v = v_half + 0.5 * sim.dt * a
    if sim.motions:
        v = hold_velocities(sim.motions, u_old, v, time, sim.dt)
    return a, v


def step_work(sim: Simulation, pending, old, new, du, time, t_new):
    """`pending` (per node) plus the step's external work: the body force's trapezoid
    V (b + b')/2 . du in the lab frame, and the work of the held dofs' conditions; old
    and new: (v, a) at the step's start and end."""
    lattice = sim.lattice
    b_old = body_force(sim.loads, time, du)
    b_new = body_force(sim.loads, t_new, du)
    # The lab-frame displacement increment (the frame's share adds V dt).
    du_lab = sim.absolute(du, sim.dt)
    power = 0.5 * (b_old + b_new) * du_lab
    # Components added one by one: jnp.sum(axis=0) becomes a YNNPACK reduction on
    # CPU that took 1.8 ms/step on the paper grid; this stays in a loop fusion.
    pending = pending + lattice.node_volume() * sum(power[c] for c in range(lattice.dim))
    if sim.motions:
        (v_old, a_old), (v_new, a_new) = old, new
        volume = lattice.node_volume()
        pending = add_reaction_work(
            sim.motions, sim.model.density, volume, v_old, v_new, a_old, a_new, du, time, pending
        )
    return pending


def _is_finite(state: State):
    # One reduction per field: a NaN or inf anywhere makes the sum non-finite.
    return jnp.isfinite(jnp.sum(state.u)) & jnp.isfinite(jnp.sum(state.v))


def fold(state: State) -> State:
    """Sum the pending per-node energy contributions into the totals and check finiteness.

    One reduction per field per call instead of per step. A NaN or inf in u or v makes its
    sum non-finite (and stays: u' = u + dt v_half); nonfinite_step records the step.
    """
    nonfinite_step = jnp.where(
        (state.nonfinite_step < 0) & ~_is_finite(state), state.step, state.nonfinite_step
    )
    return eqx.tree_at(
        lambda s: (
            s.external_work,
            s.damage_energy,
            s.pending_external_work,
            s.pending_damage_energy,
            s.nonfinite_step,
        ),
        state,
        (
            state.external_work + jnp.sum(state.pending_external_work),
            state.damage_energy + jnp.sum(state.pending_damage_energy),
            jnp.zeros_like(state.pending_external_work),
            jnp.zeros_like(state.pending_damage_energy),
            nonfinite_step.astype(state.nonfinite_step.dtype),
        ),
    )


def _scan_steps(sim: Simulation, state: State, n_steps: int) -> State:
    """`n_steps` velocity-Verlet steps by `lax.scan`, jit-compiled, then `fold`.

    Arguments:
        sim: the Simulation.
        state: the State to start from (left intact).
        n_steps: number of steps (static: each new value compiles once).

    Returns:
        The State after n_steps, as soon as the work is queued (JAX's asynchronous
        dispatch); reading a value of it, or `jax.block_until_ready`, waits for it. A
        non-finite state is recorded in `nonfinite_step`, not raised (see `solve`).
    """

    def body(s, _):
        return step(sim, s), None

    out, _ = lax.scan(body, state, None, length=n_steps)
    return fold(out)


# The same with the old state's buffers given to the new one (no copy per call).
advance_donated = eqx.filter_jit(_scan_steps, donate="all-except-first")


advance = dispatch_jit(_scan_steps)


@dispatch_jit(light=True)
def first_nonfinite_step(sim: Simulation, state: State, n_steps: int) -> Int[Array, ""]:
    """Re-run n_steps from `state`, checking every step: the first step (as state.step
    counts) whose u or v is not finite, or -1. `solve` calls it only after `advance`
    found a non-finite state, to name the step exactly."""

    def body(carry, _):
        s, first = carry
        s = step(sim, s)
        first = jnp.where((first < 0) & ~_is_finite(s), s.step, first)
        return (s, first), None

    (_, first), _ = lax.scan(body, (state, jnp.asarray(-1, jnp.int32)), None, length=n_steps)
    return first


def check_finite(state: State) -> State:
    """Inside jit: raise (via `eqx.error_if`) if the state has become non-finite.

    It reads `nonfinite_step`, which `advance` sets at the end of each call (`fold`).
    """
    return eqx.error_if(
        state,
        state.nonfinite_step >= 0,
        "pdfrac_jax: the state became non-finite (NaN/inf); the time step is probably above "
        "the stability limit (see stable_time_step) or the load is far too large.",
    )
