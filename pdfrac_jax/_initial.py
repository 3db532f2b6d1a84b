"""The state at t = 0: pre-crack bonds removed, held dofs on their conditions, the
acceleration from the forces, the reference energy."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._bond_rows import initial_bonds
from ._conditions import hold_bonds, hold_start, protected_bonds
from ._contact import impactor_start
from ._energies import energies
from ._jit import dispatch_jit
from ._loads import body_force
from ._model import bond_gamma, bond_r, force_density, internal_force
from ._rows import uses_rows
from ._state import State
from ._stepper import Simulation


def _initial_field(x, shape, dtype):
    # Host input stays on the host (NumPy converts it): an eager jnp op would compile a
    # program of its own. JAX arrays and tracers (initial_state under vmap) stay in JAX.
    if x is None:
        return np.zeros(shape, dtype)
    if isinstance(x, jax.Array):
        return jnp.asarray(x, dtype)
    return np.asarray(x, dtype)


def initial_state(
    sim: Simulation,
    displacement: Float[Array, "dim *grid"] | None = None,
    velocity: Float[Array, "dim *grid"] | None = None,
) -> State:
    """The state at t = 0: pre-crack bonds removed, the acceleration from the forces.

    Arguments:
        sim: the Simulation.
        displacement: u0 (m), [d, *grid] (default zero).
        velocity: v0 (m/s), [d, *grid] (default zero).

    Returns:
        The State. Bonds already past the degradation threshold at t = 0 are failed by
        the law's first update (except those of a no-fail region), and their energy is
        excluded from the reference energy (they never held it). Dofs held by a
        prescribed motion start on it: u = U(0) or v = V(0).

    Raises:
        ValueError: u0 or v0 of the wrong shape.
    """
    lattice = sim.lattice
    dtype = lattice.spacing.dtype
    shape = (lattice.dim,) + lattice.shape
    u, v = (_initial_field(x, shape, dtype) for x in (displacement, velocity))
    if u.shape != shape or v.shape != shape:
        raise ValueError(
            f"initial displacement/velocity must have shape {shape} (components first), "
            f"got {u.shape} and {v.shape}."
        )
    return _initial_state(sim, u, v)


def _initial_bonds_unrolled(sim: Simulation, u):
    """(intact, history, force) at t = 0, offset by offset."""
    lattice, model = sim.lattice, sim.model
    r = bond_r(lattice, u)
    law = model.degradation
    r_c = model.potential.critical_r
    history0 = law.init_history(jnp.stack(r))
    intact, history = [], []
    protected = None if sim.no_fail is None else protected_bonds(lattice, sim.no_fail)
    for k in range(len(r)):
        hist_old = None if history0 is None else history0[k]
        ok, hist = law.update(lattice.intact0[k], hist_old, r[k], r_c, sim.dt)
        if protected is not None:
            ok, hist = hold_bonds(protected[k], lattice.intact0[k], hist_old, ok, hist)
        intact.append(ok)
        history.append(hist)
    intact = jnp.stack(intact)
    history = None if history0 is None else jnp.stack(history)
    gamma = bond_gamma(model, lattice, intact, history)
    force = force_density(model, lattice, r, gamma)
    return intact, history, force


@dispatch_jit(light=True)
def _initial_state(sim: Simulation, u, v) -> State:
    lattice, model = sim.lattice, sim.model
    dtype = lattice.spacing.dtype
    mask = lattice.material
    u = jnp.where(mask, u, 0.0)
    v = jnp.where(mask, v, 0.0)
    if sim.motions:  # held dofs start on their condition's value at t = 0
        u, v = hold_start(sim.motions, u, v)
    b0 = body_force(sim.loads, jnp.zeros((), dtype), u)
    if uses_rows(lattice):  # a large stencil: the passes over rows (`_rows`)
        intact, history = initial_bonds(sim, u)
        force = internal_force(model, lattice, u, intact, history)
    else:
        intact, history, force = _initial_bonds_unrolled(sim, u)
    discs = (None,) * 3
    if sim.impactors:
        discs, density = impactor_start(sim, u)
        force = force + density
    a = jnp.where(mask, (force + b0) / model.density, 0.0)
    state = State(
        u=u,
        v=v,
        a=a,
        intact=intact,
        history=history,
        time=jnp.zeros((), dtype),
        step=jnp.zeros((), jnp.int32),
        external_work=jnp.zeros((), dtype),
        damage_energy=jnp.zeros((), dtype),
        pending_external_work=jnp.zeros(lattice.shape, dtype),
        pending_damage_energy=jnp.zeros(lattice.shape, dtype),
        reference_energy=jnp.zeros((), dtype),
        nonfinite_step=jnp.asarray(-1, jnp.int32),
        impactor_displacement=discs[0],
        impactor_velocity=discs[1],
        impactor_force=discs[2],
    )
    e = energies(sim, state)
    return eqx.tree_at(lambda s: s.reference_energy, state, e["kinetic"] + e["elastic"])
