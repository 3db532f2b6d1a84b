"""The energies of a state: kinetic, elastic, released by degradation, the external work
and the balance's residual (J/m in 2D, J in 3D)."""

import equinox as eqx
import jax.numpy as jnp
from jax import lax
from jaxtyping import Array, Float

from ._bond_groups import energy_on_stacks, grouped_elastic_energy, grouped_force
from ._contact import impactor_energies
from ._model import elastic_energy, internal_force
from ._rows import uses_rows
from ._state import State
from ._stepper import Simulation

#: The energies of a state, as `energies` names them.
ENERGY_NAMES = ("kinetic", "elastic", "damage", "external_work", "residual")


def kinetic_energy(sim: Simulation, state: State) -> Float[Array, ""]:
    """K = sum_x rho |v|^2 / 2 V (v in the lab frame)."""
    v = sim.absolute(state.v, state.time, velocity=True)
    return 0.5 * sim.model.density * sim.lattice.node_volume() * jnp.sum(v**2)


def energies(sim: Simulation, state: State, *, names=ENERGY_NAMES) -> dict[str, Float[Array, ""]]:
    """The energies of a state (J/m in 2D, J in 3D).

    Returns:
        {kinetic, elastic, damage (removed by degradation), external_work, residual}, with
        residual = K + E + D - W_ext - (K + E + D)(t = 0): zero for exact dynamics.
        names: only these (computing what they need), so that an observable of the kinetic
        energy traces no bond pass (at 3D m = 4 the elastic energy's took about 1 s to
        trace, once per observation and again in each of its VJPs).

    From 25 half offsets on (3D, 2D m >= 5) the elastic energy's gradient in u is minus
    the force, and in 3D, where the step runs on stacks of offsets, the energy runs on
    them too (`_elastic_energy`; `physics.elastic_energy`, autodiff throughout, agrees
    to rounding).
    """
    names = (names,) if isinstance(names, str) else tuple(names)
    for name in names:
        if name not in ENERGY_NAMES:
            raise ValueError(f"energies(names=...): {name!r}; choose from {ENERGY_NAMES}.")
    wanted = set(ENERGY_NAMES) if "residual" in names else set(names)
    K = kinetic_energy(sim, state) if "kinetic" in wanted else None
    E = None
    if "elastic" in wanted:
        E = _elastic_energy(sim.model, sim.lattice, state.u, state.intact, state.history)
    if sim.impactors and (K is not None or E is not None):  # the discs' and their contact's
        disc_K, disc_E = impactor_energies(sim, state)
        K = None if K is None else K + disc_K
        E = None if E is None else E + disc_E
    D = state.damage_energy + jnp.sum(state.pending_damage_energy)
    W = state.external_work + jnp.sum(state.pending_external_work)
    out = dict(kinetic=K, elastic=E, damage=D, external_work=W)
    if "residual" in wanted:
        out["residual"] = K + E + D - W - state.reference_energy
    return {name: out[name] for name in ENERGY_NAMES if name in names}


def _elastic_energy(model, lattice, u, intact, history):
    """E for `energies`. Where a bond pass would be the rows' scan, u is held out of its
    autodiff and its gradient in u is -V times the force, a forward pass (on the step's
    stacks where the 3D step runs on them, else on rows); the potential, the bond state
    and the geometry are still differentiated by autodiff. Reverse mode through the
    rows' scan compiled 1.3-1.8x as long at 3D m = 3-4, and autodiff through the stacks'
    slices of u longer still (docs: Performance)."""
    if not uses_rows(lattice):
        return elastic_energy(model, lattice, u, intact, history)
    value = grouped_elastic_energy if energy_on_stacks(lattice) else elastic_energy
    E = value(model, lattice, lax.stop_gradient(u), intact, history)
    return E + _zero_with_force_gradient(u, model, lattice, intact, history)


@eqx.filter_custom_jvp
def _zero_with_force_gradient(u, model, lattice, intact, history):
    """0, with the tangent -V sum f(u) . du: the elastic energy's part in u."""
    return jnp.zeros((), u.dtype)


@_zero_with_force_gradient.def_jvp
def _force_tangent(primals, tangents):
    u, model, lattice, intact, history = primals
    zero = jnp.zeros((), u.dtype)
    if tangents[0] is None:
        return zero, zero
    force = grouped_force if energy_on_stacks(lattice) else internal_force
    f = force(model, lattice, u, intact, history)
    return zero, -lattice.node_volume() * jnp.sum(f * tangents[0])
