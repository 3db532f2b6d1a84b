"""Boxes of grid indices: a condition stores and updates only the box around its nodes
(a grip band costs its band, not the grid)."""

import numpy as np
from jax import lax


def bounding_box(mask) -> tuple[tuple[int, int], ...]:
    """(start, stop) per axis of the smallest box holding every True of a host mask."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return tuple((0, 0) for _ in mask.shape)
    out = []
    for axis in range(mask.ndim):
        hit = np.flatnonzero(mask.any(axis=tuple(a for a in range(mask.ndim) if a != axis)))
        out.append((int(hit[0]), int(hit[-1]) + 1))
    return tuple(out)


def window(box, lead: int = 0) -> tuple:
    """The slices of a box behind `lead` leading axes."""
    return (slice(None),) * lead + tuple(slice(a, b) for a, b in box)


def put(x, box, part):
    """x with its box (over the trailing axes) replaced by `part` (an in-place
    dynamic_update_slice under jit)."""
    lead = x.ndim - len(box)
    return lax.dynamic_update_slice(x, part.astype(x.dtype), (0,) * lead + tuple(a for a, _ in box))


def embed(part, box, shape, lead: int = 0, fill=0):
    """A full-grid array ([lead..., *shape]) holding `part` in its box, `fill` elsewhere."""
    import jax.numpy as jnp

    widths = [(0, 0)] * lead + [(a, n - b) for (a, b), n in zip(box, shape, strict=True)]
    return jnp.pad(part, widths, constant_values=fill)
