"""The step's bond pass on stacks of offsets: above the seed's fused stencils (12 half
offsets) and below the rows' (`_rows.step_on_rows`), the law, the force magnitudes and
the released energies run on stacks of `_model.MADE_ONCE_GROUP` offsets, r made once
(docs: Performance, "The step on stacks of offsets"). The per-bond formulas are the
per-offset pass's and the sums run in its order, but XLA may round a product otherwise
(a 2D m = 4 run came out identical; the reversible adjoint repeats the stacks' own
expression to get the forward run's integers back).
"""

import jax.numpy as jnp
from jax import lax

from ._conditions import hold_bonds_on_box
from ._model import (
    FUSED_MAX_OFFSETS,
    bond_divergence,
    bond_r,
    contact_terms,
    force_coefficients,
    offset_groups,
    pair_energy_weight,
    stacked_once,
)
from ._rows import step_on_rows


def uses_groups(lattice) -> bool:
    """Whether the step's unrolled bond pass runs on stacks of offsets: above the seed's
    fused stencils (per offset, XLA recomputed r in each of the law's, the force's and
    the energy's passes, and compiled a pass per offset)."""
    return len(lattice.offsets) > FUSED_MAX_OFFSETS


def on_extended_domain(lattice) -> bool:
    """Whether the stacks hold their bonds on the extended domain (grid + halo, where the
    force reads reverse bonds by slices) or on the grid, their magnitudes padded once a
    stack for the force's reads. 2D stays on the extended domain: its run files keep
    their bits. In 3D the halo held a third of the stacks' bonds at small grids (32^3 at
    m = 3: 46 x 36^3 computed for 1.37 M real bonds, 1.57x; on the grid 1.10x, and a
    bond 0.61x the time)."""
    return lattice.dim == 2


def _in_layout(lattice, extended: bool, intact, history):
    """The bond state, given on the grid or on the extended domain, as the stacks hold
    it (the reversible adjoint holds it on the extended domain: no pad of a cut)."""

    def moved(x, fill):
        if x is None or (x.shape[1:] != lattice.shape) == extended:
            return x
        return lattice.pad(x, fill=fill) if extended else lattice.interior(x)

    return moved(intact, False), moved(history, 0)


def _grid_part(lattice, extended: bool, x):
    return lattice.interior(x) if extended and x is not None else x


def grouped_bond_update(sim, u, intact, history):
    """`bond_update` above the fused stencils: the law, the magnitudes and the released
    energies on stacks of offsets (`offset_groups`), r made once (3D m = 3: about half
    the time a step of the rows', compiling in about half the time). u, intact and
    history on the grid; returns (intact, history, force, released) as `bond_update`."""
    model, lattice = sim.model, sim.lattice
    law, r_c = model.degradation, model.potential.critical_r
    extended = on_extended_domain(lattice)
    r_groups = stacked_once(bond_r(lattice, u, extended=extended))
    intact_old, history_old = _in_layout(lattice, extended, intact, history)
    protected = None
    if sim.no_fail is not None:
        protected = sim.no_fail.protected_on_box(lattice, extended=extended)
    new_intact, new_history, gammas = [], [], []
    for g, r_g in zip(offset_groups(len(lattice.offsets)), r_groups, strict=True):
        hist_old = None if history_old is None else history_old[g]
        ok, hist = law.update(intact_old[g], hist_old, r_g, r_c, sim.dt)
        if protected is not None:
            held = jnp.stack(protected[g])
            ok, hist = hold_bonds_on_box(
                sim.no_fail, lattice, held, intact_old[g], hist_old, ok, hist, extended=extended
            )
        gammas.append(law.gamma(ok, hist, r_c).astype(r_g.dtype))
        new_intact.append(_grid_part(lattice, extended, ok))
        new_history.append(_grid_part(lattice, extended, hist))
    force, released = _force_and_released(
        sim, extended, r_groups, gammas, (intact_old, history_old)
    )
    new_history = None if history is None else jnp.concatenate(new_history)
    return jnp.concatenate(new_intact), new_history, force, released


def grouped_step_force(sim, u, intact, history, before):
    """The force `grouped_bond_update` gave at u from the bonds it left (intact, history
    on the grid or the extended domain), bit for bit (the reversible adjoint's
    fixed-point reversal needs the forward run's integers back); before: the bonds'
    (intact, history) at the step's start, either way too (the step's released energies
    share its kernels)."""
    lattice = sim.lattice
    extended = on_extended_domain(lattice)
    r_groups = stacked_once(bond_r(lattice, u, extended=extended))
    intact, history = _in_layout(lattice, extended, intact, history)
    gammas = _group_gammas(sim.model, intact, history, r_groups)
    before = _in_layout(lattice, extended, *before)
    return _force_and_released(sim, extended, r_groups, gammas, before)[0]


def _group_gammas(model, intact, history, r_groups) -> list:
    """Per stack, gamma of the bond state (in the stacks' layout)."""
    law, r_c = model.degradation, model.potential.critical_r
    gammas = []
    for g, r_g in zip(offset_groups(len(intact)), r_groups, strict=True):
        hist = None if history is None else history[g]
        gammas.append(law.gamma(intact[g], hist, r_c).astype(r_g.dtype))
    return gammas


def energy_on_stacks(lattice) -> bool:
    """Whether `energies` computes the elastic energy on the step's stacks: where they
    hold their bonds on the grid (3D) and the energy pass would run on rows."""
    return uses_groups(lattice) and not on_extended_domain(lattice) and not step_on_rows(lattice)


