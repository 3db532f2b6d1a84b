"""The constant load factor f(t) = 1."""

import jax.numpy as jnp

from ._base import AbstractTimeFunction


class ConstantInTime(AbstractTimeFunction):
    """f(t) = 1 for all t >= 0."""

    def __call__(self, t):
        return jnp.ones_like(t)
