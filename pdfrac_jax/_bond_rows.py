"""The model's bond passes on the rows of a large stencil (`_rows`): the step's bond update,
the internal force, the bond state at t = 0 and the frames' energies and node fields.

Each is one `over_bonds` with the same per-bond formulas as the unrolled passes of
`_model` and `_stepper` (which `uses_rows` routes here; the step's bond pass from
`step_on_rows` on); they agree to rounding, not to the bit (the sums run in another
order).
"""

import jax.numpy as jnp

from ._conditions import hold_bonds
from ._lattice import Lattice
from ._rows import over_bonds


def _constants(model, lattice: Lattice):
    """Per offset: e (unit vector), 1/sqrt(L), the force coefficient 2 rho_eps V / sqrt(L)
    and the pair energy weight 2 rho_eps V^2."""
    from ._model import force_coefficients, pair_energy_weight

    dtype = lattice.spacing.dtype
    e = jnp.asarray(lattice.unit_vectors, dtype)
    inv_sqrt_L = 1.0 / jnp.sqrt(lattice.bond_lengths())
    return e, inv_sqrt_L, force_coefficients(model, lattice), pair_energy_weight(model, lattice)


def _r(lattice, u_ends, e, inv_sqrt_L):
    near, far = u_ends
    return sum(e[c] * (far[c] - near[c]) for c in range(lattice.dim)) * inv_sqrt_L


def _magnitude(model, coef, gamma, slope, r, contact):
    """A bond's force magnitude coef gamma g'(r), plus the contact penalty's where
    `contact` = (material ends, onset) is given (None without contact)."""
    mag = coef * gamma * slope
    if contact is None:
        return mag
    (near, far), onset = contact
    return mag + coef * model.contact.slope(model.potential, r, onset, gamma, near & far)


def _contact_inputs(model, lattice):
    """(node fields, constants) the contact terms add to a pass: the material at both
    ends and the onset per offset; empty without contact."""
    if model.contact is None:
        return (), ()
    return (lattice.material,), (model.contact.onset(lattice),)


def step_bond_pass(sim, u, intact, history):
    """`_stepper.bond_update` on rows: (intact', history', force at u', released per node)."""
    model, lattice, dt = sim.model, sim.lattice, sim.dt
    law, potential = model.degradation, model.potential
    r_c = potential.critical_r
    dtype = u.dtype
    contact_nodes, contact_consts = _contact_inputs(model, lattice)
    protect = () if sim.no_fail is None else (sim.no_fail.full_mask(lattice.shape),)

    def body(ends, bonds, consts):
        intact_old, hist_old = bonds
        (e, inv_sqrt_L, coef, w), extra = consts[:4], consts[4:]
        r = _r(lattice, ends[0], e, inv_sqrt_L)
        ok, hist = law.update(intact_old, hist_old, r, r_c, dt)
        if protect:
            near, far = ends[-1]
            ok, hist = hold_bonds(near | far, intact_old, hist_old, ok, hist)
        gam = law.gamma(ok, hist, r_c).astype(dtype)
        terms = ()
        if sim.track_energy:
            energy, slope = potential.g_and_dg(r)
            gam_old = law.gamma(intact_old, hist_old, r_c).astype(dtype)
            terms = ((w * (gam_old - gam) * energy, None),)
        else:
            slope = potential.dg(r)
        contact = (ends[1], extra[0]) if contact_nodes else None
        return (ok, hist), (_magnitude(model, coef, gam, slope, r, contact),) + terms

    reduce = ("div",) + (("add",) if sim.track_energy else ())
    (new_intact, new_history), fields = over_bonds(
        lattice,
        body,
        nodes=(u,) + contact_nodes + protect,
        bonds=(intact, history),
        constants=_constants(model, lattice) + contact_consts,
        reduce=reduce,
    )
    force = fields[0]
    released = fields[1] if sim.track_energy else None
    return new_intact, new_history, force, released