def grouped_elastic_energy(model, lattice, u, intact, history):
    """The elastic energy (J, contact's penalty included) on stacks of offsets, u,
    intact and history on the grid."""
    r_groups = stacked_once(bond_r(lattice, u))
    gammas = _group_gammas(model, intact, history, r_groups)
    weights = pair_energy_weight(model, lattice).reshape(_column(lattice))
    contact = contact_terms(model, lattice, False)
    E = jnp.zeros((), u.dtype)
    for g, r, gamma in zip(offset_groups(len(lattice.offsets)), r_groups, gammas, strict=True):
        value = gamma * model.potential.g(r)
        if contact is not None:
            law, onset, in_body = contact
            onset_g = onset.reshape(_column(lattice))[g]
            value = value + law.energy(model.potential, r, onset_g, gamma, jnp.stack(in_body[g]))
        E = E + jnp.sum(weights[g] * value)
    return E


def grouped_force(model, lattice, u, intact, history):
    """The internal force density (N/m^3) on stacks of offsets, the bonds on the grid."""
    r_groups = stacked_once(bond_r(lattice, u))
    gammas = _group_gammas(model, intact, history, r_groups)
    return _force_of(model, lattice, False, r_groups, gammas)


def _force_of(model, lattice, extended, r_groups, gammas):
    """The force density of the stacks' r and gamma (no released energies)."""
    slopes = [model.potential.dg(r_g) for r_g in r_groups]
    mags = group_magnitudes(model, lattice, extended, r_groups, gammas, slopes)
    return _divergence_of(lattice, extended, model.degradation, lax.optimization_barrier(mags))


def _force_and_released(sim, extended, r_groups, gammas, before):
    """The force density and the released energy per node (None without energy
    tracking) from the stacks' r and new gamma; before: (intact, history) at the
    step's start, both in the stacks' layout (`on_extended_domain`). With energy
    tracking in 3D a stack's magnitudes and released energies are one array, so one
    kernel computes both from one read of r (apart, XLA stored exp(-beta r^2) for the
    two and read r again for the energies: 3D m = 3, 48^3 nodes, 2.1 -> 1.7 ns a bond;
    2D m = 4-5 gain 20% too, but their bits move)."""
    model, lattice = sim.model, sim.lattice
    law, potential = model.degradation, model.potential
    groups = offset_groups(len(lattice.offsets))
    if not sim.track_energy:
        return _force_of(model, lattice, extended, r_groups, gammas), None
    weights = pair_energy_weight(model, lattice).reshape(_column(lattice))
    intact_old, history_old = before
    pairs, lost = [potential.g_and_dg(r_g) for r_g in r_groups], []
    for g, gam, (energy, _) in zip(groups, gammas, pairs, strict=True):
        hist_old = None if history_old is None else history_old[g]
        gam_old = law.gamma(intact_old[g], hist_old, potential.critical_r).astype(gam.dtype)
        lost.append(weights[g] * (gam_old - gam) * energy)
    slopes = [slope for _, slope in pairs]
    mags = group_magnitudes(model, lattice, extended, r_groups, gammas, slopes)
    if lattice.dim == 2:  # apart, as before: 2D m = 4-5 run files keep their bits
        mags, lost = lax.optimization_barrier(mags), lax.optimization_barrier(lost)
    else:
        both = lax.optimization_barrier(
            [jnp.concatenate([m, e]) for m, e in zip(mags, lost, strict=True)]
        )
        mags, lost = (
            [b[: len(m)] for b, m in zip(both, mags, strict=True)],
            [b[len(m) :] for b, m in zip(both, mags, strict=True)],
        )
    released = jnp.zeros(lattice.shape, r_groups[0].dtype)
    for row in (row for part in lost for row in part):  # offset by offset, the unrolled order
        released = released + _grid_part(lattice, extended, row)
    return _divergence_of(lattice, extended, law, mags), released


def _divergence_of(lattice, extended, law, mags) -> jnp.ndarray:
    """The force of the stacks' magnitudes; on the grid, each stack is padded once (one
    halo exchange a stack when sharded) and read as on the extended domain."""
    if not extended:
        mags = [lattice.pad(m) for m in mags]
    rows = [row for part in mags for row in part]
    return bond_divergence(lattice, rows, tangent_once=law.tangent_once)


def _column(lattice) -> tuple[int, ...]:
    """The shape that sets per-offset constants [n] against stacks [n, *ext]."""
    return (-1,) + (1,) * lattice.dim


def group_magnitudes(model, lattice, extended, r_groups, gamma_groups, slope_groups) -> list:
    """Per stack of offsets, the bonds' force magnitudes: `force_density`'s, contact's
    included (extended: the stacks on the extended domain, else on the grid)."""
    coef = force_coefficients(model, lattice).reshape(_column(lattice))
    contact = contact_terms(model, lattice, extended)
    mags = []
    for g, r, gamma, slope in zip(
        offset_groups(len(lattice.offsets)), r_groups, gamma_groups, slope_groups, strict=True
    ):
        mag = coef[g] * gamma * slope
        if contact is not None:
            law, onset, in_body = contact
            overlap = law.slope(
                model.potential, r, onset.reshape(_column(lattice))[g], gamma, jnp.stack(in_body[g])
            )
            mag = mag + coef[g] * overlap
        mags.append(mag)
    return mags
