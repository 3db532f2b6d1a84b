"""The bond pass of a step run backwards, with its adjoint written by hand.

A step's bond pass maps u' (through r = D u', D the stencil's two-point strain) and the
old bond state to the new bond state, the force F = G(m) (G: `bond_divergence`, m the
bond magnitudes coef gamma g'(r)) and the energy the degradation released. Its
transpose with respect to u' is one more pass of the same shape:
  m_bar = -sqrt(L) D(F_bar)           (G^T: the stencil read of the force's cotangent)
  (r_bar, h_bar, p_bar) = the per-bond VJP of the elementwise part (g'' where the force
                          has g': autodiff of an elementwise function, no stencil)
  u_bar = -G(r_bar / sqrt(L))          (D^T)
so the backward pass keeps no bond intermediates. The same pass at u' returns the force
(the state needs it) and undoes the law's update (`previous_history`), the bonds that
broke in the step being marked by the forward run.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from .._bond_groups import grouped_step_force, uses_groups
from .._bond_rows import stepped_force
from .._model import (
    bond_divergence,
    bond_r,
    force_coefficients,
    gathered_magnitudes,
    pair_energy_weight,
)
from .._rows import step_on_rows


def bond_parameters(sim):
    """What the bond pass differentiates: (potential, law, force coefficients, energy
    weights, dt); `jax.vjp` of this maps their cotangents back to the Simulation."""
    model, lattice = sim.model, sim.lattice
    coef = force_coefficients(model, lattice)
    return (model.potential, model.degradation, coef, pair_energy_weight(model, lattice), sim.dt)


def _protected_extended(sim):
    """Per offset, the no-fail region's protected bonds on the whole extended domain."""
    lattice, region = sim.lattice, sim.no_fail
    on_box = region.protected_on_box(lattice)
    p = lattice.halo
    ext = tuple(n + 2 * p for n in lattice.shape)
    widths = [(a, n - b) for (a, b), n in zip(region.bond_box(lattice), ext, strict=True)]
    return [jnp.pad(mask, widths, constant_values=False) for mask in on_box]


def _bond_terms(params, k, r, hist_old, ok_old, ok_new, protected, track_energy):
    """One offset's bond magnitudes, new history and released energy from r and the old
    history (ok_old and ok_new: the masks before and after the step, fixed)."""
    potential, law, coef, weight, dt = params
    r_c = potential.critical_r
    hist = None
    if hist_old is not None:
        _, hist = law.update(ok_old, hist_old, r, r_c, dt)
        if protected is not None:
            hist = jnp.where(protected, hist_old, hist)
    gam = law.gamma(ok_new, hist, r_c).astype(r.dtype)
    if track_energy:
        energy, slope = potential.g_and_dg(r)
        gam_old = law.gamma(ok_old, hist_old, r_c).astype(r.dtype)
        released = weight[k] * (gam_old - gam) * energy
    else:
        slope, released = potential.dg(r), jnp.zeros_like(r)
    return coef[k] * gam * slope, hist, released


def _accumulate(total, part):
    """total + part, entry by entry of the params tuple (None entries: not varied)."""
    return tuple(
        t if p is None else jax.tree.map(jnp.add, t, eqx.filter(p, eqx.is_inexact_array))
        for t, p in zip(total, part, strict=True)
    )


