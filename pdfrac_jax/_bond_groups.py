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
    contact_terms,
    force_coefficients,
    offset_groups,
    pair_energy_weight,
    stacked_once,
)


def uses_groups(lattice) -> bool:
    """Whether the step's unrolled bond pass runs on stacks of offsets: above the seed's
    fused stencils (per offset, XLA recomputed r in each of the law's, the force's and
    the energy's passes, and compiled a pass per offset)."""
    return len(lattice.offsets) > FUSED_MAX_OFFSETS


def grouped_bond_update(sim, r, intact_ext, history_ext, protected):
    """`bond_update` above the fused stencils: the law, the magnitudes and the released
    energies on stacks of offsets (`offset_groups`), r made once (3D m = 3: about half
    the time a step of the rows', compiling in about half the time)."""
    model, lattice = sim.model, sim.lattice
    law, potential = model.degradation, model.potential
    r_c = potential.critical_r
    groups = offset_groups(len(lattice.offsets))
    r_groups = stacked_once(r)
    weights = pair_energy_weight(model, lattice).reshape(_column(lattice))
    intact, history, gammas, slopes, lost = [], [], [], [], []
    for g, r_g in zip(groups, r_groups, strict=True):
        hist_old = None if history_ext is None else history_ext[g]
        ok, hist = law.update(intact_ext[g], hist_old, r_g, r_c, sim.dt)
        if protected is not None:
            held = jnp.stack(protected[g])
            ok, hist = hold_bonds_on_box(
                sim.no_fail, lattice, held, intact_ext[g], hist_old, ok, hist
            )
        gam = law.gamma(ok, hist, r_c).astype(r_g.dtype)
        if sim.track_energy:
            energy, slope = potential.g_and_dg(r_g)
            gam_old = law.gamma(intact_ext[g], hist_old, r_c).astype(r_g.dtype)
            lost.append(weights[g] * (gam_old - gam) * energy)
        else:
            slope = potential.dg(r_g)
        gammas.append(gam)
        slopes.append(slope)
        intact.append(lattice.interior(ok))
        history.append(None if hist is None else lattice.interior(hist))
    released = None
    if sim.track_energy:  # summed offset by offset, in the unrolled pass's order
        released = jnp.zeros(lattice.shape, r_groups[0].dtype)
        for row in (row for part in lax.optimization_barrier(lost) for row in part):
            released = released + lattice.interior(row)
    force = grouped_force(model, lattice, r_groups, gammas, slopes)
    new_history = None if history_ext is None else jnp.concatenate(history)
    return jnp.concatenate(intact), new_history, force, released


def grouped_step_force(sim, r, intact_ext, history_ext):
    """The force `grouped_bond_update` gave at r (per offset, extended domain) from the
    bonds it left, bit for bit (the reversible adjoint's fixed-point reversal needs the
    forward run's integers back)."""
    model, lattice = sim.model, sim.lattice
    law, potential = model.degradation, model.potential
    r_c = potential.critical_r
    groups = offset_groups(len(lattice.offsets))
    r_groups = stacked_once(r)
    gammas, slopes = [], []
    for g, r_g in zip(groups, r_groups, strict=True):
        hist = None if history_ext is None else history_ext[g]
        gammas.append(law.gamma(intact_ext[g], hist, r_c).astype(r_g.dtype))
        slopes.append(potential.stepped_dg(r_g, with_energy=sim.track_energy))
    return grouped_force(model, lattice, r_groups, gammas, slopes)


def _column(lattice) -> tuple[int, ...]:
    """The shape that sets per-offset constants [n] against stacks [n, *ext]."""
    return (-1,) + (1,) * lattice.dim


def grouped_force(model, lattice, r_groups, gamma_groups, slope_groups):
    """The force from stacks of offsets (`offset_groups`: r, gamma and g'(r) on the
    extended domain, r made once): the grouped step's expression, which the reversible
    adjoint repeats bit for bit (the per-offset expression rounds differently). The
    magnitudes per bond are `force_density`'s, contact's included."""
    coef = force_coefficients(model, lattice).reshape(_column(lattice))
    contact = contact_terms(model, lattice, True)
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
    rows = [row for part in lax.optimization_barrier(mags) for row in part]
    return bond_divergence(lattice, rows, tangent_once=model.degradation.tangent_once)
