"""No-fail regions: a bond with an end in such a region never degrades, whatever the law.

The Simulation holds the region's node mask; the step derives each half offset's bond
mask from it (one padded copy, a slice and an OR per offset: no per-bond array kept).
"""

import jax.numpy as jnp


def protected_bonds(lattice, no_fail, *, extended: bool = False) -> list:
    """Per half offset, the bonds with an end on a no-fail node ([*grid], or on the
    extended domain with extended=True, as `bond_r`)."""
    p = lattice.halo
    lead = no_fail.ndim - lattice.dim
    pad, margin = (2 * p, p) if extended else (p, 0)
    padded = lattice.pad(no_fail, pad, fill=False)
    base = padded[lattice.window((0,) * lattice.dim, lead, pad, margin)]
    return [base | padded[lattice.window(offset, lead, pad, margin)] for offset in lattice.offsets]


def hold_bonds(protected, intact_old, hist_old, intact_new, hist_new):
    """The law's update undone on protected bonds (arrays of one offset): they keep
    their state (intact, with the history that gives gamma = 1; a cut bond stays cut)."""
    ok = jnp.where(protected, intact_old, intact_new)
    if hist_new is None:
        return ok, None
    return ok, jnp.where(protected, hist_old, hist_new)