def stepped_force(sim, u, intact, history):
    """The force `step_bond_pass` computed at u from the bonds it left (intact, history),
    bit for bit: the same per-bond expression and slope function (the reversible
    adjoint's fixed-point reversal needs the forward run's integers back)."""
    potential = sim.model.potential

    def slope(r):
        return potential.stepped_dg(r, with_energy=sim.track_energy)

    return internal_force(sim.model, sim.lattice, u, intact, history, slope=slope)


def internal_force(model, lattice, u, intact, history, *, slope=None):
    """The internal force density at u with a given bond state, on rows; `slope` is the
    function that gives g'(r) (default the potential's `dg`)."""
    law, potential = model.degradation, model.potential
    slope = potential.dg if slope is None else slope
    r_c = potential.critical_r
    contact_nodes, contact_consts = _contact_inputs(model, lattice)

    def body(ends, bonds, consts):
        e, inv_sqrt_L, coef, _ = consts[:4]
        r = _r(lattice, ends[0], e, inv_sqrt_L)
        gam = law.gamma(bonds[0], bonds[1], r_c).astype(u.dtype)
        contact = (ends[1], consts[4]) if contact_nodes else None
        return (), (_magnitude(model, coef, gam, slope(r), r, contact),)

    _, (force,) = over_bonds(
        lattice,
        body,
        nodes=(u,) + contact_nodes,
        bonds=(intact, history),
        constants=_constants(model, lattice) + contact_consts,
        reduce=("div",),
    )
    return force


def initial_bonds(sim, u):
    """The bond state at t = 0 (`_initial`): the law's update from its initial history at
    r(u0) on the bonds of `lattice.intact0`, no-fail bonds held."""
    model, lattice = sim.model, sim.lattice
    law, r_c = model.degradation, model.potential.critical_r
    protect = () if sim.no_fail is None else (sim.no_fail.full_mask(lattice.shape),)

    def body(ends, bonds, consts):
        e, inv_sqrt_L = consts
        r = _r(lattice, ends[0], e, inv_sqrt_L)
        hist0 = law.init_history(r)
        ok, hist = law.update(bonds[0], hist0, r, r_c, sim.dt)
        if protect:
            near, far = ends[1]
            ok, hist = hold_bonds(near | far, bonds[0], hist0, ok, hist)
        return (ok, hist), ()

    (intact, history), _ = over_bonds(
        lattice,
        body,
        nodes=(u,) + protect,
        bonds=(lattice.intact0,),
        constants=_constants(model, lattice)[:2],
    )
    return intact, history


def bond_sums(model, lattice, u, intact, history, terms, reduce, *, with_gamma=True):
    """Node fields of per-bond values (the frames' energies and fields, on rows).

    `terms(r, gamma, material_ends, bonds, consts)` gives one value per entry of `reduce`
    (as `over_bonds` takes them); bonds = (intact, history, intact0), consts = (e,
    1/sqrt(L), force coefficient, pair energy weight, J(L/eps)[, contact onset]) of the
    offset; r is None for u = None (fields of the bond state alone), gamma None with
    `with_gamma=False` (for a law with a history, without it).
    """
    r_c = model.potential.critical_r
    dtype = lattice.spacing.dtype
    displaced = () if u is None else (u,)

    def body(ends, bonds, consts):
        e, inv_sqrt_L = consts[:2]
        r = _r(lattice, ends[0], e, inv_sqrt_L) if displaced else None
        gam = None
        if with_gamma:
            gam = model.degradation.gamma(bonds[0], bonds[1], r_c).astype(dtype)
        return (), terms(r, gam, ends[-1], bonds, consts)

    J = model.influence(lattice.bond_lengths() / lattice.horizon)
    onset = () if model.contact is None else (model.contact.onset(lattice),)
    _, fields = over_bonds(
        lattice,
        body,
        nodes=displaced + (lattice.material,),
        bonds=(intact, history, lattice.intact0),
        constants=_constants(model, lattice) + (J,) + onset,
        reduce=reduce,
    )
    return fields
