"""The seed's max-strain law (eq. dfs2): gamma = h(largest r seen)."""

import jax.numpy as jnp
from jaxtyping import Array, Float

from ._base import AbstractDegradation, check_ratio, smooth_cutoff


class MaxStrainDegradation(AbstractDegradation):
    """Seed eq. (dfs2): gamma = h(r*), r* the largest r the bond has seen.

    h = 1 for r* <= onset_ratio r_c, decreases smoothly (C^2) and is 0 from
    broken_ratio r_c on.
    """

    # Array leaves (weakly typed: they take the run's precision), so sweeps vary them.
    onset_ratio: Float[Array, ""]
    broken_ratio: Float[Array, ""]

    def __init__(self, onset_ratio=1.0, broken_ratio=3.0):
        check_ratio("onset_ratio", onset_ratio, 0.0, "degradation starts at onset_ratio*r_c.")
        check_ratio(
            "broken_ratio", broken_ratio, onset_ratio, "it must be above onset_ratio (r^D > r^+)."
        )
        self.onset_ratio = jnp.asarray(onset_ratio)
        self.broken_ratio = jnp.asarray(broken_ratio)

    irreversible = (
        "its history is the largest r seen, and a maximum forgets the value it replaced, so "
        "the steps cannot be run backwards from the last state"
    )

    def init_history(self, r):
        return r

    def update(self, intact, history, r, r_c, dt):
        history = jnp.maximum(history, r)
        return intact & (history < self.broken_ratio * r_c), history

    def gamma(self, intact, history, r_c):
        x = (history / r_c - self.onset_ratio) / (self.broken_ratio - self.onset_ratio)
        return jnp.where(intact, smooth_cutoff(x), 0.0)
