"""Instant breaking at k r_c: the seed's simulations."""

import jax.numpy as jnp
from jaxtyping import Array, Float

from ._base import AbstractDegradation, check_ratio


class InstantBreak(AbstractDegradation):
    """The seed's simulations: a bond breaks for good once r > break_ratio * r_c.

    At 3 r_c the exponential potential's force is 5% of its peak; once broken a
    bond carries nothing.
    """

    # An array leaf (weakly typed: it takes the run's precision), so sweeps vary it in one batch.
    break_ratio: Float[Array, ""]

    def __init__(self, break_ratio=3.0):
        check_ratio("break_ratio", break_ratio, 0.0, "bonds break at r > break_ratio * r_c.")
        self.break_ratio = jnp.asarray(break_ratio)

    def update(self, intact, history, r, r_c, dt):
        return intact & (r <= self.break_ratio * r_c), history

    def break_energy(self, potential):
        """g(k r_c): 0.989 C for k = 3 and the exponential potential."""
        return potential.g(self.break_ratio * potential.critical_r)