def reverse_bond_pass(
    sim,
    params,
    u,
    intact_ext,
    history,
    broke_ext,
    cot_force,
    cot_history,
    cot_released,
    differentiate=(True,) * 5,
):
    """The bond pass of the step that ended at u (= u'), backwards.

    Arguments:
        sim: the Simulation; params: `bond_parameters(sim)` (their cotangents returned).
        u: u' [d, *grid]; intact_ext, history: the bond state after the step (the mask
            on the extended domain, [n_offsets, *extended grid]); broke_ext: the bonds
            that broke in it (extended too: the backward pass pads masks once a run).
        cot_force: the cotangent of the force density [d, *grid]; cot_history: of the
            new history (None without one); cot_released: of the released energy per
            node [*grid] (the damage energy's cotangent; zeros without energy tracking).
        differentiate: per entry of params, whether its cotangent is wanted (the others
            cost no reduction a step: a fit of the load differentiates none of them).

    Returns:
        (force at u with the given bond state, intact_ext and history before the step,
        cotangent of u, cotangent of the history before the step, cotangent of params).
    """
    lattice = sim.lattice
    law = sim.model.degradation
    r = bond_r(lattice, u, extended=True)
    r_of_cot = bond_r(lattice, cot_force, extended=True)
    sqrt_L = jnp.sqrt(lattice.bond_lengths())
    old_ext = intact_ext | broke_ext
    hist_ext = None if history is None else lattice.pad(history)
    cot_hist_ext = None if history is None else lattice.pad(cot_history)
    cot_released_ext = lattice.pad(cot_released)
    protected = _protected_extended(sim) if sim.no_fail is not None else None
    r_c = sim.model.potential.critical_r
    coef = force_coefficients(sim.model, lattice)
    rows = step_on_rows(lattice)  # the force then comes from the rows' pass (below)
    grouped = not rows and uses_groups(lattice)  # or the stacks' (`_bond_groups`)
    mags, cot_r, hist_old_k, cot_hist_old_k = [], [], [], []
    cot_params = jax.tree.map(jnp.zeros_like, eqx.filter(params, eqx.is_inexact_array))
    varied = tuple(p if d else None for p, d in zip(params, differentiate, strict=True))
    fixed = tuple(None if d else p for p, d in zip(params, differentiate, strict=True))
    for k in range(len(lattice.offsets)):
        prot = None if protected is None else protected[k]
        hist_old = None
        if hist_ext is not None:
            hist_old = law.previous_history(intact_ext[k], hist_ext[k], r[k], r_c, sim.dt)
            if prot is not None:
                hist_old = jnp.where(prot, hist_ext[k], hist_old)
            hist_old_k.append(lattice.interior(hist_old))

        def terms(p, r_k, h_old, k=k, prot=prot):
            p = tuple(f if v is None else v for v, f in zip(p, fixed, strict=True))
            return _bond_terms(p, k, r_k, h_old, old_ext[k], intact_ext[k], prot, sim.track_energy)

        _, vjp = eqx.filter_vjp(terms, varied, r[k], hist_old)
        cot_mag = -sqrt_L[k] * r_of_cot[k]
        cot_h = None if hist_ext is None else cot_hist_ext[k]
        p_bar, r_bar, h_bar = vjp((cot_mag, cot_h, cot_released_ext))
        if any(differentiate):
            cot_params = _accumulate(cot_params, p_bar)
        if not rows and not grouped:
            # The force as the forward step computes it, bit for bit (the VJP's own primal
            # differs in the last bits, and the fixed-point reversal needs the same
            # integers).
            gam = law.gamma(intact_ext[k], None if hist_ext is None else hist_ext[k], r_c)
            slope = sim.model.potential.stepped_dg(r[k], with_energy=sim.track_energy)
            mags.append(coef[k] * gam.astype(u.dtype) * slope)
        cot_r.append(r_bar / sqrt_L[k])
        if h_bar is not None:
            cot_hist_old_k.append(lattice.interior(h_bar))
    prev_history = None if history is None else jnp.stack(hist_old_k)
    # The force by the forward step's own expression (`bond_divergence` of the same
    # magnitudes, the groups' or the rows' pass for a wide stencil): any other grouping rounds
    # differently, and the fixed-point reversal needs the forward's integers back.
    if rows:
        force = stepped_force(sim, u, lattice.interior(intact_ext), history)
    elif grouped:
        before = (old_ext, prev_history)
        force = grouped_step_force(sim, u, intact_ext, hist_ext, before)
    else:
        force = bond_divergence(lattice, gathered_magnitudes(lattice, mags))
    # r's cotangents stored once per bond: read inline, XLA redid the whole per-bond
    # transpose for each component and each end of the bond (20 ms a step on the paper grid).
    stored = lax.optimization_barrier(jnp.stack(cot_r))
    cot_u = -bond_divergence(lattice, [stored[k] for k in range(len(cot_r))])
    cot_prev_history = None if history is None else jnp.stack(cot_hist_old_k)
    return force, old_ext, prev_history, cot_u, cot_prev_history, cot_params
