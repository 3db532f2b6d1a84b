"""No-fail regions: a bond with an end in such a region never degrades, whatever the law.

The Simulation holds the region's node mask on its bounding box (`NoFailRegion`); the
step derives each half offset's bond mask there (a padded copy of the box, a slice and
an OR per offset) and undoes the law's update on those bonds only: a band along an
edge costs its band, not the grid.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool

from ._box import bounding_box, embed, put, window


class NoFailRegion(eqx.Module):
    """The nodes [*grid] (host booleans) whose bonds never degrade, stored on their
    bounding box (`box`, static; `mask` cropped to it)."""

    box: tuple[tuple[int, int], ...] = eqx.field(static=True)
    mask: Bool[Array, "*box"]

    def __init__(self, mask, *, box=None):
        if box is None:
            box = bounding_box(mask)
            mask = np.asarray(mask, bool)[window(box)]
        self.box = tuple((int(a), int(b)) for a, b in box)
        self.mask = jnp.asarray(mask)

    def full_mask(self, shape) -> Array:
        """The region's nodes on the whole grid."""
        return embed(self.mask, self.box, shape, fill=False)

    def on_grid(self, shape) -> "NoFailRegion":
        """The same region stored on the whole grid (for a grid split over devices)."""
        return self.reboxed(self.full_mask(shape))

    def reboxed(self, mask) -> "NoFailRegion":
        """The region with this mask, its box the mask's whole extent (a slab's part of
        a whole-grid region inside `shard_map`)."""
        return NoFailRegion(mask, box=tuple((0, n) for n in mask.shape))

    def bond_box(self, lattice, *, extended: bool = True) -> tuple[tuple[int, int], ...]:
        """Where the bonds with an end in the region start: the box grown by a halo on
        each side (half offsets reach back along the later axes). extended: in indices of
        the extended domain (grid + halo); else on the grid, cut to it."""
        p = lattice.halo
        if extended:
            return tuple((a, b + 2 * p) for a, b in self.box)
        grid = zip(self.box, lattice.shape, strict=True)
        return tuple((max(a - p, 0), min(b + p, n)) for (a, b), n in grid)

    def protected_on_box(self, lattice, *, extended: bool = True) -> list:
        """Per half offset, the protected bonds on `bond_box` (the extended domain's, or
        with extended=False the grid's)."""
        p = lattice.halo
        if not extended:
            cut = window(self.bond_box(lattice, extended=False))
            return [mask[cut] for mask in protected_bonds(lattice, self)]
        if self.box == tuple((0, n) for n in lattice.shape):  # also a slab's whole part
            padded = lattice.pad(self.mask, 2 * p, fill=False)
        else:
            padded = jnp.pad(self.mask, 2 * p, constant_values=False)
        size = tuple(b - a + 2 * p for a, b in self.box)

        def at(offset):
            return padded[tuple(slice(p + o, p + o + n) for o, n in zip(offset, size, strict=True))]

        base = at((0,) * lattice.dim)
        return [base | at(offset) for offset in lattice.offsets]


def protected_bonds(lattice, no_fail) -> list:
    """Per half offset, the bonds [*grid] with an end on a node of `no_fail` (a
    NoFailRegion, or a node mask [*grid])."""
    mask = no_fail.full_mask(lattice.shape) if isinstance(no_fail, NoFailRegion) else no_fail
    padded = lattice.pad(jnp.asarray(mask), fill=False)
    return [mask | lattice.neighbour(padded, k) for k in range(len(lattice.offsets))]


def hold_bonds(protected, intact_old, hist_old, intact_new, hist_new):
    """The law's update undone on protected bonds (arrays of one offset): they keep
    their state (intact, with the history that gives gamma = 1; a cut bond stays cut)."""
    ok = jnp.where(protected, intact_old, intact_new)
    if hist_new is None:
        return ok, None
    return ok, jnp.where(protected, hist_old, hist_new)


def hold_bonds_on_box(
    region, lattice, protected, intact_old, hist_old, ok, hist, *, extended: bool = True
):
    """`hold_bonds` on the region's bond box of bond arrays on the extended domain (or
    with extended=False on the grid): one offset's ([*ext], `protected` its mask on the
    box) or a stack of offsets' ([n, *ext], their masks stacked)."""
    box = region.bond_box(lattice, extended=extended)
    w = window(box, ok.ndim - lattice.dim)
    kept_ok, kept_hist = hold_bonds(
        protected,
        intact_old[w],
        None if hist_old is None else hist_old[w],
        ok[w],
        None if hist is None else hist[w],
    )
    ok = put(ok, box, kept_ok)
    if hist is not None:
        hist = put(hist, box, kept_hist)
    return ok, hist
