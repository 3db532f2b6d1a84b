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
    law, r_c = model.degradation, model.potential.critical_r
    r_groups = stacked_once(r)
    intact, history, gammas = [], [], []
    for g, r_g in zip(offset_groups(len(lattice.offsets)), r_groups, strict=True):
        hist_old = None if history_ext is None else history_ext[g]
        ok, hist = law.update(intact_ext[g], hist_old, r_g, r_c, sim.dt)
        if protected is not None:
            held = jnp.stack(protected[g])
            ok, hist = hold_bonds_on_box(
                sim.no_fail, lattice, held, intact_ext[g], hist_old, ok, hist
            )
        gammas.append(law.gamma(ok, hist, r_c).astype(r_g.dtype))
        intact.append(lattice.interior(ok))
        history.append(None if hist is None else lattice.interior(hist))
    force, released = _force_and_released(sim, r_groups, gammas, (intact_ext, history_ext))
    new_history = None if history_ext is None else jnp.concatenate(history)
    return jnp.concatenate(intact), new_history, force, released


def grouped_step_force(sim, r, intact_ext, history_ext, before):
    """The force `grouped_bond_update` gave at r (per offset, extended domain) from the
    bonds it left, bit for bit (the reversible adjoint's fixed-point reversal needs the
    forward run's integers back); before: the bonds' (intact, history) at the step's
    start, on the extended domain (the step's released energies share its kernels)."""
    law, r_c = sim.model.degradation, sim.model.potential.critical_r
    r_groups = stacked_once(r)
    gammas = []
    for g, r_g in zip(offset_groups(len(sim.lattice.offsets)), r_groups, strict=True):
        hist = None if history_ext is None else history_ext[g]
        gammas.append(law.gamma(intact_ext[g], hist, r_c).astype(r_g.dtype))
    return _force_and_released(sim, r_groups, gammas, before)[0]


def _force_and_released(sim, r_groups, gammas, before):
    """The force density and the released energy per node (None without energy
    tracking) from the stacks' r and new gamma; before: (intact, history) at the
    step's start. With energy tracking in 3D a stack's magnitudes and released energies
    are one array, so one kernel computes both from one read of r (apart, XLA stored
    exp(-beta r^2) for the two and read r again for the energies: 3D m = 3, 48^3
    nodes, 2.1 -> 1.7 ns a bond; 2D m = 4-5 gain 20% too, but their bits move)."""
    model, lattice = sim.model, sim.lattice
    law, potential = model.degradation, model.potential
    groups = offset_groups(len(lattice.offsets))
    if not sim.track_energy:
        slopes = [potential.dg(r_g) for r_g in r_groups]
        mags = lax.optimization_barrier(group_magnitudes(model, lattice, r_groups, gammas, slopes))
        return _divergence_of(lattice, law, mags), None
    weights = pair_energy_weight(model, lattice).reshape(_column(lattice))
    intact_old, history_old = before
    pairs, lost = [potential.g_and_dg(r_g) for r_g in r_groups], []
    for g, gam, (energy, _) in zip(groups, gammas, pairs, strict=True):
        hist_old = None if history_old is None else history_old[g]
        gam_old = law.gamma(intact_old[g], hist_old, potential.critical_r).astype(gam.dtype)
        lost.append(weights[g] * (gam_old - gam) * energy)
    slopes = [slope for _, slope in pairs]
    mags = group_magnitudes(model, lattice, r_groups, gammas, slopes)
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
        released = released + lattice.interior(row)
    return _divergence_of(lattice, law, mags), released


def _divergence_of(lattice, law, mags) -> jnp.ndarray:
    rows = [row for part in mags for row in part]
    return bond_divergence(lattice, rows, tangent_once=law.tangent_once)


def _column(lattice) -> tuple[int, ...]:
    """The shape that sets per-offset constants [n] against stacks [n, *ext]."""
    return (-1,) + (1,) * lattice.dim


def group_magnitudes(model, lattice, r_groups, gamma_groups, slope_groups) -> list:
    """Per stack of offsets, the bonds' force magnitudes: `force_density`'s, contact's
    included."""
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
    return mags
